"""``cablekit evaluate --prior``: the prior methods' rows, thresholds and report."""

import csv
import json

import cv2
import numpy as np
import pytest

from cablekit.cli import main
from cablekit.io import write_multigrasp
from tests.test_evaluate_command import H, W, write_sequence


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    """The evaluate test's bands, with the simulator-style cable masks of both bands and a
    bleeding strip under the grasped band that is not on any cable."""
    root = tmp_path_factory.mktemp("cmcor_prior")
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test")):
        write_sequence(root, f"seq{i}", split, rng)
        gt = root / "motion_correlation_buffers" / f"seq{i}" / "ground_truth"
        for k, rows in enumerate((slice(20, 28), slice(44, 52))):
            mask = np.zeros((H, W), np.uint8)
            mask[rows] = 255
            cv2.imwrite(str(gt / f"instance_mask_{k:02d}.png"), mask)
    write_multigrasp(root / "multigrasp_sequences.json", [["seq2", "seq3"]])
    return root


def _rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_evaluate_with_truth_prior_and_growing(dataset, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["evaluate", str(dataset), "--out", str(out), "--flow", "oracle", "--quiet",
            "--panels", "1", "--betas", "0.4", "--prior", "truth", "--grow", "--paper"]  # fmt: skip
    assert main(args) == 0
    t4 = {(r["method"], r["combine"]): r for r in _rows(out / "table_iv.csv")}
    assert {"mcor_prior", "mseg_prior", "mcor", "mseg", "flowstd"} <= {m for m, _ in t4}
    assert t4[("mcor_prior", "union")]["label"] == "MCor + prior"
    # oracle flow: MCor is exact on the grasped band; the prior keeps it so
    assert float(t4[("mcor_prior", "union")]["precision"]) == pytest.approx(1.0)
    assert float(t4[("mcor_prior", "union")]["recall"]) == pytest.approx(1.0)
    # the jiggled neighbour is a cable: the prior cannot remove it from MSeg
    assert float(t4[("mseg_prior", "union")]["precision"]) < 0.75
    t3 = _rows(out / "table_iii.csv")[0]
    assert {"mcor_prior_c0_min", "mcor_prior_r2_min", "mcor_prior_prior_min",
            "mseg_prior_prior_min"} <= t3.keys()  # fmt: skip
    results = json.loads((out / "results.json").read_text())
    assert results["prior"] == "truth" and results["grow"] is True
    # the reported grid of growing (hidden pixels and the colour check too)
    grid = results["grow_grid"]
    assert grid["grow_occluded"] == [0.5, 0.7] and grid["grow_colour"] == [8.0, 12.0, 16.0, None]
    assert grid["grow_colour_share"] == [0.0, 0.05, 0.1] and grid["grow_crossing"] == [1.6, None]
    report = (out / "report.md").read_text()
    assert "With the cable prior" in report and "MCor + prior" in report
    # the paper's claims are still checked on the paper's methods
    assert results["claims"][0]["claim"] == "MCor more precise than MSeg"
    # the cache is the one without a prior (the prior only gates the stored images)
    assert (out / "segmentation" / "oracle-gripper" / "seq0" / "result.json").is_file()  # --paper


def test_evaluate_prior_errors(dataset, tmp_path, capsys):
    out = tmp_path / "o"
    base = ["evaluate", str(dataset), "--out", str(out), "--quiet", "--flow", "oracle"]
    assert main([*base, "--prior", str(tmp_path / "missing")]) == 2
    assert "--prior" in capsys.readouterr().err
    assert main([*base, "--grow", "--prior", "none"]) == 2
    assert "needs a cable prior" in capsys.readouterr().err
