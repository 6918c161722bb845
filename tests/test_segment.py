"""``cablekit segment`` end to end on a synthetic CMCor sequence, and the result folder format."""

from __future__ import annotations

import json

import numpy as np
import pytest
from synthetic import write_synthetic_sequence

from cablekit.cli import main
from cablekit.errors import FormatError
from cablekit.interactive import (
    DIS_MCOR_THRESHOLDS,
    FUSED_THRESHOLDS,
    PHOTOMETRIC_MAX,
    SEGMENT_DEFAULT,
    SegmentationConfig,
    intersection,
    union,
)
from cablekit.interactive.display import PICTURE_IMAGE_ORIGIN, vote_colours
from cablekit.interactive.result_folder import (
    RESULT_FILE,
    read_action_masks,
    read_result_json,
    read_segmentation_result,
    read_votes,
)
from cablekit.io import read_image_rgb, read_mask


def precision(mask: np.ndarray, truth: np.ndarray) -> float:
    return float((mask & truth).sum() / max(mask.sum(), 1))


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    root = tmp_path_factory.mktemp("segment")
    return write_synthetic_sequence(root / "synthetic_seq", ground_truth_flow=True, depth=True)


@pytest.fixture(scope="module")
def dis_result(sequence, tmp_path_factory):
    out = tmp_path_factory.mktemp("out") / "mcor"
    assert main(["segment", str(sequence.path), "--out", str(out)]) == 0
    return out


def test_segment_mcor_is_precise_mseg_is_not(sequence, dis_result, capsys):
    result = read_segmentation_result(dis_result)
    moved, perturbed = sequence.moved, sequence.perturbed
    assert len(result.actions) == 2 and result.flow == "dis"
    mcor = result.votes("mcor")
    mseg = result.votes("mseg")
    assert result.config.photometric_max == PHOTOMETRIC_MAX  # the command's default
    assert precision(union(mcor), moved) >= 0.9
    assert precision(intersection(mcor, 2), moved) >= 0.95
    assert (union(mcor) & moved).sum() >= 0.95 * moved.sum()
    assert (union(mcor) & perturbed).sum() <= 0.01 * perturbed.sum()
    # MSeg also segments the perturbed cable: much lower precision.
    assert (union(mseg) & perturbed).sum() >= 0.5 * perturbed.sum()
    assert precision(union(mseg), moved) <= 0.6
    assert precision(union(mseg), moved) < precision(union(mcor), moved) - 0.25


def test_photometric_check_removes_the_swept_background(sequence, dis_result, tmp_path):
    """Without the check (the paper's formulation) DIS copies the cable's motion into the
    background it sweeps over during the perpendicular action: the union loses precision.
    (ULTRAFAST DIS and Table III's thresholds, the setting these bounds were set on.)"""
    fixed = ["--preset", "ultrafast", "--beta", "0.4"]
    out = tmp_path / "paper"
    assert main(["segment", str(sequence.path), "--out", str(out), "--photometric-max", "off",
                 *fixed]) == 0  # fmt: skip
    paper = read_segmentation_result(out)
    assert paper.config.photometric_max is None
    assert json.loads((out / RESULT_FILE).read_text())["parameters"]["photometric_max"] is None
    assert main(["segment", str(sequence.path), "--out", str(tmp_path / "checked"), *fixed]) == 0
    checked = read_segmentation_result(tmp_path / "checked")
    moved = sequence.moved
    p_paper = precision(union(paper.votes("mcor")), moved)
    p_checked = precision(union(checked.votes("mcor")), moved)
    assert 0.8 < p_paper < p_checked - 0.02
    assert precision(intersection(paper.votes("mcor"), 2), moved) >= 0.9
    swept = union(paper.votes("mcor")) & ~union(checked.votes("mcor"))
    assert (swept & moved).sum() <= 0.2 * swept.sum()  # what the check removed is background


def test_photometric_max_flag_rejects_bad_values(sequence, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(
            ["segment", str(sequence.path), "--out", str(tmp_path / "x"), "--photometric-max", "-3"]
        )
    assert exc.value.code == 2
    assert "expected a non-negative number or 'off', got '-3'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_segment_with_oracle_flow_is_exact(sequence, tmp_path):
    out = tmp_path / "oracle"
    assert main(["segment", str(sequence.path), "--flow", "oracle", "--out", str(out)]) == 0
    result = read_segmentation_result(out)
    mcor = result.votes("mcor")
    assert precision(union(mcor), sequence.moved) == 1.0
    assert (union(mcor) & sequence.moved).sum() >= 0.97 * sequence.moved.sum()
    assert precision(union(result.votes("mseg")), sequence.moved) < 0.6
    assert precision(union(result.votes("flowstd")), sequence.moved) < 0.6


def test_result_folder_contents(sequence, dis_result):
    doc = read_result_json(dis_result)
    assert doc["format"] == "cablekit-segmentation" and doc["method"] == "mcor"
    # --flow dis without --beta: the combination chosen on validation for DIS (no arm masks
    # here); the shipped model does not see these drawn cables, so it falls back to MCor
    # with MCor's validated thresholds (tests/test_segment_defaults.py)
    assert SEGMENT_DEFAULT == ("mcor_prior", "model")
    # the fused config that was tried (its gate and growing), with MCor's thresholds
    expected = SegmentationConfig.fused(use_arm_masks=False, **DIS_MCOR_THRESHOLDS)
    assert expected.prior_min == FUSED_THRESHOLDS["prior_min"]
    assert doc["parameters"] == expected.to_dict()
    assert expected.photometric_max == PHOTOMETRIC_MAX
    assert (expected.c0_min, expected.r2_min) == tuple(DIS_MCOR_THRESHOLDS.values())
    combination = doc["extra"]["combination"]
    assert {k: combination[k] for k in ("method", "prior", "thresholds")} == {
        "method": "mcor", "prior": "model", "thresholds": "validated-dis"
    }  # fmt: skip
    assert combination["fallback"]["method"] == "mcor"
    assert doc["image_size"] == [256, 192] and doc["target_index"] == sequence.n_frames - 1
    assert doc["timings"]["frames"] == sum(a["n_samples"] for a in doc["actions"])
    assert doc["timings"]["frames_per_second"] > 0
    result = read_segmentation_result(dis_result)
    masks = read_action_masks(dis_result)
    for a, mask, entry in zip(result.actions, masks, doc["actions"], strict=True):
        assert a.c0.dtype == np.float32 and a.c0.shape == (192, 256)
        np.testing.assert_array_equal(mask, result.masks(doc["method"])[a.action])
        assert entry["mask_pixels"] == int(mask.sum())
        assert len(a.indices) == a.n_samples
    votes = read_votes(dis_result)
    np.testing.assert_array_equal(votes, result.votes(doc["method"]))
    # the pictures: the image zoomed 3x (256 px wide), each pixel its count's colour
    left, top = PICTURE_IMAGE_ORIGIN
    picture = read_image_rgb(dis_result / "votes.png")[top : top + 3 * 192, left : left + 3 * 256]
    colours = vote_colours(len(result.actions))[votes]
    np.testing.assert_array_equal(picture, np.repeat(np.repeat(colours, 3, 0), 3, 1))
    assert doc["votes"]["union_pixels"] == int((votes >= 1).sum())
    overlay = read_image_rgb(dis_result / "overlay.png")
    assert overlay.shape[1] == 8 + 3 * 256 + 8 and overlay.shape[0] > top + 3 * 192
    assert not list(dis_result.parent.glob(".*tmp"))  # no temporary folder left


def test_float_images_allow_rethresholding_without_flow(sequence, dis_result, tmp_path):
    """A second run with other thresholds writes the same float images, other masks."""
    out = tmp_path / "strict"
    code = main(["segment", str(sequence.path), "--out", str(out), "--flow", "oracle",
                 "--method", "mseg", "--tau-s", "0.9", "--beta", "0.3"])  # fmt: skip
    assert code == 0
    doc = json.loads((out / RESULT_FILE).read_text())
    assert doc["parameters"]["tau_s"] == 0.9 and doc["parameters"]["c0_min"] == 0.36
    result = read_segmentation_result(out)
    np.testing.assert_array_equal(read_mask(out / "mask_action_00.png"), result.masks("mseg")[0])
    lenient = result.masks("mseg", SegmentationConfig(tau_s=0.1))[0]
    assert lenient.sum() > result.masks("mseg")[0].sum()


def test_pixel_depth_mode_matches_gripper_depth_on_flat_board(sequence, tmp_path):
    out = tmp_path / "pixel"
    assert main(["segment", str(sequence.path), "--flow", "oracle", "--depth", "pixel",
                 "--out", str(out)]) == 0  # fmt: skip
    gripper = tmp_path / "gripper"
    assert main(["segment", str(sequence.path), "--flow", "oracle", "--out", str(gripper)]) == 0
    a = read_segmentation_result(out)
    b = read_segmentation_result(gripper)
    assert a.depth_mode == "pixel"
    np.testing.assert_allclose(a.actions[0].c0, b.actions[0].c0, rtol=1e-5, equal_nan=True)


def test_segment_errors_are_one_line(tmp_path, capsys, sequence):
    assert main(["segment", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cablekit segment: error:") and err.count("\n") == 1
    assert main(["segment", str(sequence.path), "--out", str(tmp_path / "o"), "--beta", "0.7"]) == 2
    assert "Table III" in capsys.readouterr().err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["segment", str(sequence.path), "--out", str(blocker)]) == 2
    assert "not a folder" in capsys.readouterr().err
    with pytest.raises(FormatError, match=r"result\.json"):
        read_segmentation_result(tmp_path)


def test_output_folder_is_replaced_atomically(sequence, tmp_path, capsys):
    out = tmp_path / "res"
    args = ["segment", str(sequence.path), "--flow", "oracle", "--out", str(out)]
    assert main(args) == 0
    (out / "notes.txt").write_text("mine")
    # A file the user put into an earlier result is never deleted with it: refused.
    assert main([*args, "--method", "flowstd"]) == 2
    assert "notes.txt, which cablekit did not write" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "mine"
    assert read_result_json(out)["method"] == "mcor"
    (out / "notes.txt").unlink()
    assert main([*args, "--method", "flowstd"]) == 0  # cablekit's own result is replaced
    assert read_result_json(out)["method"] == "flowstd"
    other = tmp_path / "precious"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    assert main(["segment", str(sequence.path), "--flow", "oracle", "--out", str(other)]) == 2
    assert "refusing to replace" in capsys.readouterr().err
    assert (other / "notes.txt").read_text() == "keep me"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
