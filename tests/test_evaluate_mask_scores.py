"""``cablekit evaluate --score-mask``: the learned mask and the ridge baselines scored against
the simulator's instance masks (``mask_scores.csv``, the report's pooled lines)."""

import csv
import json
import shutil

import cv2
import numpy as np
import pytest
from tiny_sim import tiny_sequence_dir

from cablekit.cli import main
from cablekit.detect.learned import cable_mask, mask_scores
from cablekit.evaluate import mask_scoring
from cablekit.evaluate.mask_scoring import (
    THRESHOLD_GRID,
    best_threshold,
    instance_union,
    run_mask_scoring,
    threshold_counts,
)
from cablekit.io import CMCorDataset, read_sequence, write_annotation
from tests.test_evaluate_command import H, W, write_sequence

BANDS = (slice(20, 28), slice(44, 52))  # the two cables of write_sequence


def _write_instances(root, name, bands=BANDS):
    gt = root / "motion_correlation_buffers" / name / "ground_truth"
    for k, rows in enumerate(bands):
        mask = np.zeros((H, W), np.uint8)
        mask[rows] = 255
        cv2.imwrite(str(gt / f"instance_mask_{k:02d}.png"), mask)


@pytest.fixture(scope="module")
def banded(tmp_path_factory):
    """Hand-made sequences: two cable bands (rows 20-27, 44-51, full width) as instance
    masks; seq3 (test) has none, like a real recording."""
    root = tmp_path_factory.mktemp("cmcor_masks")
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test")):
        write_sequence(root, f"seq{i}", split, rng)
        if i != 3:
            _write_instances(root, f"seq{i}")
    return root


def _known_response(method, rgb):
    """A "learned" map that finds the first band and the left half of the second; a
    "ridge" response of 0.3 on both bands, 0.05 on a non-cable band (rows 4-9), 0.01 elsewhere."""
    out = np.zeros(rgb.shape[:2], np.float32)
    if method == "learned":
        out[BANDS[0]] = 0.9
        out[BANDS[1], : W // 2] = 0.7
        return out
    out[:] = 0.01
    out[4:10] = 0.05
    for rows in BANDS:
        out[rows] = 0.3
    return out


def test_instance_union_and_threshold_choice(banded, tmp_path):
    seq = banded / "motion_correlation_buffers" / "seq0"
    union = instance_union(seq, (H, W))
    assert union.sum() == 16 * W and union[BANDS[1]].all() and not union[:20].any()
    assert instance_union(banded / "motion_correlation_buffers" / "seq3", (H, W)) is None
    with pytest.raises(Exception, match="expected the target image's size 10x10"):
        instance_union(seq, (10, 10))
    # pooled IoU over the grid: 0.05 < t < 0.3 keeps exactly the bands
    response = _known_response("sato", np.zeros((H, W, 3), np.uint8))
    counts = threshold_counts(response, union, THRESHOLD_GRID)
    t = best_threshold(counts, int(union.sum()), THRESHOLD_GRID)
    assert t == pytest.approx(THRESHOLD_GRID[THRESHOLD_GRID >= 0.05][0])
    assert counts[:, 0].tolist() == [16 * W, (H - 16) * W]  # t = 1e-5: every pixel
    i = int(np.searchsorted(THRESHOLD_GRID, 0.02))  # 0.01 < t < 0.05
    assert counts[:, i].tolist() == [16 * W, 6 * W]
    assert counts[:, -1].tolist() == [0, 0]


def test_run_mask_scoring_on_known_masks(banded, monkeypatch):
    monkeypatch.setattr(mask_scoring, "method_response", _known_response)
    dataset = CMCorDataset(banded)
    report = run_mask_scoring(dataset, ["seq0", "seq1"], ["seq2", "seq3"])
    assert report.thresholds["learned"] == 0.5
    assert report.thresholds["sato"] == pytest.approx(THRESHOLD_GRID[THRESHOLD_GRID >= 0.05][0])
    assert report.skipped == [
        ("seq3", "no simulator instance masks (ground_truth/instance_mask_*.png)")
    ]
    (test,) = report.scored("test")
    learned = test.scores["learned"]
    # 8 + 8 rows of 96 px true; found: the first band and 48 px of the second
    assert (learned.intersection, learned.union) == (8 * W + 8 * W // 2, 16 * W)
    assert learned.iou == pytest.approx(0.75) and learned.precision == 1.0
    assert learned.recall == pytest.approx(0.75)
    assert test.scores["sato"].iou == 1.0 and test.scores["sato"].boundary_distance_px == 0.0
    rows = {r["method"]: r for r in mask_scoring.pooled_rows(report)}
    assert rows["learned"]["pooled_iou"] == pytest.approx(0.75)
    assert rows["frangi"]["pooled_recall"] == 1.0 and rows["learned"]["sequences"] == 1
    text = mask_scoring.mask_scores_markdown(report)
    assert "| learned (ONNX) | 0.5 | 0.750 | 0.750 | 1.000 | 0.750 |" in text
    assert "Not scored (no simulator instance masks" in text and "seq3" in text
    csv_rows = mask_scoring.mask_score_rows(report)
    assert len(csv_rows) == 2 + 3  # validation: the learned model only; test: all three
    assert {r["split"] for r in csv_rows} == {"validation", "test"}


def test_score_mask_without_instance_masks_is_a_clear_error(tmp_path, capsys):
    root = tmp_path / "real"
    rng = np.random.default_rng(1)
    for i, split in enumerate(("validation", "test")):
        write_sequence(root, f"seq{i}", split, rng)
    out = tmp_path / "out"
    code = main(["evaluate", str(root), "--out", str(out), "--quiet", "--score-mask"])
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert "--score-mask: no test sequence" in err and "instance_mask_*.png" in err
    assert not out.exists()  # refused before any work


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The tiny simulated sequence twice (validation, test), annotated with its grasped cable."""
    source = tiny_sequence_dir(tmp_path_factory)
    root = tmp_path_factory.mktemp("cmcor_sim")
    for name, split in (("simval", "validation"), ("simtest", "test")):
        seq_dir = root / "motion_correlation_buffers" / name
        shutil.copytree(source, seq_dir)
        sequence = read_sequence(seq_dir)
        truth = instance_union(seq_dir, sequence.target_frame().rgb.shape[:2])
        write_annotation(root, split, name, sequence.target_index, truth)
    return root


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_evaluate_scores_the_shipped_model_on_a_simulated_sequence(simulated, tmp_path):
    out = tmp_path / "ev"
    args = ["evaluate", str(simulated), "--out", str(out), "--quiet", "--panels", "0",
            "--betas", "0.4", "--methods", "mcor"]  # fmt: skip
    assert main([*args, "--score-mask"]) == 0
    rows = {(r["split"], r["method"]): r for r in _csv(out / "mask_scores.csv")}
    assert set(rows) == {("validation", "learned"), ("test", "learned"), ("test", "sato"),
                         ("test", "frangi")}  # fmt: skip
    seq_dir = simulated / "motion_correlation_buffers" / "simtest"
    rgb = read_sequence(seq_dir).target_frame().rgb
    truth = instance_union(seq_dir, rgb.shape[:2])
    expected = mask_scores(cable_mask(rgb), truth)
    learned = rows[("test", "learned")]
    assert float(learned["iou"]) == pytest.approx(expected.iou)
    assert int(learned["intersection"]) == expected.intersection
    assert int(learned["union"]) == expected.union
    assert float(learned["boundary_distance_px"]) == pytest.approx(
        expected.boundary_distance_px, nan_ok=True
    )
    results = json.loads((out / "results.json").read_text())
    pooled = {r["method"]: r for r in results["mask_scores"]["test"]}
    assert pooled["learned"]["pooled_iou"] == pytest.approx(expected.intersection / expected.union)
    assert set(pooled) == {"learned", "sato", "frangi"}
    report = (out / "report.md").read_text()
    assert "## Cable masks (test target images, 1 sequences" in report
    assert f"| learned (ONNX) | 0.5 | {expected.iou:.3f} |" in report
    # the segmentation cache is the same with and without --score-mask
    cached = out / "segmentation" / "dis-gripper-armauto-pc30"
    stamp = sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json"))
    assert len(stamp) == 2
    assert main(args) == 0
    assert sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json")) == stamp
    assert not (out / "mask_scores.csv").exists()  # not asked: no stale scores left
    assert json.loads((out / "results.json").read_text())["mask_scores"] is None
