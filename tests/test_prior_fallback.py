"""The fused method's regional fallback (cablekit.interactive.fallback): where the prior misses
a region that the motion shows, MCor's pixels stay; where the motion evidence is weak, or the
prior sees the cable, the gate still holds."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from cablekit.cli import main
from cablekit.errors import InputError
from cablekit.interactive import SegmentationConfig
from cablekit.interactive.config import DIS_MCOR_THRESHOLDS, FUSED_THRESHOLDS
from cablekit.interactive.fallback import (
    FallbackBounds,
    disagreeing_regions,
    fallback_from,
    fallback_masks,
)
from cablekit.interactive.result import ActionResult, SegmentationResult
from cablekit.interactive.result_folder import RESULT_FILE, read_segmentation_result

SHAPE = (60, 80)


def _scene() -> tuple[ActionResult, np.ndarray, dict[str, np.ndarray]]:
    """One action on a 80 x 60 image (rows, cols as slices), the prior and the named regions:

    * ``missed``: a strong 5 x 60 stretch (|c0| 0.5, R^2 0.95) the prior misses (P = 0);
    * ``weak``: the same stretch with |c0| 0.1 (below MCor's 0.155 and the seeds' 0.15);
    * ``small``: a strong 5 x 20 block (100 px < 200) the prior misses;
    * ``seen`` / ``band``: a strong 5 x 60 stretch whose upper 3 rows the prior sees (P = 0.9,
      share 0.6): its lower 2 rows are the band beside the cable;
    * ``lane`` / ``beside``: a 3 x 60 lane the prior sees with growable motion only
      (|c0| 0.05, R^2 0.5: above growing's 0.02 / 0.2, below the seeds'), touching a strong
      5 x 60 stretch the prior misses.
    """
    rows = {
        "missed": np.s_[5:10, 10:70],
        "weak": np.s_[15:20, 10:70],
        "small": np.s_[25:30, 10:30],
        "seen": np.s_[35:38, 10:70],
        "band": np.s_[38:40, 10:70],
        "lane": np.s_[45:48, 10:70],
        "beside": np.s_[48:53, 10:70],
    }
    c0 = np.zeros(SHAPE, np.float32)
    r2 = np.zeros(SHAPE, np.float32)
    prior = np.zeros(SHAPE, np.float32)
    for name in ("missed", "small", "seen", "band", "beside"):
        c0[rows[name]], r2[rows[name]] = 0.5, 0.95
    c0[rows["weak"]], r2[rows["weak"]] = 0.1, 0.95
    c0[rows["lane"]], r2[rows["lane"]] = 0.05, 0.5
    prior[rows["seen"]] = prior[rows["lane"]] = 0.9
    regions = {}
    for name, where in rows.items():
        regions[name] = np.zeros(SHAPE, bool)
        regions[name][where] = True
    zeros = np.zeros(SHAPE, np.float32)
    moving = np.where(c0 > 0.3, 40, 0).astype(np.float32)  # MSeg: every sample moves there
    return ActionResult(0, 40, c0, zeros, r2, zeros, moving), prior, regions


def _result(config: SegmentationConfig) -> tuple[SegmentationResult, dict[str, np.ndarray]]:
    action, prior, regions = _scene()
    result = SegmentationResult("s", SHAPE[::-1], [action], config)
    result.prior = prior
    result.target_image = np.full((*SHAPE, 3), 128, np.uint8)  # one colour: passes the check
    return result, regions


def test_the_fused_default_keeps_what_the_motion_shows_where_the_prior_misses_it():
    """Fused defaults (growing and its colour check on): the missed stretch and the one beside
    the lane are kept as MCor segments them (300 px each); the weak stretch and the small block
    stay out, the band beside the seen cable stays gated, and growth does not start from the
    kept stretches (the lane, growable but seedless, stays out)."""
    result, regions = _result(SegmentationConfig.fused())
    mask = result.masks("mcor_prior")[0]
    expected = regions["missed"] | regions["seen"] | regions["beside"]
    np.testing.assert_array_equal(mask, expected)
    assert int(mask.sum()) == 780
    for name in ("weak", "small", "band", "lane"):
        assert not (mask & regions[name]).any(), name
    # without the fallback only the seen cable is left
    gated = result.masks("mcor_prior", SegmentationConfig.fused(fallback_kept=None))[0]
    np.testing.assert_array_equal(gated, regions["seen"])


def test_fallback_defaults_and_the_paper_formulation():
    """Chosen on validation: share 0.35, 200 px, MCor's own thresholds; off by default (the
    paper has no prior) and for methods other than mcor_prior."""
    fused = SegmentationConfig.fused()
    assert (FUSED_THRESHOLDS["fallback_kept"], FUSED_THRESHOLDS["fallback_pixels"]) == (0.35, 200)
    assert (fused.fallback_c0_min, fused.fallback_r2_min) == tuple(DIS_MCOR_THRESHOLDS.values())
    assert SegmentationConfig().fallback_kept is None
    assert fallback_from(SegmentationConfig().to_dict()) is None
    assert fallback_from(fused.to_dict()) == FallbackBounds(0.35, 200.0, 0.155, 0.89, 0.35)
    result, regions = _result(fused)
    mseg = result.masks("mseg_prior")[0]  # the gate alone: no fallback for MSeg
    np.testing.assert_array_equal(mseg, regions["seen"])
    assert int(result.masks("mcor")[0].sum()) == 1000  # every strong region, ungated
    assert SegmentationConfig.from_dict({"c0_min": 0.2}).fallback_kept is None  # older results


def test_a_region_falls_back_below_the_share_and_from_the_size():
    """A 10 x 20 region (200 px): the prior on 69 of its pixels (0.345 < 0.35) lets it fall
    back, on 70 (0.35) not; at 199 px it is too small either way."""
    mask = np.zeros((30, 30), bool)
    mask[5:15, 5:25] = True
    gate = np.zeros((30, 30), bool)
    gate.flat[np.flatnonzero(mask)[:69]] = True
    bounds = FallbackBounds()
    assert int(disagreeing_regions(mask, gate, bounds).sum()) == 200
    gate.flat[np.flatnonzero(mask)[69]] = True
    assert int(disagreeing_regions(mask, gate, bounds).sum()) == 0
    gate[:] = False
    mask[5, 5] = False  # 199 px
    assert not disagreeing_regions(mask, gate, bounds).any()
    assert not disagreeing_regions(np.zeros((3, 3), bool), gate[:3, :3], bounds).any()


def test_fallback_masks_of_stacks_and_single_actions():
    """(A, H, W) stacks give one mask per action, (H, W) one mask; MCor's thresholds apply
    (the stretch at |c0| 0.1 is not part of MCor's mask, and NaN never passes)."""
    action, prior, regions = _scene()
    c0, r2 = action.c0, action.r2
    single = fallback_masks(c0, r2, prior, FallbackBounds())
    np.testing.assert_array_equal(single, regions["missed"] | regions["beside"])
    stack = fallback_masks(np.stack([c0, np.full(SHAPE, np.nan, np.float32)]),
                           np.stack([r2, r2]), prior, FallbackBounds())  # fmt: skip
    assert stack.shape == (2, *SHAPE)
    np.testing.assert_array_equal(stack[0], single)
    assert not stack[1].any()


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("fallback_kept", 1.5, "fallback_kept: expected a value in [0, 1], got 1.5"),
        ("fallback_r2_min", 2.0, "fallback_r2_min: expected a value in [0, 1], got 2.0"),
        ("fallback_pixels", -1.0, "fallback_pixels: expected a finite non-negative number"),
    ],
)
def test_bad_fallback_values_are_one_line_errors(field, value, message):
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        SegmentationConfig.fused(**{field: value})
    with pytest.raises(InputError, match="fallback kept_max: expected a value in"):
        FallbackBounds(kept_max=2.0)


def test_a_simulated_sequence_where_the_prior_agrees_is_unchanged(tmp_path):
    """A simulated 320 x 180 sequence segmented with the defaults: the model prior keeps 0.46
    and 0.65 of MCor's two regions of 20 px or more (measured), so neither the global nor the
    regional fallback changes anything, down to a 20 px size bound: result.json records zero
    pixels and the masks equal those without the fallback."""
    seq, out = tmp_path / "seq", tmp_path / "seg"
    assert main(["simulate", "sequence", "--out", str(seq), "--width", "320", "--height", "180",
                 "--frames-per-period", "8", "--flow-every", "0", "--seed", "3"]) == 0  # fmt: skip
    assert main(["segment", str(seq), "--out", str(out)]) == 0
    doc = json.loads((out / RESULT_FILE).read_text())
    assert doc["method"] == "mcor_prior" and doc["extra"]["combination"]["fallback"] is None
    assert doc["extra"]["regional_fallback"]["pixels"] == [0, 0]
    result = read_segmentation_result(out)
    assert result.config.fallback_kept == 0.35
    off = replace(result.config, fallback_kept=None)
    masks = result.masks("mcor_prior")
    assert sum(int(m.sum()) for m in masks) > 200
    for config in (result.config, result.config.with_thresholds(fallback_pixels=20.0)):
        for kept, gated in zip(result.masks("mcor_prior", config),
                               result.masks("mcor_prior", off), strict=True):  # fmt: skip
            np.testing.assert_array_equal(kept, gated)


def test_a_drawn_striped_cable_the_prior_misses_keeps_mcors_recall(tmp_path):
    """A drawn sequence (480 x 270, a striped cable grasped beside a bicolour one on a tiled
    board): the model prior keeps enough of MCor's union for the global fallback not to act,
    but misses most of the grasped cable. Without the regional fallback the fused default
    finds R 0.10 at P 1.00 (F_0.4 0.45) where MCor alone finds R 0.27 at P 0.79 (0.62);
    with it, R 0.29 at P 0.81 (0.65: measured), never below MCor."""
    from drawn_scenes import DrawnSpec, write_drawn_sequence

    from cablekit.evaluate.metrics import confusion, metrics_from_confusion
    from cablekit.segment import SegmentOptions, segment_folder

    spec = DrawnSpec(seed=3, size=(480, 270), cables=2, texture="tiles",
                     patterns=("stripes", "bicolour"), widths=(14, 8), periods=1,
                     held=(200.0, 200.0), focal=240.0)  # fmt: skip
    seq = write_drawn_sequence(tmp_path / "drawn", spec)
    run = segment_folder(seq.path, SegmentOptions())
    assert run.method == "mcor_prior" and run.fallback is None
    assert min(run.regional_fallback["pixels"]) > 1000  # measured 1799, 2044

    def scores(masks):
        return metrics_from_confusion(confusion(np.any(masks, 0), seq.truth), 0.4)

    result = run.result
    mcor = scores(result.masks("mcor", result.config.with_thresholds(**DIS_MCOR_THRESHOLDS)))
    gated = scores(result.masks("mcor_prior", replace(result.config, fallback_kept=None)))
    fused = scores(run.masks)
    assert gated.recall < 0.15 and gated.precision > 0.95
    assert mcor.recall > 0.2 and gated.f_beta < mcor.f_beta - 0.1
    assert fused.recall > mcor.recall - 0.01 and fused.f_beta >= mcor.f_beta


def test_drawn_datasets_are_cmcor_datasets(tmp_path):
    """``write_drawn_dataset``: one sequence per seed with arm masks, the grasped segment and
    the target's annotation in its split; the same seed draws the same sequence."""
    from drawn_scenes import random_spec, write_drawn_dataset

    from cablekit.io import CMCorDataset

    written = write_drawn_dataset(tmp_path / "d", [5], [6], size=(240, 135))
    ds = CMCorDataset(tmp_path / "d")
    assert (ds.split_names("validation"), ds.split_names("test")) == (
        ["drawn_0005"],
        ["drawn_0006"],
    )
    for seq in written:
        sequence = ds.read(seq.path.name)
        annotation = ds.annotation(seq.path.name)
        assert annotation.index == seq.target_index == len(sequence) - 1
        np.testing.assert_array_equal(annotation.mask, seq.truth)
        assert seq.truth.sum() > 100 and sequence.grasped_segment.any()
        frames = [sequence[i] for i in (5, len(sequence) - 1)]
        assert frames[0].arm_mask.any() and not frames[1].arm_mask.any()  # arm gone at the target
        assert sorted(set(sequence.actions.tolist())) == [-1, 0, 1]
    assert random_spec(6, (240, 135)) == written[1].spec
