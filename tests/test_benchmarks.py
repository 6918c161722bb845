"""Every benchmark runs in ``--quick`` mode and prints its table; the results writer
replaces only the performance section of a copy of ``docs/results.md``.

Each script runs as a user runs it (``python benchmarks/X.py --quick`` from the
repository root, ``MUJOCO_GL=egl``); the tests check the exit status, the
table's header or row labels and the ``--json`` headline rows, never timings.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: (script, extra arguments, strings its output must contain). Every benchmark also prints
#: the machine line and its headline figures, and writes the rows of ``--json``.
BENCHMARKS = [
    ("bench_mcor", [], ["== correlation stage, 320x180", "speed-up vs oracle:",
                        "== pipeline at the paper's ROI: 640x360 images",
                        "| images, flow input (preset) | variant | frames |"]),
    ("bench_flow", [], ["EPE warp", "dis ultrafast finest 0 ", "dis ultrafast stock "]),
    ("bench_grasp", [], ["vote image 320x180", "default (retry_spacing_px=2):",
                         "distance ordering of"]),
    ("bench_triangulate", [], ["triangulation, 100 samples x 20 views", "batched solve:"]),
    ("bench_instances", [], ["| set | input | clean | count |", "| 896x672 | drawn | 4 |"]),
    ("bench_online", [], ["== paper's ROI (320x180 images", "| online (against each action's "
                          "first image) |", "MCor mask IoU online vs offline per action:"]),
    ("bench_multiview", [], ["5 views 640x480, 20 samples", "joint refinement + check:"]),
    ("bench_prior", [], ["ms per 2-action result | MCor mask", "320x180 "]),
    ("bench_bags", [], ["wrote 12 frames 320x180 as mcap", "import-bag, whole"]),
    ("bench_sim", [], ["160x90 camera none:", "ground-truth flow"]),
    ("bench_mask_render", [], ["this generator: simulate masks 128x128, 2 images, --jobs 2",
                               "generator stages, CPU ms per 128x128 image"]),
    ("bench_mask", [], ["| method | ms / 320x240, 1 core | set | pooled IoU |",
                        "| sato ridge |", "| learned (ONNX) |"]),
    ("bench_mask_photos", [], ["| photo | size | shipped |", "| astronaut: "]),
    ("bench_evaluate", [], ["## Table IV analogue", "MCor threshold search, 1 validation"]),
    ("bench_startup", [], ["| cablekit --help |", "| cablekit segment --bogus (exit 2) |",
                           "| eager: import every command, build the whole parser |"]),
]  # fmt: skip

#: Tools that are not benchmarks: a quick run, or ``--help`` where they need evaluated data.
TOOLS = [
    ("multiview_selfcheck", ["--quick"], ["| | flagged (low) | not flagged |"]),
    ("multiview_table", ["--quick"], ['"method": "joint"', '"method": "today"']),
    ("choose_defaults", ["--help"], ["usage: choose_defaults.py", "DATASET EVAL"]),
    ("tune_dis", ["--help"], ["usage: tune_dis.py", "--settings"]),
    ("prior_fallback", ["--help"], ["usage: prior_fallback.py", "{drawn,segment,score}"]),
    ("grow_instance", ["--help"], ["usage: grow_instance.py", "DATASET RESULTS"]),
]


def run_script(name: str, args: list[str], timeout: float = 180) -> subprocess.CompletedProcess:
    env = {**os.environ, "MUJOCO_GL": "egl"}
    return subprocess.run(
        [sys.executable, f"benchmarks/{name}.py", *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.mark.parametrize(("name", "args", "expected"), BENCHMARKS, ids=[b[0] for b in BENCHMARKS])
def test_benchmark_quick_prints_its_table(name, args, expected, tmp_path):
    out = tmp_path / f"{name}.json"
    proc = run_script(name, ["--quick", *args, "--json", str(out)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.startswith("machine: ")
    for text in [*expected, "== headline figures (verdicts rest on the ratios)"]:
        assert text in proc.stdout, f"{text!r} not in the output of {name}"
    doc = json.loads(out.read_text())
    assert doc["benchmark"] == name
    assert doc["quick"] is True
    assert doc["command"].endswith(f"benchmarks/{name}.py --quick")
    assert doc["rows"], "no headline rows"
    for row in doc["rows"]:
        assert row["verdict"] in ("met", "NOT met", "no target")
        assert (row["verdict"] == "no target") == (row["target_ratio"] is None)
        assert row["figure"] in proc.stdout


@pytest.mark.parametrize(("name", "args", "expected"), TOOLS, ids=[t[0] for t in TOOLS])
def test_tool_runs(name, args, expected):
    proc = run_script(name, args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for text in expected:
        assert text in proc.stdout, f"{text!r} not in the output of {name}"


def test_verdict_rests_on_the_ratio_not_the_absolute_time():
    """A slow week (4.9 ms/frame) still meets the target when the same-run ratio is 22x."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from machine import Headline, verdict
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    slow_week = Headline("correlation", "f", "4.9 ms/frame", 22.0, "faster", ">= 20x", 20.0)
    assert slow_week.verdict == "met"
    assert slow_week.line() == "f: 4.9 ms/frame = 22.00x faster; target >= 20x: met"
    assert verdict(0.95, 1.0) == "NOT met"
    assert verdict(3.0, None) == "no target"


def test_write_results_replaces_only_the_performance_section(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    proc = run_script("bench_triangulate", ["--quick", "--json", str(results / "tri.json")])
    assert proc.returncode == 0, proc.stderr[-3000:]
    start, end = "<!-- performance:start -->", "<!-- performance:end -->"
    real = ROOT / "docs" / "results.md"
    text = real.read_text() if real.is_file() else "# Results\n"
    if start in text:  # the real document, its performance section emptied
        before = text.split(start)[0] + f"{start}\nold table\n{end}" + text.split(end, 1)[1]
    else:
        before = text + f"\n## Accuracy\n\nwritten by someone else\n\n{start}\nold table\n{end}"
        before += "\n\n## After\n\nkept\n"
    doc = tmp_path / "results.md"  # a copy: the real document is never written
    doc.write_text(before)
    proc = run_script("write_results", [str(results), "--doc", str(doc)])
    assert proc.returncode == 0, proc.stderr
    after = doc.read_text()
    assert after.split(start)[0] == before.split(start)[0]
    assert after.split(end)[1] == before.split(end)[1]
    table = after.split(start)[1].split(end)[0]
    assert "old table" not in table
    assert "| area | figure | measured | ratio (same run) | target | verdict | command |" in table
    assert (
        "| multi-view | triangulation (Eq. 4-5), 100 samples x 20 views, one core (quick) |"
        in table
    )
    assert "| instances | (not measured in this run) |" in table  # no instances JSON given
    assert "`MUJOCO_GL=egl " in table and "benchmarks/bench_triangulate.py --quick`" in table


def test_write_results_creates_the_document_and_refuses_a_bad_folder(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    row = {"area": "grasp", "figure": "g", "value": "10 ms", "ratio": 5.0, "reference": "under",
           "target": "<= 50 ms", "target_ratio": 1.0, "verdict": "met"}  # fmt: skip
    doc = {"benchmark": "bench_grasp", "command": "python benchmarks/bench_grasp.py",
           "quick": False, "machine": "machine: 2 cores", "rows": [row]}  # fmt: skip
    (results / "grasp.json").write_text(json.dumps(doc))
    target = tmp_path / "docs" / "results.md"
    proc = run_script("write_results", [str(results), "--doc", str(target)])
    assert proc.returncode == 0, proc.stderr
    text = target.read_text()
    assert text.startswith("# Results\n\n<!-- performance:start -->\n## Performance\n")
    assert text.endswith("<!-- performance:end -->\n")
    assert "| grasp | g | 10 ms | 5.00x under | <= 50 ms | **met** |" in text
    proc = run_script("write_results", [str(tmp_path / "missing"), "--doc", str(target)])
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "expected a folder" in proc.stderr
