"""`cablekit evaluate` end to end on a tiny synthetic CMCor dataset (validation + test split)."""

import csv
import json

import numpy as np
import pytest

from cablekit.cli import main
from cablekit.io import SequenceWriter, write_annotation, write_flo, write_multigrasp
from cablekit.sequence import Frame, SequenceMetadata

W, H = 96, 64
FOCAL = 400.0  # px; gripper depth 1 m: 1 mm of gripper motion = 0.4 px


def _texture(rng, h, w, lo, hi):
    base = rng.integers(lo, hi, (h // 4 + 1, w // 4 + 1, 3)).astype(np.uint8)
    return np.kron(base, np.ones((4, 4, 1), np.uint8))[:h, :w]


def _shift_band(layer, rows, du, dv):
    """Translate the band of rows (and its texture) by (du, dv) pixels, sub-pixel."""
    import cv2

    m = np.float32([[1, 0, du], [0, 1, dv]])
    band = np.zeros_like(layer)
    band[rows] = layer[rows]
    alpha = np.zeros(layer.shape[:2], np.float32)
    alpha[rows] = 1
    return cv2.warpAffine(band, m, (W, H)), cv2.warpAffine(alpha, m, (W, H))


def write_sequence(root, name, split, rng, neighbour_rests_first=False):
    """Grasped band (rows 20-27) follows the gripper 1:1 in both actions; a second band
    (rows 44-51) jiggles randomly with the same amplitude (a perturbed neighbour).

    ``neighbour_rests_first``: the neighbour is at rest in each action's first image, so that
    image equals the target image pixel for pixel (the online order's reference)."""
    background = _texture(rng, H, W, 40, 120)
    cables = _texture(rng, H, W, 150, 255)
    grasped, other = slice(20, 28), slice(44, 52)
    step = 0.002
    path = np.concatenate(
        [
            np.arange(0, 0.02, step),
            np.arange(0.02, -0.02, -step),
            np.arange(-0.02, 0.0 + 1e-9, step),
        ]
    )
    frames = []
    for action, axis in ((0, 0), (1, 1)):
        for k, d in enumerate(path):
            g = np.zeros(3)
            g[axis] = d
            du, dv = (d * FOCAL if axis == 0 else 0.0, d * FOCAL if axis else 0.0)
            frames.append((action, k, g, du, dv))
    frames.append((-1, 0, np.zeros(3), 0.0, 0.0))  # target image
    meta = SequenceMetadata(
        image_size=(W, H),
        camera_matrix=np.array([[FOCAL, 0, W / 2], [0, FOCAL, H / 2], [0, 0, 1]]),
        gripper_depth=1.0,
    )
    seq_dir = root / "motion_correlation_buffers" / name
    with SequenceWriter(seq_dir, meta) as writer:
        gt_dir = writer.directory / "ground_truth"
        gt_dir.mkdir()
        for i, (action, k, g, du, dv) in enumerate(frames):
            moves = action >= 0 and not (neighbour_rests_first and k == 0)
            jig = rng.uniform(-6, 6, 2) if moves else np.zeros(2)
            img = background.astype(np.float32)
            flow = np.zeros((H, W, 2), np.float32)
            for rows, (u, v) in ((grasped, (du, dv)), (other, tuple(jig))):
                band, alpha = _shift_band(cables, rows, u, v)
                img = img * (1 - alpha[..., None]) + band * alpha[..., None]
                flow[rows] = (u, v)
            writer.add(Frame(i, img.astype(np.uint8), gripper_position=g, action=action))
            write_flo(gt_dir / f"flow_{i:08d}.flo", flow)
        mask = np.zeros((H, W), bool)
        mask[grasped, 40:50] = True
        writer.set_grasped_segment(mask)
    gt = np.zeros((H, W), bool)
    gt[grasped] = True
    write_annotation(root, split, name, len(frames) - 1, gt)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("cmcor")
    rng = np.random.default_rng(5)
    for i, split in enumerate(("validation", "validation", "test", "test")):
        write_sequence(root, f"seq{i}", split, rng)
    write_multigrasp(root / "multigrasp_sequences.json", [["seq2", "seq3"]])
    return root


def _table_iv(out):
    with open(out / "table_iv.csv") as fh:
        return {(r["method"], float(r["beta"]), r["combine"]): r for r in csv.DictReader(fh)}


@pytest.mark.parametrize("flow", ["oracle", "dis"])
def test_evaluate_writes_report_and_separates_the_grasped_cable(dataset, tmp_path, flow):
    out = tmp_path / flow
    args = [
        "evaluate",
        str(dataset),
        "--out",
        str(out),
        "--flow",
        flow,
        "--quiet",
        "--panels",
        "1",
        "--betas",
        "1.0,0.4",
        "--jobs",
        "2" if flow == "oracle" else "1",
    ]
    assert main(args) == 0
    report = (out / "report.md").read_text()
    assert "Table III analogue" in report and "Table IV analogue" in report
    assert "figures/panels/validation_seq0.png" in report
    assert "Table VIII analogue (MCor multi-grasp, 1 cables" in report
    assert (out / "figures" / "panels" / "validation_seq0.png").stat().st_size > 1000
    rows = _table_iv(out)
    mcor = rows[("mcor", 0.4, "union")]
    mseg = rows[("mseg", 0.4, "union")]
    # MSeg also takes the jiggled neighbour (precision ~0.5); MCor only the grasped band
    assert float(mseg["precision"]) < 0.75
    assert float(mcor["precision"]) > 0.9
    assert float(mcor["recall"]) > 0.5
    results = json.loads((out / "results.json").read_text())
    assert results["test"] == ["seq2", "seq3"]
    assert {r["beta"] for r in results["table_iii"]} == {1.0, 0.4}
    with open(out / "table_viii.csv", newline="") as fh:
        t8 = list(csv.DictReader(fh))
    assert [(r["grasps"], r["action_threshold"]) for r in t8][:3] == [
        ("first", "1"), ("all", "1"), ("first", "2")
    ]  # fmt: skip
    assert results["table_viii"][0]["n_cables"] == 1 and len(results["table_viii"]) == len(t8)
    # cached: a second run segments nothing and gives the same numbers
    cached = out / "segmentation" / f"{flow}-gripper"
    stamp = sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json"))
    assert main(args) == 0
    assert sorted(p.stat().st_mtime_ns for p in cached.rglob("result.json")) == stamp
    assert _table_iv(out) == rows


def test_the_default_prior_adds_rows_and_leaves_the_paper_methods_alone(dataset, tmp_path):
    """``--prior`` defaults to the learned model: the report gains mcor_prior / mseg_prior rows,
    and every row of the paper's methods is the same as with ``--prior none``."""
    base = ["evaluate", str(dataset), "--flow", "oracle", "--quiet", "--panels", "0", "--betas", "0.4"]
    assert main([*base, "--out", str(tmp_path / "default")]) == 0
    assert main([*base, "--out", str(tmp_path / "none"), "--prior", "none"]) == 0
    default, plain = _table_iv(tmp_path / "default"), _table_iv(tmp_path / "none")
    assert {m for m, _, _ in default} - {m for m, _, _ in plain} == {"mcor_prior", "mseg_prior"}
    assert {k: v for k, v in default.items() if not k[0].endswith("_prior")} == plain
    results = json.loads((tmp_path / "default" / "results.json").read_text())
    assert results["prior"] == "model" and results["grow"] is True  # growing searched too
    plain_results = json.loads((tmp_path / "none" / "results.json").read_text())
    assert plain_results["grow"] is False and plain_results["grow_grid"] is None


def test_evaluate_bad_dataset_is_one_line_error(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "not a CMCor dataset" in err and "Traceback" not in err
