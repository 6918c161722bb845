"""Every script in docs/examples runs on a small simulated input and gives the command's result."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from robustness_cases import _write_dataset, _write_multiview

from cablekit.cli import main
from cablekit.interactive.depth import MetricDepth

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "examples"


def _example(name: str, *args: Path) -> str:
    """Run ``docs/examples/NAME`` as a user would; its stdout."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *map(str, args)],
        capture_output=True, text=True, env=env, timeout=300, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    return run.stdout


@pytest.fixture(scope="module")
def sequence(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("examples") / "seq"
    args = ["simulate", "sequence", "--out", str(out), "--width", "160", "--height", "90",
            "--frames-per-period", "6", "--flow-every", "0", "--seed", "5"]  # fmt: skip
    assert main(args) == 0
    return out


def test_every_example_is_tested():
    tested = {"segment_sequence.py", "reconstruct_capture.py", "mask_photo.py"}
    tested |= {"evaluate_dataset.py", "import_bag.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_segment_example_equals_the_command(sequence, tmp_path):
    assert main(["segment", str(sequence), "--out", str(tmp_path / "cli")]) == 0
    printed = _example("segment_sequence.py", sequence, tmp_path / "py")
    cli, py = tmp_path / "cli", tmp_path / "py"
    names = sorted(p.name for p in cli.iterdir())
    assert names == sorted(p.name for p in py.iterdir())
    for name in names:
        if name.endswith(".png") or name.endswith(".npz"):
            assert (cli / name).read_bytes() == (py / name).read_bytes(), name
    a, b = (json.loads((d / "result.json").read_text()) for d in (cli, py))
    del a["timings"], b["timings"]
    assert a == b
    assert a["extra"]["flow_crop"] is not None  # the flow ran on the sequence's crop
    pixels = [action["mask_pixels"] for action in a["actions"]]
    assert len(pixels) == 2 and sum(pixels) > 0
    for action, n in zip(a["actions"], pixels, strict=True):
        assert f"action {action['action']}: {n} px (mcor_prior)" in printed
    assert f"pixels with at least one vote: {a['votes']['union_pixels']}" in printed


def test_reconstruct_example(tmp_path):
    capture = tmp_path / "capture"
    _write_multiview(capture)
    printed = _example("reconstruct_capture.py", capture, tmp_path / "out")
    assert "5 views, reprojection mean" in printed
    spline = json.loads((tmp_path / "out" / "spline.json").read_text())
    assert len(spline["control_points"]) >= 4
    assert (tmp_path / "out" / "centerline.ply").is_file()


def test_mask_example_writes_the_commands_mask(sequence, tmp_path):
    image = sequence / "rgb_00000000.png"
    image = image if image.is_file() else sorted(sequence.glob("*.png"))[0]
    printed = _example("mask_photo.py", image, tmp_path / "py.png")
    assert main(["mask", str(image), "--out", str(tmp_path / "cli")]) == 0
    (cli,) = (tmp_path / "cli").glob("*.png")
    assert cli.read_bytes() == (tmp_path / "py.png").read_bytes()
    assert printed.startswith("160x90: ") and "connected pieces" in printed


def test_metric_depth_without_a_focal_length_is_a_clear_error():
    from cablekit.errors import InputError

    with pytest.raises(InputError, match="focal length: expected a positive number of pixels"):
        MetricDepth(None, 0.5)  # type: ignore[arg-type]
    assert MetricDepth(500.0, 0.5).scale(None) == pytest.approx(0.001)
    assert np.isfinite(MetricDepth(np.float32(400), 0.4).scale(None))


def test_evaluate_example_prints_the_report_tables(sequence, tmp_path):
    root = tmp_path / "dataset"
    _write_dataset(sequence, root)
    printed = _example("evaluate_dataset.py", root, tmp_path / "out")
    with open(tmp_path / "out" / "table_iv.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert f"table_iv.csv: {len(rows)} rows" in printed
    assert {"MSeg", "MCor"} <= {line.split()[0] for line in printed.splitlines() if " beta " in line}
    assert (tmp_path / "out" / "report.md").is_file()


def test_import_bag_example_segments_like_the_original(sequence, tmp_path):
    pytest.importorskip("rosbags")
    bag = tmp_path / "seq.mcap"
    assert main(["export-bag", str(sequence), "--out", str(bag)]) == 0
    printed = _example("import_bag.py", bag, tmp_path / "out")
    assert main(["segment", str(sequence), "--out", str(tmp_path / "cli")]) == 0
    assert printed.startswith("imported: ")
    for name in ("mask_action_00.png", "mask_action_01.png", "votes.png"):
        cli = (tmp_path / "cli" / name).read_bytes()
        assert cli == (tmp_path / "out" / "segmentation" / name).read_bytes(), name
