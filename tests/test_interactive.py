"""MSeg / MCor / no-gripper ablation against the per-equation oracle (tests/mcor_oracle.py)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from mcor_oracle import OracleAccumulator, OriginalOnlineMCor, image_oracle

from cablekit.errors import InputError
from cablekit.interactive import (
    ActionAccumulator,
    MetricDepth,
    SegmentationConfig,
    VoteAccumulator,
    flowstd_mask,
    intersection,
    mcor_mask,
    moving_pixels,
    mseg_mask,
    multi_grasp_votes,
    union,
    vote_image,
    vote_overlay,
)
from cablekit.interactive.result import ActionResult, SegmentationResult

F = 600.0  # focal length, px
Z = 1.0  # gripper depth, m
SCALE = Z / F


def triangle_displacement(n: int = 97, amplitude: float = 0.02, periods: int = 3) -> np.ndarray:
    """d_g of one action: 0, +A, 0, -A, 0 repeated (Sec. III), metres."""
    t = np.linspace(0, periods, n)
    return amplitude * np.interp(t % 1, [0, 0.25, 0.5, 0.75, 1], [0, 1, 0, -1, 0])


def accumulate(flows, d_g, scale=SCALE, config=None) -> ActionResult:
    acc = ActionAccumulator(0, flows.shape[1:3], config or SegmentationConfig())
    for k in range(len(d_g)):
        s = scale if np.ndim(scale) == 0 else scale[k]
        acc.add(flows[k], d_g[k], s, index=k)
    return acc.result()


def in_step_flow(d_g, c0, angle_deg, rng, noise=0.1):
    """(N, 2) pixel flow of a point moving ``c0 * d_g`` metres along ``angle`` (+ noise px)."""
    a = np.deg2rad(angle_deg)
    px = c0 * d_g / SCALE
    flow = np.stack([px * np.cos(a), px * np.sin(a)], axis=1)
    return flow + rng.normal(0, noise, flow.shape)


@pytest.fixture
def scene():
    """A 2 x 3 image: (0,0) in step with the gripper, (0,1) perturbed now and then,
    (0,2) static, (1,0) sub-threshold noise, (1,1) in step along the 135 degree diagonal,
    (1,2) in step with c0 = 0.1 (too little interaction)."""
    rng = np.random.default_rng(3)
    d_g = triangle_displacement()
    n = len(d_g)
    flows = np.zeros((n, 2, 3, 2))
    flows[:, 0, 0] = in_step_flow(d_g, 0.6, 20.0, rng)
    jumps = np.repeat(rng.uniform(-6, 6, (n // 6 + 1, 2)), 6, axis=0)[:n]
    jumps[np.abs(jumps).max(axis=1) < 3] = 4.0  # always above tau_m
    jumps[0] = 0
    flows[:, 0, 1] = jumps + rng.normal(0, 0.1, (n, 2))
    flows[:, 1, 0] = rng.uniform(-0.2, 0.2, (n, 2))  # |r| <= 0.57 < tau_n
    flows[:, 1, 1] = in_step_flow(
        d_g, 0.6, 45.0, rng
    )  # (du, dv) ~ (1, 1): the 135 deg line on screen
    flows[:, 1, 2] = in_step_flow(d_g, 0.1, -60.0, rng)
    return flows.astype(np.float32), d_g


def test_pixel_moving_with_gripper_is_segmented(scene):
    flows, d_g = scene
    r = accumulate(flows, d_g)
    assert abs(r.c0[0, 0] - 0.6) < 0.02
    assert r.r2[0, 0] > 0.95
    mask = mcor_mask(r, 0.18, 0.86)
    assert mask[0, 0]
    assert r.n_samples == len(d_g)
    assert r.indices == tuple(range(len(d_g)))


def test_perturbed_neighbour_rejected_by_mcor_accepted_by_mseg(scene):
    flows, d_g = scene
    r = accumulate(flows, d_g)
    assert r.r2[0, 1] < 0.5
    assert not mcor_mask(r, 0.18, 0.86)[0, 1]
    assert r.mseg_count[0, 1] == len(d_g) - 1  # every frame but the reference moved > tau_m
    assert mseg_mask(r, 0.47)[0, 1]
    assert flowstd_mask(r, 0.003)[0, 1]  # the ablation cannot tell it from the grasped cable


def test_static_and_subthreshold_noise_rejected_without_warnings(scene):
    flows, d_g = scene
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = accumulate(flows, d_g)
        masks = [mcor_mask(r, 0.18, 0.86), mseg_mask(r, 0.47), flowstd_mask(r, 0.003)]
    for pixel in [(0, 2), (1, 0)]:
        assert r.c0[pixel] == 0.0
        assert r.c1[pixel] == 0.0
        assert np.isnan(r.r2[pixel])
        assert r.flow_std[pixel] == 0.0
        assert r.mseg_count[pixel] == 0
        assert not any(m[pixel] for m in masks)


def test_low_interactivity_rejected_by_c0_min(scene):
    flows, d_g = scene
    r = accumulate(flows, d_g)
    assert abs(r.c0[1, 2] - 0.1) < 0.03  # (noise suppression clips its smallest flows)
    assert r.r2[1, 2] > 0.5
    assert not mcor_mask(r, 0.18, 0.0)[1, 2]
    assert mcor_mask(r, 0.05, 0.0)[1, 2]


def test_diagonal_motion_accepted_where_original_online_variant_fails(scene):
    """Motion along the 135 degree diagonal of the screen, (du, dv) ~ (1, 1) with v down."""
    flows, d_g = scene
    r = accumulate(flows, d_g)
    assert abs(r.c0[1, 1] - 0.6) < 0.02 and r.r2[1, 1] > 0.95
    assert mcor_mask(r, 0.18, 0.86)[1, 1]
    rng = np.random.default_rng(11)
    many = np.stack([in_step_flow(d_g, 0.6, 45.0, rng) for _ in range(16)], axis=1)
    many = many[:, None].astype(np.float32)  # (N, 1, 16, 2): 16 noisy copies
    ours = accumulate(many, d_g)
    assert ours.r2.min() > 0.95 and mcor_mask(ours, 0.18, 0.86).all()
    original = OriginalOnlineMCor(many.shape[1:3])
    for k in range(len(d_g)):
        original.add(many[k], d_g[k], SCALE)
    r2 = original.finish()["r2"]
    # its eigenvector sign flips between frames: most copies fall below R2_min
    assert np.median(r2) < 0.86 and (r2 < 0.86).sum() >= 10 and r2.min() < 0.1


@pytest.mark.parametrize(("tau_n", "tau_m"), [(0.67, 2.0), (0.67, 0.5), (1.0, 1.0)])
def test_matches_per_pixel_oracle_on_random_fields(tau_n, tau_m):
    rng = np.random.default_rng(7)
    n, h, w = 40, 4, 5
    d_g = triangle_displacement(n, periods=2)
    c0 = rng.uniform(0, 1, (h, w))
    angle = rng.uniform(0, 2 * np.pi, (h, w))
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
    flows = c0[None, ..., None] * direction[None] * (d_g / SCALE)[:, None, None, None]
    flows += rng.normal(0, 0.8, flows.shape)  # plenty of values near tau_n and tau_m
    flows = flows.astype(np.float32)
    r = accumulate(flows, d_g, config=SegmentationConfig(tau_n=tau_n, tau_m=tau_m))
    o = image_oracle(flows, d_g, SCALE, tau_n, tau_m)
    np.testing.assert_array_equal(r.mseg_count, o["mseg_count"])
    np.testing.assert_allclose(r.c0, o["c0"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(r.c1, o["c1"], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(r.r2, o["r2"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(r.flow_std, o["flow_std"], rtol=1e-4, atol=1e-8)
    # the full-image plain-numpy oracle (the benchmark's) agrees too
    acc = OracleAccumulator((h, w), tau_n, tau_m)
    for k in range(n):
        acc.add(flows[k], d_g[k], SCALE)
    full = acc.finish()
    np.testing.assert_allclose(r.c0, full["c0"], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(r.r2, full["r2"], rtol=1e-4, atol=1e-5)


def test_per_pixel_depth_on_tilted_plane_scales_c0():
    """Eq. 3 with Z_ak(p): on a plane tilted along u the slope scales with Z(p) / Z_gripper."""
    rng = np.random.default_rng(1)
    d_g = triangle_displacement(61, periods=2)
    n, h, w = len(d_g), 3, 8
    plane = np.linspace(0.8, 1.4, w)[None, :].repeat(h, 0).astype(np.float32)  # metres
    px = 5.0 * d_g / 0.02  # every pixel moves up to 5 px in step with the gripper
    flows = np.zeros((n, h, w, 2), np.float32)
    flows[..., 0] = px[:, None, None] + rng.normal(0, 0.05, (n, h, w))
    gripper = accumulate(flows, d_g, MetricDepth(F, Z).scale(None))
    pixel_metric = MetricDepth(F, Z, "pixel")
    per_pixel = accumulate(flows, d_g, [pixel_metric.scale(plane)] * n)
    np.testing.assert_allclose(per_pixel.c0 / gripper.c0, plane / Z, rtol=1e-5)
    np.testing.assert_allclose(per_pixel.r2, gripper.r2, atol=1e-9)


def test_pixel_depth_fallbacks():
    depth = np.array([[1.0, 0.0], [np.nan, 2.0]], np.float32)
    with_gripper = MetricDepth(100.0, 1.5, "pixel").scale(depth)
    np.testing.assert_allclose(with_gripper, np.array([[1.0, 1.5], [1.5, 2.0]]) / 100.0)
    without = MetricDepth(100.0, None, "pixel").scale(depth)
    np.testing.assert_allclose(without, np.array([[1.0, 1.5], [1.5, 2.0]]) / 100.0)  # median 1.5
    all_nan = np.full((2, 2), np.nan, np.float32)
    assert MetricDepth(100.0, 1.5, "pixel").scale(all_nan) == pytest.approx(0.015)
    with pytest.raises(InputError, match="no valid depth"):
        MetricDepth(100.0, None, "pixel").scale(all_nan)
    with pytest.raises(InputError, match="gripper depth"):
        MetricDepth(100.0, None, "gripper")
    with pytest.raises(InputError, match="depth mode"):
        MetricDepth(100.0, 1.0, "stereo")


def test_frame_order_within_action_does_not_change_result(scene):
    flows, d_g = scene
    r = accumulate(flows, d_g)
    order = np.concatenate([[0], np.random.default_rng(5).permutation(np.arange(1, len(d_g)))])
    s = accumulate(flows[order], d_g[order])
    for name in ActionResult.IMAGES:
        np.testing.assert_allclose(getattr(s, name), getattr(r, name), rtol=1e-6, atol=1e-9)


def test_one_frame_action_and_zero_gripper_motion_are_defined():
    flows = np.zeros((1, 3, 4, 2), np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        one = accumulate(flows, np.zeros(1))
        assert one.n_samples == 1
        assert np.isnan(one.c0).all() and np.isnan(one.r2).all()
        assert (one.flow_std == 0).all() and (one.mseg_count == 0).all()
        assert not mcor_mask(one, 0.18, 0.86).any()
        moving = np.random.default_rng(0).normal(0, 3, (10, 3, 4, 2)).astype(np.float32)
        still = accumulate(moving, np.zeros(10))  # the flow moves, the gripper does not
        assert np.isnan(still.c0).all() and np.isnan(still.r2).all()
        assert (still.flow_std > 0).any() and (still.mseg_count > 0).any()
        assert not mcor_mask(still, 0.18, 0.86).any()


def test_all_nan_flow_counts_as_static():
    flows = np.full((5, 2, 2, 2), np.nan, np.float32)
    flows[0] = 0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = accumulate(flows, triangle_displacement(5, periods=1))
    assert (r.mseg_count == 0).all() and (r.c0 == 0).all()


def test_bad_inputs_raise_input_error():
    acc = ActionAccumulator(0, (2, 2), SegmentationConfig())
    with pytest.raises(InputError, match="flow"):
        acc.add(np.zeros((2, 2)), 0.0, SCALE)
    with pytest.raises(InputError, match="size"):
        acc.add(np.zeros((3, 2, 2)), 0.0, SCALE)
    with pytest.raises(InputError, match="gripper displacement"):
        acc.add(np.zeros((2, 2, 2)), np.nan, SCALE)
    acc.add(np.zeros((2, 2, 2)), 0.0, SCALE)
    with pytest.raises(InputError, match="metric scale"):
        acc.add(np.ones((2, 2, 2)), 0.01, np.full((2, 2), np.nan))
    with pytest.raises(InputError, match="metric scale"):
        acc.add(np.ones((2, 2, 2)), 0.01, -1.0)
    assert acc.moments.n == 1  # a rejected sample leaves the moments untouched


def test_moving_pixels_selects_exactly_above_threshold():
    reference = np.zeros((2, 3, 2), np.float32)
    flow = np.array(
        [[[0.5, 0.5], [0.0, 0.68], [0.47, 0.0]], [[-0.6, -0.6], [0.0, 0.0], [np.nan, 5]]],
        np.float32,
    )
    indices, r = moving_pixels(flow, reference, 0.67)
    assert indices.tolist() == [0, 1, 3]  # |(0.5,0.5)| = 0.707; NaN is no motion
    np.testing.assert_allclose(r, [0.5 + 0.5j, 0.68j, -0.6 - 0.6j], rtol=1e-6)


def test_config_table_iii_rows():
    cfg = SegmentationConfig()
    assert (cfg.tau_m, cfg.tau_n, cfg.tau_s, cfg.c0_min, cfg.r2_min, cfg.delta_g) == (
        2.0,
        0.67,
        0.47,
        0.18,
        0.86,
        0.001,
    )
    assert SegmentationConfig.from_beta(0.4) == cfg
    row = SegmentationConfig.from_beta(1.0, std_min=0.01)
    assert (row.tau_s, row.c0_min, row.r2_min, row.std_min) == (0.31, 0.17, 0.66, 0.01)
    with pytest.raises(InputError, match="Table III"):
        SegmentationConfig.from_beta(0.7)
    with pytest.raises(InputError, match="tau_s"):
        SegmentationConfig(tau_s=1.5)
    with pytest.raises(InputError, match="c0_min"):
        SegmentationConfig(c0_min=-1)
    assert SegmentationConfig.from_dict(cfg.to_dict()) == cfg


def _result(c0, r2, count, n=10, std=None):
    shape = np.shape(c0)
    f = np.asarray
    return ActionResult(
        0, n, f(c0, np.float32), np.zeros(shape, np.float32), f(r2, np.float32),
        f(std if std is not None else np.zeros(shape), np.float32), f(count, np.float32),
    )  # fmt: skip


def test_masks_thresholds_are_strict_and_nan_safe():
    r = _result([[0.2, -0.3, 0.18, np.nan]], [[0.9, 0.9, 0.9, 0.99]], [[5, 4.7, 4, 10]])
    assert mcor_mask(r, 0.18, 0.86).tolist() == [[True, True, False, False]]
    assert mseg_mask(r, 0.47).tolist() == [[True, False, False, True]]
    s = _result([[0.0, 0.0]], [[np.nan, np.nan]], [[0, 0]], std=[[0.004, 0.003]])
    assert flowstd_mask(s, 0.003).tolist() == [[True, False]]


def test_votes_union_intersection_and_multigrasp():
    a = np.array([[1, 1, 0]], bool)
    b = np.array([[1, 0, 0]], bool)
    v = vote_image([a, b])
    assert v.tolist() == [[2, 1, 0]]
    assert union(v).tolist() == [[True, True, False]]
    assert intersection(v, 2).tolist() == [[True, False, False]]
    assert not intersection(v, 0).any()
    assert vote_image([], (1, 3)).tolist() == [[0, 0, 0]]
    with pytest.raises(InputError):
        vote_image([a, np.ones((2, 2), bool)])

    def grasp(c0_row):
        r = _result([c0_row], [[0.9] * 3], [[0] * 3])
        return SegmentationResult("g", (3, 1), [r, r], SegmentationConfig())

    votes, n_actions = multi_grasp_votes([grasp([1, 1, 0]), grasp([1, 0, 0])], "mcor")
    assert votes.tolist() == [[4, 2, 0]] and n_actions == 4
    acc = VoteAccumulator()
    acc.add_result(grasp([1, 0, 1]), "mcor")
    assert acc.at_least(2).tolist() == [[True, False, True]]
    with pytest.raises(InputError, match="method"):
        acc.add_result(grasp([1, 0, 1]), "sam")


def test_vote_overlay_colours_votes_green():
    rgb = np.full((20, 20, 3), 100, np.uint8)
    votes = np.zeros((20, 20), np.uint16)
    votes[2:4, 2:4] = 1
    votes[6:8, 6:8] = 2
    grasp = np.zeros((20, 20), bool)
    grasp[12:16, 12:16] = True
    out = vote_overlay(rgb, votes, grasp, 2)
    assert out.shape == rgb.shape and out.dtype == np.uint8
    assert out[7, 7, 1] > out[3, 3, 1] > out[0, 0, 1]  # more votes, brighter green
    assert out[3, 3, 1] > out[3, 3, 0]
    assert out[14, 14, 0] == 255  # the grasp marker
    with pytest.raises(InputError):
        vote_overlay(rgb[:10], votes)
