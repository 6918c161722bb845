"""Arm-occlusion-aware MSeg / MCor / ablation: per-sample validity against the oracle.

The oracle (tests/mcor_oracle.py, ``valid=``) simply drops the invalid samples
before Eq. 1-4; cablekit keeps per-pixel correction images instead.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from mcor_oracle import image_oracle, pixel_oracle
from test_interactive import SCALE, in_step_flow, triangle_displacement

from cablekit.errors import InputError
from cablekit.interactive import (
    ActionAccumulator,
    MetricDepth,
    SegmentationConfig,
    SessionOptions,
    flowstd_mask,
    mcor_mask,
    mseg_mask,
    segment_sequence,
)
from cablekit.interactive.accumulator import arm_invalid_mask
from cablekit.sequence import Frame, SequenceMetadata, in_memory_sequence

ARM = SegmentationConfig(use_arm_masks=True)


def accumulate(flows, d_g, invalid=None, config=ARM, order=None):
    """Feed (N, H, W, 2) flows; ``invalid`` (N, H, W) bool; ``order`` of samples 1..N-1."""
    acc = ActionAccumulator(0, flows.shape[1:3], config)
    order = range(len(d_g)) if order is None else order
    for k in order:
        acc.add(
            flows[k], d_g[k], SCALE, index=int(k), invalid=None if invalid is None else invalid[k]
        )
    return acc.result()


@pytest.fixture
def occluded_scene():
    """1 x 3 image. (0,0): static background that the arm covers whenever d_g > 0, where the
    flow (matched to the moving arm) follows the gripper; (0,1): cable in step with the
    gripper (c0 = 0.6), covered by the arm in 8 samples with wild flow there; (0,2): cable
    in step, covered in the reference image."""
    rng = np.random.default_rng(5)
    d_g = triangle_displacement()
    n = len(d_g)
    flows = np.zeros((n, 1, 3, 2))
    invalid = np.zeros((n, 1, 3), bool)
    covered = d_g > 0
    flows[:, 0, 0] = rng.normal(0, 0.1, (n, 2))
    flows[covered, 0, 0] = in_step_flow(d_g[covered], 0.6, 30.0, rng)
    invalid[covered, 0, 0] = True
    flows[:, 0, 1] = in_step_flow(d_g, 0.6, -20.0, rng)
    brief = np.arange(40, 48)
    flows[brief, 0, 1] = rng.uniform(-25, 25, (len(brief), 2))
    invalid[brief, 0, 1] = True
    flows[:, 0, 2] = in_step_flow(d_g, 0.6, 70.0, rng)
    invalid[:3, 0, 2] = True
    return flows.astype(np.float32), d_g, invalid


def test_garbage_flow_under_the_arm_rejected_with_masks_accepted_without(occluded_scene):
    flows, d_g, invalid = occluded_scene
    cfg = SegmentationConfig.from_beta(1.0, use_arm_masks=True)  # c0 > 0.17, R^2 > 0.66
    without = accumulate(flows, d_g, None, cfg)
    assert without.c0[0, 0] > 0.25 and without.r2[0, 0] > 0.7
    assert mcor_mask(without, cfg.c0_min, cfg.r2_min)[0, 0]
    masked = accumulate(flows, d_g, invalid, cfg)
    assert masked.c0[0, 0] == 0.0  # every valid sample is static (suppressed as noise)
    assert np.isnan(masked.r2[0, 0])
    assert masked.valid_count[0, 0] == np.count_nonzero(~invalid[:, 0, 0])
    assert not mcor_mask(masked, cfg.c0_min, cfg.r2_min)[0, 0]
    assert not mseg_mask(masked, cfg.tau_s)[0, 0] and not flowstd_mask(masked, 0.003)[0, 0]


def test_briefly_covered_cable_keeps_its_slope(occluded_scene):
    flows, d_g, invalid = occluded_scene
    without = accumulate(flows, d_g)
    masked = accumulate(flows, d_g, invalid)
    assert abs(without.c0[0, 1] - 0.6) > 0.05 or without.r2[0, 1] < 0.86  # garbage hurts
    assert abs(masked.c0[0, 1] - 0.6) < 0.02 and masked.r2[0, 1] > 0.95
    assert mcor_mask(masked, ARM.c0_min, ARM.r2_min)[0, 1]
    assert masked.valid_count[0, 1] == len(d_g) - 8
    # MSeg: count of valid moving samples scaled to N_a (tau_s * N_a(p) threshold).
    valid = ~invalid[:, 0, 1]
    fit = pixel_oracle(flows[:, 0, 1], d_g, SCALE, valid=valid)
    expected = fit.mseg_count * len(d_g) / valid.sum()
    assert masked.mseg_count[0, 1] == pytest.approx(expected, rel=1e-6)


def test_pixel_covered_in_reference_is_undefined_and_never_masked(occluded_scene):
    flows, d_g, invalid = occluded_scene
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        masked = accumulate(flows, d_g, invalid)
    for image in (masked.c0, masked.c1, masked.r2, masked.flow_std, masked.mseg_count):
        assert np.isnan(image[0, 2])
    assert np.isnan(masked.valid_count[0, 2])
    for mask in (mcor_mask(masked, 0.0, 0.0), mseg_mask(masked, 0.0), flowstd_mask(masked, 0.0)):
        assert not mask[0, 2]
    without = accumulate(flows, d_g)
    assert abs(without.c0[0, 2] - 0.6) < 0.02  # defined without masks


@pytest.fixture
def random_scene():
    """6 x 7 image of in-step, jumping and static pixels with random arm blobs per sample."""
    rng = np.random.default_rng(9)
    d_g = triangle_displacement(61)
    n, h, w = len(d_g), 6, 7
    flows = rng.normal(0, 0.1, (n, h, w, 2))
    kinds = rng.integers(0, 3, (h, w))
    for i in range(h):
        for j in range(w):
            if kinds[i, j] == 0:
                flows[:, i, j] = in_step_flow(d_g, rng.uniform(0.2, 1.0), rng.uniform(0, 360), rng)
            elif kinds[i, j] == 1:
                flows[:, i, j] = np.repeat(rng.uniform(-6, 6, (n // 5 + 1, 2)), 5, axis=0)[:n]
    invalid = rng.random((n, h, w)) < rng.uniform(0.0, 0.9, (1, h, w))  # some pixels mostly
    invalid[:, 0, :3] = False  # never covered
    invalid[0] &= rng.random((h, w)) < 0.15  # a few pixels covered in the reference
    return flows.astype(np.float32), d_g, invalid


def _assert_equals_oracle(result, oracle, n):
    undefined = np.isnan(oracle["flow_std"])
    assert undefined.any() and not undefined.all()
    for name in ("c0", "c1", "r2", "flow_std", "mseg_count"):
        assert np.array_equal(np.isnan(getattr(result, name))[undefined], undefined[undefined])
    ok = ~undefined
    np.testing.assert_allclose(result.flow_std[ok], oracle["flow_std"][ok], rtol=1e-5, atol=1e-9)
    scaled = oracle["mseg_count"] * n / oracle["n_valid"]
    np.testing.assert_allclose(result.mseg_count[ok], scaled[ok], rtol=1e-6)
    np.testing.assert_array_equal(result.valid_count[ok], oracle["n_valid"][ok])
    fitted = ok & np.isfinite(oracle["r2"])
    assert fitted.sum() > 10
    np.testing.assert_allclose(result.c0[fitted], oracle["c0"][fitted], rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(result.c1[fitted], oracle["c1"][fitted], rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(result.r2[fitted], oracle["r2"][fitted], atol=1e-5)
    np.testing.assert_array_equal(np.isnan(result.r2[ok]), np.isnan(oracle["r2"][ok]))


def test_equals_oracle_with_per_sample_exclusion(random_scene):
    flows, d_g, invalid = random_scene
    result = accumulate(flows, d_g, invalid)
    oracle = image_oracle(flows, d_g, SCALE, ARM.tau_n, ARM.tau_m, valid=~invalid)
    _assert_equals_oracle(result, oracle, len(d_g))
    # pixels never covered are exactly as without masks
    plain = accumulate(flows, d_g, None, SegmentationConfig())
    np.testing.assert_array_equal(result.c0[0, :3], plain.c0[0, :3])
    np.testing.assert_array_equal(result.mseg_count[0, :3], plain.mseg_count[0, :3])


def test_frame_order_does_not_matter(random_scene):
    flows, d_g, invalid = random_scene
    base = accumulate(flows, d_g, invalid)
    order = [0, *np.random.default_rng(2).permutation(np.arange(1, len(d_g))).tolist()]
    shuffled = accumulate(flows, d_g, invalid, order=order)
    for name in ("c0", "c1", "r2", "flow_std", "mseg_count", "valid_count"):
        np.testing.assert_allclose(
            getattr(shuffled, name), getattr(base, name), rtol=1e-6, atol=1e-10
        )


def test_too_few_valid_samples_is_undefined():
    d_g = triangle_displacement(40)
    flows = np.zeros((40, 1, 2, 2), np.float32)
    flows[:, 0, 0] = in_step_flow(d_g, 0.6, 0.0, np.random.default_rng(0))
    flows[:, 0, 1] = flows[:, 0, 0]
    invalid = np.zeros((40, 1, 2), bool)
    invalid[1:32, 0, 0] = True  # 9 valid < 0.25 * 40
    invalid[1:31, 0, 1] = True  # 10 valid: enough
    r = accumulate(flows, d_g, invalid)
    assert np.isnan(r.c0[0, 0]) and np.isnan(r.mseg_count[0, 0])
    assert np.isfinite(r.c0[0, 1])
    loose = accumulate(flows, d_g, invalid, SegmentationConfig(min_valid_fraction=0.0))
    assert np.isfinite(loose.c0[0, 0])


def test_arm_invalid_mask_dilates_and_follows_flow():
    arm = np.zeros((9, 12), bool)
    arm[4, 4] = True
    assert arm_invalid_mask(arm, 0).sum() == 1
    disc = arm_invalid_mask(arm, 2)
    rows, cols = np.nonzero(disc)
    assert disc.sum() == 17 and disc[4, 2] and disc[2, 4] and not disc[2, 2]
    assert np.all((rows - 4) ** 2 + (cols - 4) ** 2 <= 5)
    flow = np.zeros((9, 12, 2), np.float32)
    flow[4, 9] = (-5.0, 0.0)  # target pixel (4, 9) is matched to (4, 4), on the arm
    followed = arm_invalid_mask(arm, 0, flow)
    assert followed[4, 9] and followed[4, 4] and followed.sum() == 2
    with pytest.raises(InputError):
        arm_invalid_mask(np.zeros((2, 2, 3)), 1)


def test_config_flags_round_trip_and_resolve():
    cfg = SegmentationConfig(use_arm_masks=None, arm_margin=6.0)
    assert SegmentationConfig.from_dict(cfg.to_dict()) == cfg
    assert SegmentationConfig.from_dict({"tau_n": 0.67}).use_arm_masks is False  # old results
    assert cfg.resolve_arm_masks(True).use_arm_masks is True
    assert cfg.resolve_arm_masks(True, poor_arm_masks=True).use_arm_masks is False
    assert cfg.resolve_arm_masks(False).use_arm_masks is False
    assert SegmentationConfig().resolve_arm_masks(True).use_arm_masks is False  # paper default
    with pytest.raises(InputError, match="no arm masks"):
        SegmentationConfig(use_arm_masks=True).resolve_arm_masks(False)
    with pytest.raises(InputError, match="use_arm_masks"):
        SegmentationConfig(use_arm_masks="yes")  # type: ignore[arg-type]


def _arm_sequence(poor: bool | None, with_masks: bool = True):
    """16 x 20 images: a band (rows 4-5) in step with the gripper; an 'arm' (rows 10-13)
    covering columns right of the gripper, whose flow follows the gripper."""
    h, w, n = 16, 20, 41
    d_g = triangle_displacement(n - 1, 0.02, 2)
    frames = []
    for i in range(n):
        last = i == n - 1
        g = np.array([0.0 if last else d_g[i], 0.0, 0.0])
        arm = np.zeros((h, w), bool)
        if not last:
            arm[10:14, 10 + round(200 * g[0]) :] = True
        frames.append(
            Frame(
                i,
                np.full((h, w, 3), 100, np.uint8),
                arm_mask=arm if with_masks else None,
                gripper_position=g,
                action=-1 if last else 0,
            )
        )
    meta = SequenceMetadata(
        image_size=(w, h), focal_length=600.0, gripper_depth=1.0, poor_arm_masks=poor
    )
    seq = in_memory_sequence("arm", frames, meta)
    arms = {f.index: f.arm_mask for f in frames}

    def flow(target, image, index=None):
        out = np.zeros((h, w, 2), np.float32)
        x = 600.0 * float(frames[index].gripper_position[0])  # px; Z = 1 m
        out[4:6, :, 0] = 0.6 * x
        if arms[index] is not None:
            out[arms[index], 0] = x  # background matched to the moving arm
        else:
            covered = np.zeros((h, w), bool)
            covered[10:14, 10 + round(200 * x / 600.0) :] = True
            out[covered, 0] = x
        return out

    return seq, flow


@pytest.mark.parametrize(
    ("use", "poor", "expect"),
    [(None, None, True), (None, True, False), (True, True, True), (False, None, False)],
)
def test_segment_sequence_resolves_arm_masks(use, poor, expect):
    seq, flow = _arm_sequence(poor)
    cfg = SegmentationConfig.from_beta(1.0, use_arm_masks=use)
    result = segment_sequence(
        seq, flow, cfg, MetricDepth(600.0, 1.0), options=SessionOptions(threaded=False)
    )
    assert result.config.use_arm_masks is expect
    (action,) = result.actions
    band = mcor_mask(action, cfg.c0_min, cfg.r2_min)[4:6]
    assert band.all()
    arm_rows = mcor_mask(action, cfg.c0_min, cfg.r2_min)[10:14]
    if expect:
        assert not arm_rows.any()
        assert np.isnan(action.c0[10:14, 10:]).all()  # covered in the reference image
    else:
        assert arm_rows[:, 15:].all()  # garbage flow there correlates with d_g


def test_segment_sequence_arm_masks_on_without_masks_is_an_error():
    seq, flow = _arm_sequence(None, with_masks=False)
    with pytest.raises(InputError, match="no arm masks"):
        segment_sequence(
            seq,
            flow,
            SegmentationConfig(use_arm_masks=True),
            MetricDepth(600.0, 1.0),
            options=SessionOptions(threaded=False),
        )


def test_evaluation_cache_key_includes_arm_masks(tmp_path, occluded_scene):
    from cablekit.evaluate import EvaluationOptions
    from cablekit.evaluate.cache import (
        cache_dir,
        cache_is_current,
        write_cached_result,
    )
    from cablekit.interactive import SegmentationResult

    assert cache_dir(tmp_path, "dis", "gripper", "s").name == "s"
    assert cache_dir(tmp_path, "dis", "gripper", "s").parent.name == "dis-gripper"
    assert cache_dir(tmp_path, "dis", "gripper", "s", "on").parent.name == "dis-gripper-arm"
    assert cache_dir(tmp_path, "dis", "gripper", "s", "auto").parent.name == "dis-gripper-armauto"
    with pytest.raises(InputError):
        cache_dir(tmp_path, "dis", "gripper", "s", "yes")
    flows, d_g, invalid = occluded_scene
    action = accumulate(flows, d_g, invalid)
    result = SegmentationResult("s", (3, 1), [action], ARM, flow="dis", depth_mode="gripper")
    write_cached_result(tmp_path / "on", result)
    assert cache_is_current(tmp_path / "on", EvaluationOptions(arm_masks="on", photometric_max=None))
    assert cache_is_current(tmp_path / "on", EvaluationOptions(arm_masks="auto", photometric_max=None))
    assert not cache_is_current(tmp_path / "on", EvaluationOptions(arm_masks="off", photometric_max=None))
    result.config = SegmentationConfig(use_arm_masks=True, arm_margin=2.0)
    write_cached_result(tmp_path / "margin", result)
    assert not cache_is_current(tmp_path / "margin", EvaluationOptions(arm_masks="on", photometric_max=None))
    # the DIS settings are part of the key: an entry written before they were recorded (the
    # ULTRAFAST default of earlier versions) is segmented again
    doc_path = tmp_path / "on" / "result.json"
    doc = json.loads(doc_path.read_text())
    assert doc["extra"]["flow_settings"]["preset"] == "auto"
    doc["extra"] = {}
    doc_path.write_text(json.dumps(doc))
    assert not cache_is_current(tmp_path / "on", EvaluationOptions(arm_masks="on", photometric_max=None))


@pytest.mark.parametrize(("with_masks", "mode", "status", "used"), [
    (True, "auto", 0, True), (True, "off", 0, False), (False, "auto", 0, False),
    (False, "on", 2, None),
])  # fmt: skip
def test_segment_command_arm_masks(tmp_path, capsys, with_masks, mode, status, used):
    from cablekit.cli import main
    from cablekit.interactive.result_folder import read_result_json
    from cablekit.io import SequenceWriter

    seq, _ = _arm_sequence(None, with_masks)
    path = tmp_path / "seq"
    with SequenceWriter(path, seq.metadata) as writer:
        for frame in seq:
            writer.add(frame)
    out = tmp_path / "out"
    args = ["segment", str(path), "--out", str(out), "--flow", "farneback", "--arm-masks", mode]
    assert main(args) == status
    if used is None:
        err = capsys.readouterr().err.strip().splitlines()
        assert "no arm masks" in err[-1] and "Traceback" not in "".join(err)
        return
    doc = read_result_json(out)
    assert doc["parameters"]["use_arm_masks"] is used
    assert doc["extra"]["arm_masks"] == mode
