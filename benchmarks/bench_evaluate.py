"""Paper-scale simulated benchmark of the evaluation protocol (paper 000, Sec. V, Tables III/IV).

1. Simulates a CMCor-layout dataset (default 8 validation + 66 test sequences,
   640x360, ``cablekit simulate dataset``) unless ``--data`` already holds one;
2. evaluates it with each flow estimator (default DIS and the oracle, i.e. the
   simulator's ground-truth flow, which separates flow errors from algorithm
   errors) with ``run_evaluation`` (cached and resumable under ``--out``);
3. prints the Table III and Table IV analogues side by side with the paper's
   rows, and the paper's qualitative claims;
4. times the threshold search against a naive per-grid-point mask evaluation
   on the same validation data (ratio measured in this run).

The simulation runs through cablekit's executor (``--jobs N`` local processes
or ``--ray [ADDRESS]``), with the camera effects (default ``realistic``; a
comma-separated list such as ``realistic,none`` simulates and evaluates one
dataset per setting, under ``OUT/camera_<setting>/``). ``--paper-scale`` is the
paper's run: 8 + 66 sequences of ~400 images at 1280x720 with ground-truth
flow on every image (compressed) and the task-board crop scaled 1.5x (the
simulator writes ``scale_factor`` 1.5), with and without camera effects::

    .venv/bin/python benchmarks/bench_evaluate.py --out /shared/bench --paper-scale \
        --ray auto --jobs 16

``--quick`` is the same protocol on two tiny simulated sequences (one validation,
one test, 64x36, one short action each, clean camera, no panels) in a temporary folder
unless ``--out`` is given: seconds, and figures that mean nothing.

Usage::

    .venv/bin/python benchmarks/bench_evaluate.py --quick [--json FILE]
    .venv/bin/python benchmarks/bench_evaluate.py --out /tmp/bench_eval \
        [--data DIR] [--validation 8 --test 66 --width 640 --height 360 --seed 0] \
        [--frames-per-period 60 --flow-every 1] [--camera-effects realistic,none] \
        [--flows dis,oracle] [--jobs 2] [--ray [ADDRESS]] [--paper-scale]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import Headline, add_arguments, machine_line, report


def simulate_quick(data: Path, args: argparse.Namespace) -> None:
    """The ``--quick`` dataset: one validation and one test sequence of one short action."""
    from cablekit.sim.dataset import DatasetConfig, simulate_dataset
    from cablekit.sim.interaction import InteractionConfig
    from cablekit.sim.scene_layout import SceneConfig

    interaction = InteractionConfig(
        frames_per_period=4, periods=1, approach_frames=2, retract_frames=2, target_settle=0.5
    )
    scene = SceneConfig(width=args.width, height=args.height, texture_size=(256, 192))
    config = DatasetConfig(
        validation=1, test=1, seed=args.seed, scene=scene, interaction=interaction
    )
    t = time.perf_counter()
    simulate_dataset(data, config)
    print(f"simulated {data} (2 tiny sequences) in {time.perf_counter() - t:.0f} s")


def simulate(data: Path, args: argparse.Namespace) -> None:
    from cablekit.cli import main

    if args.skip_simulate:
        return
    if args.quick:
        simulate_quick(data, args)
        return
    cmd = ["simulate", "dataset", "--out", str(data), "--validation", str(args.validation)]
    cmd += ["--test", str(args.test), "--seed", str(args.seed), "--jobs", str(args.jobs)]
    if args.width:
        cmd += ["--width", str(args.width), "--height", str(args.height)]
    cmd += ["--frames-per-period", str(args.frames_per_period)]
    cmd += ["--flow-every", str(args.flow_every), "--camera-effects", args.effects]
    if args.ray is not None:
        cmd += ["--ray", args.ray] if args.ray else ["--ray"]
    t = time.perf_counter()
    rc = main(cmd)
    if rc != 0:
        raise SystemExit(f"simulate failed with status {rc}")
    print(f"simulated {data} in {time.perf_counter() - t:.0f} s: cablekit {' '.join(cmd)}")


def side_by_side(reports: dict) -> str:
    from cablekit.evaluate.protocol import PAPER_TABLE_IV
    from cablekit.evaluate.report import markdown_table

    flows = list(reports)
    keys = []
    for r in next(iter(reports.values())).table_iv:
        keys.append((r.method, r.beta, r.combine, r.label))
    rows = []
    for method, beta, combine, label in keys:
        line = [label, f"{beta:g}"]
        for flow in flows:
            m = next(
                r.metrics
                for r in reports[flow].table_iv
                if (r.method, r.beta, r.combine) == (method, beta, combine)
            )
            line.append(f"{m.recall:.3f} / {m.precision:.3f} / {m.f_beta:.3f} / {m.iou:.3f}")
        paper = PAPER_TABLE_IV.get((method, beta, combine))
        line.append("–" if paper is None else " / ".join(f"{v:.3f}" for v in paper))
        rows.append(line)
    header = ["Method", "β", *[f"{f}: R / P / F_β / IoU" for f in flows], "paper"]
    return markdown_table(header, rows)


def search_speed(data: Path, out: Path, flow: str) -> tuple[str, float]:
    """Fast search vs. naive mask evaluation at a sample of grid points, same data."""
    from cablekit.evaluate import EvaluationOptions
    from cablekit.evaluate.metrics import confusion, union_mask
    from cablekit.evaluate.runner import load_scores
    from cablekit.evaluate.scores import method_masks
    from cablekit.evaluate.search import SearchGrids, search_thresholds
    from cablekit.io import CMCorDataset

    dataset = CMCorDataset(data)
    options = EvaluationOptions(flow=flow)
    scores = [load_scores(dataset, n, out, options)[0] for n in dataset.split_names("validation")]
    t = time.perf_counter()
    search_thresholds(scores, methods=("mcor",))
    fast = time.perf_counter() - t
    grids = SearchGrids()
    n_points = len(grids.c0_min) * len(grids.r2_min)
    sample = 20
    t = time.perf_counter()
    for c0 in grids.c0_min[:sample]:
        for s in scores:
            confusion(
                union_mask(method_masks(s, "mcor", {"c0_min": c0, "r2_min": 0.5})), s.ground_truth
            )
    naive = (time.perf_counter() - t) / sample * n_points
    h, w = scores[0].shape
    text = (
        f"MCor threshold search, {len(scores)} validation sequences {w}x{h}, "
        f"{len(grids.c0_min)}x{len(grids.r2_min)} grid, 4 betas: {fast:.2f} s; naive masks at "
        f"every grid point (extrapolated from {sample}): {naive:.0f} s; ratio {naive / fast:.0f}x"
    )
    return text, naive / fast


def false_positive_breakdown(data: Path, out: Path, report, flow: str) -> str:
    """Where the false positives of each method's union (beta-0.4 thresholds) lie, on the test
    split of a simulated dataset: on other cables (ground_truth/instance_mask_CC.png), in the
    region the arm covered in at least half of the action images (arm_*.png), or elsewhere."""
    import json

    from cablekit.evaluate import EvaluationOptions
    from cablekit.evaluate.metrics import union_mask
    from cablekit.evaluate.report import markdown_table
    from cablekit.evaluate.runner import load_scores
    from cablekit.evaluate.scores import METHOD_THRESHOLDS, method_masks
    from cablekit.io import CMCorDataset, parse_actions_file, read_mask

    dataset = CMCorDataset(data)
    options = EvaluationOptions(flow=flow)
    thresholds = {r["beta"]: r for r in report.table_iii}[0.4]
    # per method: tp, fp on other cables, fp on arm region, fp other
    totals = {m: np.zeros(4) for m in METHOD_THRESHOLDS}
    moved = []
    for name in dataset.split_names("test"):
        seq_dir = dataset.sequence_dir(name)
        gt_dir = seq_dir / "ground_truth"
        info = json.loads((gt_dir / "cables.json").read_text())
        grasped = info["grasp"]["cable"]
        moved.append(
            sum(
                1
                for c in info["cables"]
                if not c["grasped"] and (c.get("max_displacement") or 0) > 0.005
            )
        )
        scores = load_scores(dataset, name, out, options)[0]
        others = np.zeros(scores.shape, bool)
        for c in info["cables"]:
            path = gt_dir / f"instance_mask_{c['id']:02d}.png"
            if c["id"] != grasped and path.is_file():
                others |= read_mask(path)
        actions = parse_actions_file(seq_dir / "actions_gripper.json").actions
        idx = np.flatnonzero(actions >= 0)[::4]
        arm = np.zeros(scores.shape, np.float32)
        n_arm = 0
        for i in idx:
            path = seq_dir / f"arm_{i:08d}.png"
            if path.is_file():
                arm += read_mask(path)
                n_arm += 1
        arm_region = arm >= 0.5 * max(n_arm, 1)
        gt = scores.ground_truth
        for m, names in METHOD_THRESHOLDS.items():
            if any(k not in thresholds for k in names):  # a method the report did not search
                continue
            th = {k: thresholds[k] for k in names}
            pred = union_mask(method_masks(scores, m, th))
            fp = pred & ~gt
            totals[m] += [
                np.count_nonzero(pred & gt),
                np.count_nonzero(fp & others),
                np.count_nonzero(fp & ~others & arm_region),
                np.count_nonzero(fp & ~others & ~arm_region),
            ]
    rows = []
    for m, t in totals.items():
        if not t.any():
            continue
        pred = t.sum()
        rows.append([m, f"{int(pred)}"] + [f"{100 * v / max(pred, 1):.1f}%" for v in t])
    table = markdown_table(
        [
            "method (β 0.4, union)",
            "predicted px",
            "on grasped cable (TP)",
            "FP other cables",
            "FP arm region",
            "FP elsewhere",
        ],
        rows,
    )
    return (
        f"{table}\n\nTest sequences with a non-grasped cable moved > 5 mm: "
        f"{sum(1 for k in moved if k)}/{len(moved)} (mean {np.mean(moved):.2f} cables)"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="output folder (required without --quick)")
    p.add_argument("--data", type=Path, help="dataset folder (default OUT/dataset)")
    p.add_argument("--skip-simulate", action="store_true", help="use --data as it is")
    p.add_argument("--validation", type=int, default=8)
    p.add_argument("--test", type=int, default=66)
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=360)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--frames-per-period", type=int, default=60)
    p.add_argument("--flow-every", type=int, default=1)
    p.add_argument("--camera-effects", default="realistic", help="comma-separated list")
    p.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS")
    p.add_argument("--paper-scale", action="store_true", help="8 + 66 at 1280x720, both cameras")
    p.add_argument("--flows", default="dis,oracle")
    p.add_argument("--panels", type=int, default=None)
    add_arguments(p)
    args = p.parse_args()
    machine = machine_line()
    print(machine)
    scratch = None
    if args.quick:
        args.width, args.height, args.camera_effects, args.jobs = 64, 36, "none", 1
        args.panels = 0 if args.panels is None else args.panels
        if args.out is None:
            args.out = scratch = Path(tempfile.mkdtemp(prefix="bench_evaluate_"))
    elif args.out is None:
        p.error("--out is required (or --quick)")
    if args.paper_scale:
        args.validation, args.test, args.width, args.height = 8, 66, 1280, 720
        args.frames_per_period, args.flow_every = 60, 1
        args.camera_effects = "realistic,none"
    settings = args.camera_effects.split(",")
    root, data = args.out, args.data
    headlines = []
    for effects in settings:
        args.effects = effects
        if len(settings) > 1:
            args.out = root / f"camera_{effects}"
            args.data = None if data is None else data / f"camera_{effects}"
            print(f"\n# camera effects: {effects}\n")
        t = time.perf_counter()
        headlines.append(run_benchmark(args))
        print(f"\ncamera {effects}: simulated and evaluated in {time.perf_counter() - t:.0f} s")
    report(headlines, args, machine)
    if scratch is not None:
        shutil.rmtree(scratch, ignore_errors=True)


def run_benchmark(args: argparse.Namespace) -> Headline:
    """Simulate (unless --skip-simulate) and evaluate one dataset; print the tables; return the
    threshold search's speed against the naive search."""

    import matplotlib

    matplotlib.use("Agg")
    from cablekit.evaluate import EvaluationOptions, run_evaluation
    from cablekit.evaluate.report import table_iii_markdown

    data = args.data or args.out / "dataset"
    simulate(data, args)
    disk = sum(f.stat().st_size for f in data.rglob("*") if f.is_file())
    print(f"dataset {data}: {disk / 1e9:.2f} GB on disk")
    reports = {}
    for flow in args.flows.split(","):
        t = time.perf_counter()
        options = EvaluationOptions(
            flow=flow,
            jobs=args.jobs,
            panels=args.panels,
            command=f"benchmarks/bench_evaluate.py (flow {flow})",
        )
        reports[flow] = run_evaluation(data, args.out / f"eval_{flow}", options)
        print(f"\n## flow {flow}: evaluated in {time.perf_counter() - t:.0f} s")
        print(f"report: {reports[flow].report_path}\n")
        print(table_iii_markdown(reports[flow].table_iii))
        for claim, holds in reports[flow].claims:
            print(f"- {claim}: {'holds' if holds else 'does NOT hold'}")
    print("\n## Table IV analogue, all flows, paper beside\n")
    print(side_by_side(reports))
    for flow in reports:
        print(f"\n## Where the predicted pixels lie ({flow} flow, test split)\n")
        try:
            print(false_positive_breakdown(data, args.out / f"eval_{flow}", reports[flow], flow))
        except (OSError, KeyError) as exc:
            print(f"(not a simulated dataset with ground_truth/: {exc})")
    print()
    text, ratio = search_speed(data, args.out / f"eval_{next(iter(reports))}", next(iter(reports)))
    print(text)
    return Headline(
        "evaluation",
        f"threshold search of the evaluation protocol (camera {args.effects})",
        text.split(": ", 1)[1].split(";")[0],
        ratio,
        "faster than naive masks at every grid point (same data)",
    )


if __name__ == "__main__":
    main()
