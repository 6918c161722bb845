"""Table V analogue: the cable instance nearest the grasp point (learned mask and the
simulator's cable masks) beside MCor (``table_v.csv``, the report's section, ``results.json``)."""

import csv
import json
import math
import shutil

import cv2
import numpy as np
import pytest

from cablekit.cli import main
from cablekit.detect.learned import cable_mask
from cablekit.errors import InputError
from cablekit.evaluate.metrics import Confusion, segmentation_metrics
from cablekit.evaluate.passive import (
    CSV_COLUMNS,
    PassiveSequence,
    max_distance_px,
    nearest_instance,
    passive_segmentation,
    score_passive_sequence,
    table_v,
)
from cablekit.io import CMCorDataset, read_sequence
from tests.test_evaluate_command import H, W, write_sequence

GRASP = (44.5, 23.5)  # centre of write_sequence's grasped segment (rows 20-27, columns 40-49)


def _crossing():
    """Two cables crossing at about 60 degrees: the grasped band (rows 20-27, full width)
    and a line 8 px thick from (30, 63) to (70, 0)."""
    grasped = np.zeros((H, W), np.uint8)
    grasped[20:28] = 255
    other = np.zeros((H, W), np.uint8)
    cv2.line(other, (30, 63), (70, 0), 255, 8)
    return grasped > 0, other > 0


def _write_instances(root, name):
    gt = root / "motion_correlation_buffers" / name / "ground_truth"
    for k, mask in enumerate(_crossing()):
        cv2.imwrite(str(gt / f"instance_mask_{k:02d}.png"), mask.astype(np.uint8) * 255)


def _move_grasp(root, name, rows, cols):
    mask = np.zeros((H, W), np.uint8)
    mask[rows, cols] = 255
    path = root / "motion_correlation_buffers" / name / "grasped_cable_00000000.png"
    cv2.imwrite(str(path), mask)


def test_nearest_instance_takes_the_closest_pixel_within_the_limit():
    labels = np.zeros((10, 20), np.uint16)
    labels[2, 2:6] = 1
    labels[7, 4:14] = 2
    assert nearest_instance(labels, (3.0, 2.0), 5.0) == (1, 0.0)
    assert nearest_instance(labels, (12.0, 4.0), 5.0) == (2, 3.0)  # 7.3 px from cable 1
    assert nearest_instance(labels, (4.0, 4.5), 5.0) == (1, 2.5)  # 2.5 px from both: lowest
    assert nearest_instance(labels, (19.0, 0.0), 5.0) == (0, math.inf)  # 9.2 px from cable 2
    assert nearest_instance(labels, (500.0, -300.0), 5.0) == (0, math.inf)  # off the image
    assert max_distance_px((360, 640)) == pytest.approx(0.02 * math.hypot(360, 640))
    with pytest.raises(InputError, match="expected an"):
        nearest_instance(labels[0], (1.0, 1.0), 5.0)


def test_the_grasped_cable_is_chosen_not_the_one_crossing_it():
    grasped, other = _crossing()
    union = grasped | other
    choice = passive_segmentation(union, GRASP)
    assert choice.n_instances == 2 and choice.distance_px == pytest.approx(math.sqrt(0.5))
    m = segmentation_metrics(choice.mask, grasped, 0.4)
    # the crossing's shared pixels are split between the two: IoU 0.938 measured
    assert m.iou > 0.93 and m.precision > 0.99
    assert np.count_nonzero(choice.mask & other & ~grasped) <= 4
    on_other = passive_segmentation(union, (35.0, 55.0))
    assert on_other.label != choice.label
    assert segmentation_metrics(on_other.mask, other, 0.4).iou > 0.93
    far = passive_segmentation(union, (5.0, 5.0))  # 15 px above the band; the limit is 2.3 px
    assert (far.label, far.distance_px, int(far.mask.sum())) == (0, math.inf, 0)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """write_sequence's sequences with crossing instance masks; seq3's grasp is far from
    every cable; seq4 has no instance masks (like a real recording)."""
    root = tmp_path_factory.mktemp("cmcor_table_v")
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test", "test")):
        write_sequence(root, f"seq{i}", split, rng)
        if i != 4:
            _write_instances(root, f"seq{i}")
    _move_grasp(root, "seq3", slice(2, 6), slice(2, 9))
    return root


def _csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_score_passive_sequence_far_grasp_and_missing_masks(dataset):
    ds = CMCorDataset(dataset)
    truth = ds.annotation("seq3").mask
    far = score_passive_sequence(ds, "seq3", truth)
    c = far.confusions["passive_truth"]  # empty mask: recall 0, not a crash
    assert c.predicted == 0 and c.fn == int(truth.sum())
    assert far.choices["passive_truth"].label == 0 and far.choices["passive_truth"].mask is None
    assert far.choices["passive_truth"].distance_px == math.inf
    learned = far.confusions["passive_learned"]  # whatever the model finds, the same rule
    assert (far.choices["passive_learned"].label == 0) == (learned.predicted == 0)
    real = score_passive_sequence(ds, "seq4", ds.annotation("seq4").mask)
    assert set(real.confusions) == {"passive_learned"}
    assert real.skipped == {
        "passive_truth": "no simulator instance masks (ground_truth/instance_mask_*.png)"
    }
    (dataset / "motion_correlation_buffers" / "seq4" / "grasped_cable_00000000.png").rename(
        dataset / "grasped.png"
    )
    try:
        none = score_passive_sequence(ds, "seq4", ds.annotation("seq4").mask)
    finally:
        (dataset / "grasped.png").rename(
            dataset / "motion_correlation_buffers" / "seq4" / "grasped_cable_00000000.png"
        )
    assert not none.confusions and "no grasped segment" in none.skipped["passive_learned"]


def test_table_v_leaves_out_a_row_no_sequence_scored():
    seqs = [PassiveSequence("a", {"passive_learned": Confusion(3, 1, 0)}),
            PassiveSequence("b", {"passive_learned": Confusion(0, 0, 4)})]  # fmt: skip
    (row,) = table_v(seqs, [], 0.4)
    assert (row.method, row.combine, row.n_sequences, row.n_empty) == (
        "passive_learned", "single", 2, 1
    )  # fmt: skip
    assert row.metrics.recall == pytest.approx(0.5) and row.metrics.precision == pytest.approx(0.375)


def test_evaluate_writes_table_v(dataset, tmp_path):
    out = tmp_path / "ev"
    args = ["evaluate", str(dataset), "--out", str(out), "--flow", "oracle", "--quiet",
            "--panels", "0", "--betas", "1.0,0.4"]  # fmt: skip
    assert main(args) == 0
    rows = _csv(out / "table_v.csv")
    assert tuple(rows[0]) == CSV_COLUMNS
    assert [(r["method"], r["combine"]) for r in rows] == [
        ("passive_learned", "single"), ("passive_truth", "single"),
        ("mcor", "union"), ("mcor", "intersection"),
        ("mcor_prior", "union"), ("mcor_prior", "intersection"),
    ]  # fmt: skip
    assert {r["beta"] for r in rows} == {"0.4"}
    by = {(r["method"], r["combine"]): r for r in rows}
    truth = by[("passive_truth", "single")]
    # seq2: the grasped band (the image's colour gives it the crossing: IoU 0.986 measured);
    # seq3: grasp far from every cable, an empty mask scoring 0; seq4 (no instance masks)
    # is not scored
    assert truth["n_sequences"] == "2" and truth["n_empty_predictions"] == "1"
    assert float(truth["recall"]) == 0.5 and 0.49 < float(truth["iou"]) <= 0.5
    learned = by[("passive_learned", "single")]
    assert learned["n_sequences"] == "3"
    # MCor's rows are Table IV's at beta 0.4
    with open(out / "table_iv.csv", newline="") as fh:
        t4 = {(r["method"], r["combine"], r["beta"]): r for r in csv.DictReader(fh)}
    for method in ("mcor", "mcor_prior"):
        for combine in ("union", "intersection"):
            for key in ("recall", "precision", "f_beta", "iou", "n_sequences"):
                assert by[(method, combine)][key] == t4[(method, combine, "0.4")][key]
    results = json.loads((out / "results.json").read_text())
    t5 = results["table_v"]
    per = {(r["sequence"], r["method"]): r for r in t5["per_sequence"]}
    assert per[("seq2", "passive_truth")]["iou"] > 0.98
    assert per[("seq2", "passive_truth")]["recall"] == 1.0
    assert per[("seq2", "passive_truth")]["n_instances"] == 2
    assert per[("seq3", "passive_truth")]["distance_px"] is None
    assert per[("seq3", "passive_truth")]["recall"] == 0.0
    assert t5["not_scored"] == [{"sequence": "seq4", "method": "passive_truth",
                                 "reason": "no simulator instance masks "
                                           "(ground_truth/instance_mask_*.png)"}]  # fmt: skip
    # the learned row is the instance nearest the grasp in the learned mask
    seq = read_sequence(dataset / "motion_correlation_buffers" / "seq2")
    rgb = seq.target_frame().rgb
    expected = passive_segmentation(cable_mask(rgb), GRASP, rgb)
    truth2 = CMCorDataset(dataset).annotation("seq2").mask
    m = segmentation_metrics(expected.mask, truth2, 0.4)
    assert per[("seq2", "passive_learned")]["iou"] == pytest.approx(m.iou)
    report = (out / "report.md").read_text()
    assert "## Table V analogue (test, 3 sequences" in report
    assert "| Simulator's cable masks → instance nearest the grasp (upper bound) | one mask " in report
    assert "Not scored with the simulator's cable masks: seq4; no simulator instance" in report
    assert "| FASTDLO | 0.2767 | 0.6924 | 0.3685 | 0.2236 |" in report
    assert report.index("## Table V analogue") < report.index("## Table VI analogue")
    # --no-table-v: the cached run leaves no stale table behind
    assert main([*args, "--no-table-v"]) == 0
    assert not (out / "table_v.csv").exists()
    assert json.loads((out / "results.json").read_text())["table_v"] is None
    assert "## Table V analogue" not in (out / "report.md").read_text()


def test_a_wrong_sized_instance_mask_is_refused_before_any_work(dataset, tmp_path, capsys):
    root = tmp_path / "data"
    shutil.copytree(dataset, root)
    bad = root / "motion_correlation_buffers" / "seq2" / "ground_truth" / "instance_mask_01.png"
    cv2.imwrite(str(bad), np.zeros((10, 10), np.uint8))
    out = tmp_path / "out"
    assert main(["evaluate", str(root), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert f"{bad}: instance mask is 10x10, but the images of sequence seq2 are 96x64" in err
    assert "--no-table-v" in err and not out.exists()
