"""Online MCor (cablekit.interactive.online): frames flowed against each action's first image.

The synthetic sequence of tests/synthetic.py starts every action at rest, so each
action's first kept image R is pixel for pixel the target image T: there the
online result must equal the offline one exactly. A target in which the moved
cable lies a known shift away from where it was in R tests the mapping (O1-O3).
"""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from synthetic import SyntheticSpec, synthetic_frames

from cablekit.cli import main
from cablekit.errors import InputError
from cablekit.flow.base import warp_by_flow
from cablekit.interactive import (
    ActionAccumulator,
    MetricDepth,
    OnlineSegmentationSession,
    SegmentationConfig,
    SessionOptions,
    segment_sequence,
)
from cablekit.interactive.moments import finalize_moments
from cablekit.interactive.reference_map import (
    map_moments_to_target,
    map_result_to_target,
    reference_pixels,
)
from cablekit.interactive.result import ActionResult
from cablekit.io import read_mask
from cablekit.sequence import Frame, in_memory_sequence, split_actions

SPEC = SyntheticSpec(size=(96, 72), focal=150.0, thickness=8, step=0.004, periods=2)
#: Every validity rule on: arm masks, photometric check, forward-backward check.
CHECKS = SegmentationConfig(use_arm_masks=True, photometric_max=40.0, fb_max=1.0)


class ExactFlow:
    """Known flows: ``flow(a, b)`` looked up by which images ``a`` and ``b`` are.

    ``forward[k]``: from the first image of ``k``'s action (which is also the
    synthetic target) to image k; ``to_reference``: from a given target to the
    references; a backward call (no index) returns the negated forward flow.
    """

    name = "exact"

    def __init__(self, frames, forward, target=None, to_reference=None):
        self.index_of = {id(f.rgb): f.index for f in frames}
        self.forward = forward
        self.target = target
        self.to_reference = to_reference
        self.calls = 0

    def __call__(self, a, b, *, index=None):
        self.calls += 1
        if index is None:  # backward: image k -> its target / reference
            return -self.forward[self.index_of[id(a)]]
        if self.target is not None and a is self.target:
            return self.to_reference
        return self.forward[index]


def with_arm_masks(frames):
    """The frames with an 'arm' square over part of the moved cable, moving with k."""
    out = []
    for f in frames:
        arm = None
        if f.action >= 0:
            arm = np.zeros(f.rgb.shape[:2], bool)
            x = 20 + (f.index % 7)
            arm[28:40, x : x + 10] = True
        out.append(Frame(f.index, f.rgb, f.depth, arm, f.gripper_position, f.action))
    return out


@pytest.fixture(scope="module")
def synthetic():
    frames, truth, metadata = synthetic_frames(SPEC)
    frames = with_arm_masks(frames)
    return in_memory_sequence("synthetic", frames, metadata), frames, truth


def same_images(a: list[ActionResult], b: list[ActionResult]) -> None:
    """Bit-identical images, NaN where the other is NaN."""
    assert [(r.action, r.n_samples, r.indices) for r in a] == [
        (r.action, r.n_samples, r.indices) for r in b
    ]
    for x, y in zip(a, b, strict=True):
        for name in (*ActionResult.IMAGES, "valid_count"):
            assert np.array_equal(getattr(x, name), getattr(y, name), equal_nan=True), name


@pytest.mark.parametrize("threaded", [True, False])
def test_online_equals_offline_exactly_where_reference_and_target_coincide(synthetic, threaded):
    sequence, frames, truth = synthetic
    for a in range(2):  # each action starts at rest: R is the target image, pixel for pixel
        first = frames[int(split_actions(sequence, 0.001)[a].indices[0])]
        assert np.array_equal(first.rgb, frames[-1].rgb)
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    options = SessionOptions(threaded=threaded)
    offline = segment_sequence(sequence, ExactFlow(frames, truth["flows"]), CHECKS, metric)
    flow = ExactFlow(frames, truth["flows"])
    online = segment_sequence(sequence, flow, CHECKS, metric, options=options, online=True)
    same_images(online.actions, offline.actions)
    for method in ("mcor", "mseg", "flowstd"):
        for x, y in zip(online.masks(method), offline.masks(method), strict=True):
            assert np.array_equal(x, y)
    # the checks did act: arm-covered and reference-invalid pixels are undefined in both
    assert np.isnan(online.actions[0].c0).sum() == np.isnan(offline.actions[0].c0).sum() > 50
    votes = online.votes("mcor")  # arm squares, photometric and backward checks cost recall
    assert (votes[truth["moved"]] >= 1).mean() > 0.75 and (votes[truth["moved"]] == 2).mean() > 0.6
    assert not votes[~truth["moved"]].any()
    n_kept = sum(r.n_samples for r in online.actions)
    # online: the references are not flowed; each other sample forward + backward; 2 to R
    assert flow.calls == 2 * (n_kept - 2) + 2
    assert online.online["target_flows"] == 2 and online.online["outside_pixels"] == {
        "0": 0,
        "1": 0,
    }
    assert 0 < online.timings.latency < offline.timings.latency


def shifted(mask: np.ndarray, shift) -> np.ndarray:
    """``out(p) = mask(p + shift)`` (integer shift (du, dv); False where it leaves the image)."""
    h, w = mask.shape
    rows, cols = np.mgrid[0:h, 0:w]
    r, c = rows + int(shift[1]), cols + int(shift[0])
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    out = np.zeros_like(mask)
    out[inside] = mask[r[inside], c[inside]]
    return out


def moved_target(frames, truth, shift):
    """A target in which the moved cable (and a 3 px band around it) lies ``-shift`` px
    from where it was in R: ``T(p) = R(p + phi_a1(p))`` with ``phi_a1 = shift`` on the
    band, 0 elsewhere. Returns the target frame, ``phi_a1`` and the band (target frame)."""
    reference = frames[-1].rgb  # = every action's first image
    in_r = cv2.dilate(truth["moved"].astype(np.uint8), np.ones((7, 7), np.uint8)) > 0
    band = shifted(in_r, shift)
    phi = np.zeros((*band.shape, 2), np.float32)
    phi[band] = shift
    image = warp_by_flow(reference, phi, cv2.INTER_NEAREST)
    target = Frame(frames[-1].index, image, frames[-1].depth, None, frames[-1].gripper_position, -1)
    return target, phi, band


def composed_flows(forward, phi):
    """(O1): ``phi_ak(p) = phi_a1(p) + psi_k(p + phi_a1(p))`` (integer phi: exact)."""
    return [phi + warp_by_flow(f, phi, cv2.INTER_NEAREST) for f in forward]


def test_a_cable_moved_between_reference_and_target_is_mapped_as_derived(synthetic):
    sequence, frames, truth = synthetic
    shift = np.array([3.0, -2.0], np.float32)
    target, phi, band = moved_target(frames, truth, shift)
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    config = SegmentationConfig(photometric_max=40.0)
    online_flow = ExactFlow(frames, truth["flows"], target.rgb, phi)
    session = OnlineSegmentationSession(
        online_flow, metric, config, plan=split_actions(sequence, 0.001)
    )
    for f in frames[:-1]:
        session.add_frame(f)
    session.set_target(target)
    online = session.result()
    # offline on the same target with the composed flows phi_ak (O1): the same numbers
    moved_seq = in_memory_sequence("moved", [*frames[:-1], target], sequence.metadata)
    offline_flow = ExactFlow(frames, composed_flows(truth["flows"], phi))
    offline = segment_sequence(moved_seq, offline_flow, config, metric)
    for x, y in zip(online.actions, offline.actions, strict=True):
        for name in ActionResult.IMAGES:  # float32 round-off of (phi_a1 + psi) - phi_a1
            np.testing.assert_allclose(getattr(x, name), getattr(y, name), rtol=2e-4, atol=2e-6)
    assert [m.sum() for m in online.masks("mcor")] == [m.sum() for m in offline.masks("mcor")]
    # concrete: the cable now at p (in the band) is read at p + (3, -2) in R
    reference_c0 = segment_sequence(sequence, ExactFlow(frames, truth["flows"]), config, metric)
    r0 = reference_c0.actions[1].c0
    rows, cols = np.nonzero(band)
    np.testing.assert_array_equal(online.actions[1].c0[rows, cols], r0[rows - 2, cols + 3])
    moved_now = shifted(truth["moved"], (3, -2))  # the moved cable, where T shows it
    votes, in_r = online.votes("mcor"), reference_c0.votes("mcor")
    rows, cols = np.nonzero(moved_now)
    assert np.array_equal(votes[rows, cols], in_r[rows - 2, cols + 3])  # they moved with it
    assert (votes[moved_now] >= 1).mean() > 0.85  # measured 0.90
    assert np.array_equal(votes[~band], in_r[~band])  # phi_a1 = 0 there: read in place
    # R's images read as if they were T's (no mapping) miss the cable by the shift
    assert (in_r[moved_now] >= 1).mean() < 0.75  # measured 0.72
    # a fractional flow reads the nearest pixel: 2.6, -1.7 gives the same images
    phi_frac = np.where(band[..., None], np.float32([2.6, -1.7]), np.float32(0))
    source, inside = reference_pixels(phi_frac)
    assert np.array_equal(source, reference_pixels(phi)[0]) and inside.all()


def test_pixels_mapped_outside_the_reference_are_undefined(synthetic):
    _, frames, truth = synthetic
    h, w = SPEC.size[1], SPEC.size[0]
    phi = np.zeros((h, w, 2), np.float32)
    phi[..., 0] = 5.0  # the whole scene 5 px to the right in R: the last 5 columns leave it
    target = Frame(frames[-1].index, frames[-1].rgb, None, None, frames[-1].gripper_position, -1)
    flow = ExactFlow(frames, truth["flows"], target.rgb, phi)
    session = OnlineSegmentationSession(
        flow, MetricDepth(SPEC.focal, SPEC.depth), SegmentationConfig(use_arm_masks=False)
    )
    for f in frames[:-1]:
        session.add_frame(f)
    session.set_target(target)
    result = session.result()
    assert session.online_timings.outside == {0: 5 * h, 1: 5 * h}
    for a in result.actions:
        for name in (*ActionResult.IMAGES, "valid_count"):
            assert np.isnan(getattr(a, name)[:, -5:]).all()
        assert not np.isnan(a.mseg_count[:, :-5]).any()
        assert (a.valid_count[:, :-5] == a.n_samples).all()  # no sample excluded elsewhere


def test_gathering_the_moments_then_fitting_equals_fitting_then_gathering():
    """(O4) with excluded samples, a reference-invalid pixel and pixels mapped outside."""
    rng = np.random.default_rng(3)
    shape, n = (6, 7), 12
    d_g = 0.002 * np.sin(np.linspace(0, 4 * np.pi, n))
    acc = ActionAccumulator(0, shape, SegmentationConfig())
    for k in range(n):
        flow = (rng.normal(0, 0.5, (*shape, 2)) + 900 * d_g[k]).astype(np.float32)
        invalid = rng.random(shape) < (0.05 if k == 0 else 0.2)
        acc.add(flow, d_g[k], 0.002, index=k, invalid=invalid)
    phi = rng.normal(0, 1.5, (*shape, 2)).astype(np.float32)
    source, inside = reference_pixels(phi)
    assert 0 < (~inside).sum() < inside.size
    min_valid = (3.0, 0.5)
    fitted_then_mapped = map_result_to_target(
        finalize_moments(acc.moments, 0, (), min_valid), source, inside
    )
    mapped_then_fitted = finalize_moments(
        map_moments_to_target(acc.moments, source, inside), 0, (), min_valid
    )
    for name in (*ActionResult.IMAGES, "valid_count"):
        a, b = getattr(fitted_then_mapped, name), getattr(mapped_then_fitted, name)
        assert np.array_equal(a, b, equal_nan=True), name


def test_memory_is_bounded_whatever_the_number_of_frames():
    held = {}
    for periods in (1, 3):
        spec = SyntheticSpec(size=(96, 72), focal=150.0, thickness=8, step=0.004, periods=periods)
        frames, truth, metadata = synthetic_frames(spec)
        plan = split_actions(in_memory_sequence("s", frames, metadata), 0.001)
        session = OnlineSegmentationSession(
            ExactFlow(frames, truth["flows"]), MetricDepth(150.0, 1.0), plan=plan
        )
        for f in frames[:-1]:
            session.add_frame(f)
        session.wait_caught_up()
        before = session.held_bytes()
        session.set_target(frames[-1])
        result = session.result()
        held[periods] = (sum(r.n_samples for r in result.actions), before, session.held_bytes())
    (n1, before1, after1), (n3, before3, after3) = held[1], held[3]
    assert n3 > 2.5 * n1  # three times the frames...
    # ...the same bytes: per action R's image (96 x 72 x 3) and five float32 fit images
    per_action = 96 * 72 * 3 + 5 * 96 * 72 * 4
    assert before1 == before3 == 2 * per_action
    assert after1 == after3 == 2 * 5 * 96 * 72 * 4


def test_known_directions_stream_every_flow_before_the_target(synthetic):
    sequence, frames, truth = synthetic
    plan = split_actions(sequence, 0.001)
    directions = {p.action: p.direction for p in plan}
    config = SegmentationConfig(photometric_max=40.0)
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    flow = ExactFlow(frames, truth["flows"])
    session = OnlineSegmentationSession(flow, metric, config, directions=directions)
    for f in frames[:-1]:
        session.add_frame(f)
    session.wait_caught_up()
    n_kept = sum(len(p) for p in plan)
    assert flow.calls == n_kept - 2  # every kept frame but the references, before the target
    session.set_target(frames[-1])
    online = session.result()
    assert flow.calls == n_kept  # the target adds one flow per action
    offline = segment_sequence(sequence, ExactFlow(frames, truth["flows"]), config, metric)
    same_images(online.actions, offline.actions)


def test_online_refuses_the_oracle_a_second_target_and_frames_after_it(synthetic):
    _, frames, truth = synthetic

    class Oracle(ExactFlow):
        name = "oracle"

    with pytest.raises(InputError, match="oracle flow holds flows from the target"):
        OnlineSegmentationSession(Oracle(frames, truth["flows"]), MetricDepth(150.0, 1.0))
    session = OnlineSegmentationSession(
        ExactFlow(frames, truth["flows"]),
        MetricDepth(150.0, 1.0),
        options=SessionOptions(threaded=False),
    )
    session.add_frame(frames[5])
    session.set_target(frames[-1])
    with pytest.raises(InputError, match="the target image is the last one"):
        session.add_frame(frames[6])
    with pytest.raises(InputError, match="already has its target"):
        session.set_target(frames[-1])
    assert session.result().actions[0].n_samples == 1


def _f04(mask: np.ndarray, truth: np.ndarray) -> float:
    from cablekit.evaluate.metrics import segmentation_metrics

    return segmentation_metrics(mask, truth, beta=0.4).f_beta


def test_segment_online_command_matches_offline(tmp_path, capsys):
    seq = tmp_path / "S"
    argv = ["simulate", "sequence", "--out", str(seq), "--width", "160", "--height", "90"]
    assert main([*argv, "--frames-per-period", "6", "--flow-every", "0", "--seed", "5"]) == 0
    capsys.readouterr()
    assert main(["segment", str(seq), "--out", str(tmp_path / "off")]) == 0
    assert main(["segment", str(seq), "--out", str(tmp_path / "on"), "--online"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("online: result ") and "s after the target image (2 " in out[-1]
    docs = {m: json.loads((tmp_path / m / "result.json").read_text()) for m in ("off", "on")}
    assert docs["off"]["extra"]["online"] == {"enabled": False}
    online = docs["on"]["extra"]["online"]
    assert online["enabled"] is True and online["target_flows"] == 2
    assert 0 < docs["on"]["timings"]["latency_s"] < docs["off"]["timings"]["latency_s"]
    cable = json.loads((seq / "ground_truth" / "cables.json").read_text())["grasp"]["cable"]
    truth = read_mask(seq / "ground_truth" / f"instance_mask_{cable:02d}.png")
    pixels, scores = {}, {}
    for m in ("off", "on"):
        masks = [read_mask(tmp_path / m / f"mask_action_{a:02d}.png") for a in range(2)]
        pixels[m] = [int(x.sum()) for x in masks]
        scores[m] = _f04(masks[0] | masks[1], truth)
    # measured: offline 44 and 41 px (F_0.4 of the union 0.557), online 46 and 49 px (0.558)
    for a in range(2):
        assert abs(pixels["on"][a] - pixels["off"][a]) <= 0.25 * pixels["off"][a]
    assert abs(scores["on"] - scores["off"]) < 0.05
