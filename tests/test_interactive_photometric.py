"""Photometric consistency check: occluded samples dropped, exact against the oracle."""

from __future__ import annotations

import numpy as np
import pytest
from mcor_oracle import image_oracle
from test_interactive import SCALE, in_step_flow, triangle_displacement

from cablekit.errors import InputError
from cablekit.interactive import ActionAccumulator, SegmentationConfig, mcor_mask
from cablekit.interactive.photometric import photometric_mismatch, remap_points

CHECK = SegmentationConfig.from_beta(1.0, photometric_max=30.0)  # c0 > 0.17, R^2 > 0.66


def bilinear(image: np.ndarray, x: float, y: float) -> np.ndarray:
    """Clarity-first bilinear interpolation at one point inside the image."""
    x0, y0 = min(int(x), image.shape[1] - 2), min(int(y), image.shape[0] - 2)
    fx, fy = x - x0, y - y0
    im = image.astype(np.float64)
    top = (1 - fx) * im[y0, x0] + fx * im[y0, x0 + 1]
    bottom = (1 - fx) * im[y0 + 1, x0] + fx * im[y0 + 1, x0 + 1]
    return (1 - fy) * top + fy * bottom


def test_remap_points_is_bilinear_interpolation():
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (9, 11, 3), np.uint8)
    x = rng.uniform(0, 10, 3000)
    y = rng.uniform(0, 8, 3000)  # > one row of 1024 maps
    x[:3], y[:3] = [0.0, 10.0, 10.0], [0.0, 8.0, 3.25]  # on the border, exactly
    ours = remap_points(image, x, y)
    expected = np.array([bilinear(image, a, b) for a, b in zip(x, y, strict=True)])
    assert ours.shape == (3000, 3) and ours.dtype == np.uint8
    assert np.abs(ours - expected).max() <= 1.0  # rounding to uint8 (and OpenCV weights)
    assert np.abs(ours - expected).mean() < 0.3


def test_mismatch_true_shift_passes_wrong_flow_and_outside_fail():
    rng = np.random.default_rng(1)
    target = rng.integers(0, 256, (20, 30, 3), np.uint8)
    image = np.roll(target, 3, axis=1)  # everything 3 px to the right
    flow = np.zeros((20, 30, 2), np.float32)
    flow[..., 0] = 3.0
    inner = np.flatnonzero((np.arange(20 * 30) % 30) < 27)  # x + 3 stays inside
    assert not photometric_mismatch(target, image, flow, inner, 0.0).any()
    zero = np.zeros_like(flow)
    fails = photometric_mismatch(target, image, zero, inner, 30.0)
    assert fails.mean() > 0.7  # random texture: most pixels differ by > 30 somewhere
    edge = np.array([29, 59])  # x = 29 + 3 is outside the image
    assert photometric_mismatch(target, image, flow, edge, 255.0).all()
    assert photometric_mismatch(target, image, flow, np.array([], int), 0.0).shape == (0,)


def test_mismatch_rejects_images_of_another_size():
    flow = np.zeros((4, 5, 2), np.float32)
    with pytest.raises(InputError, match="image: expected an RGB image of size 5x4"):
        photometric_mismatch(np.zeros((4, 5, 3)), np.zeros((4, 6, 3)), flow, np.array([0]), 1.0)


WIDTH, COLUMNS = 64, (10, 30, 50)
GREY, RED = (128, 128, 128), (200, 30, 30)


@pytest.fixture
def swept_scene():
    """A 1 x 64 image; three pixels of interest, target colours grey, red, red.

    Column 10: background that the moved cable covers whenever d_g > 0 (the flow then
    copies the cable's motion and the matched point is red). Column 30: the cable, in
    step with the gripper (c0 = 0.6), always matched to red. Column 50: the cable, but
    in 10 samples the flow is garbage and the matched point is grey background.
    Returns flows (N, 1, 3, 2) of the three pixels, d_g, the target, the images and the
    validity the check should give (moving, mismatched samples after the reference)."""
    rng = np.random.default_rng(4)
    d_g = triangle_displacement()
    n = len(d_g)
    flows = np.zeros((n, 3, 2))
    covered = d_g > 0
    flows[:, 0] = rng.normal(0, 0.1, (n, 2))
    flows[covered, 0] = in_step_flow(d_g[covered], 0.6, 0.0, rng)
    flows[:, 1] = in_step_flow(d_g, 0.6, 0.0, rng)
    flows[:, 2] = in_step_flow(d_g, 0.6, 0.0, rng)
    garbage = np.arange(40, 50)
    jump = rng.uniform(2, 8, len(garbage)) * rng.choice([-1, 1], len(garbage))
    flows[garbage, 2] = np.stack([jump, np.zeros_like(jump)], 1)  # moving, so checked
    target = np.full((1, WIDTH, 3), GREY, np.uint8)
    target[0, list(COLUMNS[1:])] = RED
    images, valid = [], np.ones((n, 3), bool)
    for k in range(n):
        red = [bool(covered[k]), True, k not in garbage]
        image = np.full((1, WIDTH, 3), GREY, np.uint8)
        for column, f, is_red in zip(COLUMNS, flows[k], red, strict=True):
            x = column + f[0]
            image[0, int(np.floor(x)) : int(np.floor(x)) + 2] = RED if is_red else GREY
        images.append(image)
        moving = np.hypot(*(flows[k] - flows[0]).T) > 0.67
        valid[k] = ~(moving & (np.array(red) != np.array([False, True, True])))
    valid[0] = True  # the reference sample is never tested
    full = np.zeros((n, 1, WIDTH, 2), np.float32)
    full[:, 0, list(COLUMNS)] = flows
    full[:, 0, :, 1] = 0.0  # rows stay in the 1-pixel-high image
    return full, d_g, target, images, valid


def accumulate(flows, d_g, target, images, config):
    acc = ActionAccumulator(0, flows.shape[1:3], config, target)
    for k in range(len(d_g)):
        acc.add(flows[k], d_g[k], SCALE, index=k, image=images[k])
    return acc.result()


def test_swept_background_rejected_with_the_check_accepted_without(swept_scene):
    flows, d_g, target, images, _ = swept_scene
    paper = SegmentationConfig.from_beta(1.0)
    without = accumulate(flows, d_g, target, images, paper)
    assert without.c0[0, 10] > 0.25 and mcor_mask(without, paper.c0_min, paper.r2_min)[0, 10]
    checked = accumulate(flows, d_g, target, images, CHECK)
    assert checked.c0[0, 10] == 0.0  # every kept sample is static
    assert not mcor_mask(checked, CHECK.c0_min, CHECK.r2_min)[0, 10]


def test_consistent_cable_unchanged_and_garbage_samples_dropped(swept_scene):
    flows, d_g, target, images, _ = swept_scene
    without = accumulate(flows, d_g, target, images, SegmentationConfig.from_beta(1.0))
    checked = accumulate(flows, d_g, target, images, CHECK)
    for image in ("c0", "c1", "r2", "flow_std", "mseg_count"):
        assert getattr(checked, image)[0, 30] == pytest.approx(getattr(without, image)[0, 30])
    assert abs(without.c0[0, 50] - 0.6) > 0.05 or without.r2[0, 50] < 0.86  # garbage hurts
    assert abs(checked.c0[0, 50] - 0.6) < 0.02 and checked.r2[0, 50] > 0.95


def test_check_is_exact_against_the_oracle_with_dropped_samples(swept_scene):
    flows, d_g, target, images, valid = swept_scene
    checked = accumulate(flows, d_g, target, images, CHECK)
    cols = list(COLUMNS)
    oracle = image_oracle(flows[:, :, cols], d_g, SCALE, 0.67, 2.0, valid=valid[:, None, :])
    np.testing.assert_allclose(checked.c0[:, cols], oracle["c0"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(checked.r2[:, cols], oracle["r2"], rtol=1e-6, atol=1e-9)
    assert checked.valid_count[0, 50] == len(d_g) - 10


def test_reference_sample_is_not_checked(swept_scene):
    flows, d_g, target, images, _ = swept_scene
    images = list(images)
    images[0] = np.zeros_like(images[0])  # nothing matches in the reference image
    checked = accumulate(flows, d_g, target, images, CHECK)
    assert abs(checked.c0[0, 30] - 0.6) < 0.02 and not np.isnan(checked.r2[0, 30])


def test_config_photometric_max_round_trip_and_validation():
    assert SegmentationConfig().photometric_max is None  # the paper's formulation
    cfg = SegmentationConfig(photometric_max=25.0)
    assert cfg.to_dict()["photometric_max"] == 25.0
    assert SegmentationConfig.from_dict(cfg.to_dict()) == cfg
    assert SegmentationConfig.from_dict(SegmentationConfig().to_dict()).photometric_max is None
    with pytest.raises(InputError, match="photometric_max: expected a finite non-negative"):
        SegmentationConfig(photometric_max=-1.0)


def test_evaluation_cache_is_keyed_by_the_photometric_threshold(swept_scene, tmp_path):
    from cablekit.evaluate import EvaluationOptions
    from cablekit.evaluate.cache import (
        cache_dir,
        cache_is_current,
        write_cached_result,
    )
    from cablekit.interactive import SegmentationResult
    from cablekit.interactive.result_folder import read_segmentation_result

    assert cache_dir(tmp_path, "dis", "gripper", "s", "off", 30.0).parent.name == "dis-gripper-pc30"
    assert (
        cache_dir(tmp_path, "dis", "gripper", "s", "on", 12.5).parent.name
        == "dis-gripper-arm-pc12.5"
    )
    flows, d_g, target, images, _ = swept_scene
    action = accumulate(flows, d_g, target, images, CHECK)
    result = SegmentationResult("s", (WIDTH, 1), [action], CHECK, flow="dis", depth_mode="gripper")
    write_cached_result(tmp_path / "pc", result)
    assert cache_is_current(tmp_path / "pc", EvaluationOptions(photometric_max=30.0))
    assert not cache_is_current(tmp_path / "pc", EvaluationOptions(photometric_max=20.0))
    assert not cache_is_current(tmp_path / "pc", EvaluationOptions(photometric_max=None))
    back = read_segmentation_result(tmp_path / "pc").actions[0]  # N_a(p) is stored too
    np.testing.assert_array_equal(back.valid_count, action.valid_count)
    assert back.valid_count[0, 50] == len(d_g) - 10
