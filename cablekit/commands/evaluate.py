"""``cablekit evaluate DATASET_DIR --out DIR``: the evaluation protocol of paper 000, Sec. V.

1. Segments (MSeg, MCor and the no-gripper ablation in one pass) every annotated
   sequence that has no cached result yet, under
   ``DIR/segmentation/<flow>-<depth>[-arm|-armauto][-pcV]/<sequence>/`` (resumable;
   ``--jobs N`` processes; ``--arm-masks on|auto`` excludes arm-covered samples
   and ``--photometric-max V`` photometrically inconsistent ones, see
   :class:`~cablekit.interactive.SegmentationConfig`; the defaults, off, are
   the paper's formulation);
2. searches the thresholds on the validation split (Table III);
3. evaluates the test split with the thresholds of every beta, union and
   intersection (Table IV), and the runtimes per stage (Table VI);
4. writes ``report.md``, ``table_iii.csv``, ``table_iv.csv``, ``per_sequence.csv``,
   ``table_viii.csv`` (when the dataset groups sequences into multi-grasp cables),
   ``results.json`` and figures under ``figures/`` (a Fig. 4-style panel per
   sequence, the validation F-beta surface of MCor, bars of the union metrics).

It runs unchanged on the real CMCor layout and on simulated datasets
(``cablekit simulate dataset``). :func:`run_evaluation` is the same as a
function (used by ``make demo``).
"""

from __future__ import annotations

import argparse
import datetime
import platform
import shlex
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cablekit.commands.common import parse_list
from cablekit.errors import FormatError, InputError
from cablekit.evaluate.metrics import PAPER_BETAS
from cablekit.evaluate.scores import METHODS
from cablekit.io import atomic_path, write_csv, write_json

if TYPE_CHECKING:
    from cablekit.interactive.config import SegmentationConfig

#: Flow estimators the command accepts (those that need no extra option).
FLOW_CHOICES = ("dis", "farneback", "oracle", "tvl1", "deepflow", "rlof")

#: ``--arm-masks`` values, the ``use_arm_masks`` they give and their cache folder suffix.
ARM_MASK_CHOICES = ("off", "on", "auto")
_ARM_MASK_VALUES = {"off": False, "on": True, "auto": None}
_ARM_MASK_SUFFIX = {"off": "", "on": "-arm", "auto": "-armauto"}


@dataclass(frozen=True)
class EvaluationOptions:
    """Options of :func:`run_evaluation`.

    Parameters
    ----------
    flow : str
        Flow estimator name (``"dis"``; ``"oracle"`` reads the simulator's ground truth).
    jobs : int
        Sequences segmented in parallel processes (each also runs its two pipeline threads).
    methods : tuple of str
        Methods to evaluate, any of "mseg", "flowstd", "mcor".
    betas : tuple of float
        F-beta weights of the threshold search (Table III).
    depth : str
        Eq. 3 depth: "gripper" (the paper's experiments) or "pixel".
    arm_masks : str
        "off" (default: the paper's formulation), "on" (exclude samples where the
        dilated arm mask covers a pixel; every sequence needs arm masks) or "auto"
        (on for sequences with arm masks and without ``poor_arm_masks``). Part of
        the cache key.
    photometric_max : float or None
        Photometric consistency check (``SegmentationConfig.photometric_max``);
        None (default) is off, the paper's formulation. Part of the cache key.
    panels : int or None
        Fig. 4-style panels to draw (validation then test sequences); None: all.
    progress : bool
        Show a tqdm progress bar and print what is done on stderr.
    command : str
        The command line recorded in the report.
    """

    flow: str = "dis"
    jobs: int = 1
    methods: tuple[str, ...] = METHODS
    betas: tuple[float, ...] = PAPER_BETAS
    depth: str = "gripper"
    arm_masks: str = "off"
    photometric_max: float | None = None
    panels: int | None = None
    progress: bool = True
    command: str = ""


@dataclass
class EvaluationReport:
    """What :func:`run_evaluation` produced."""

    out_dir: Path
    report_path: Path
    table_iii: list[dict]
    table_iv: list
    table_vi: list
    claims: list[tuple[str, bool | None]]
    text: str = ""
    seconds: dict[str, float] = field(default_factory=dict)


# --- the command ------------------------------------------------------------------------------


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate MSeg / MCor / ablation on a CMCor-layout dataset (paper 000, Sec. V)",
        description="Segment every annotated sequence that is not cached yet, search the "
        "thresholds on the validation split (Table III), evaluate the test split (Tables IV, "
        "VI) and write report.md, CSV, JSON and figures under --out.",
    )
    p.add_argument("dataset_dir", type=Path, help="a folder holding motion_correlation_buffers/")
    p.add_argument("--out", type=Path, required=True, help="output folder (also the cache)")
    p.add_argument(
        "--flow",
        default="dis",
        choices=FLOW_CHOICES,
        help="optical flow (default dis; oracle = simulator ground truth)",
    )
    p.add_argument(
        "--jobs", type=int, default=1, help="sequences segmented in parallel (default 1)"
    )
    p.add_argument(
        "--methods",
        default=",".join(METHODS),
        help=f"comma-separated subset of {','.join(METHODS)} (default all)",
    )
    betas = ",".join(map(str, PAPER_BETAS))
    p.add_argument("--betas", default=betas, help=f"F-beta weights (default {betas})")
    p.add_argument(
        "--depth",
        default="gripper",
        choices=("gripper", "pixel"),
        help="depth of Eq. 3 (default gripper)",
    )
    p.add_argument(
        "--arm-masks",
        default="off",
        choices=ARM_MASK_CHOICES,
        help="exclude arm-covered samples: off (default, the paper's formulation), on, or auto "
        "(when a sequence has arm masks and poor_arm_masks is not set)",
    )
    p.add_argument(
        "--photometric-max",
        type=float,
        default=None,
        metavar="V",
        help="exclude moving samples whose flow-matched colour differs by more than V (0-255) "
        "from the target's (default off, the paper's formulation; cablekit segment has it on)",
    )
    p.add_argument(
        "--panels",
        type=int,
        default=None,
        help="number of Fig. 4-style panels to draw (default: every sequence)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _command_line(args: argparse.Namespace) -> str:
    """The full command line equivalent to the parsed arguments (recorded in the report)."""
    parts = ["cablekit", "evaluate", str(args.dataset_dir), "--out", str(args.out)]
    parts += ["--flow", args.flow, "--jobs", str(args.jobs), "--methods", args.methods]
    parts += ["--betas", args.betas, "--depth", args.depth, "--arm-masks", args.arm_masks]
    if args.photometric_max is not None:
        parts += ["--photometric-max", f"{args.photometric_max:g}"]
    if args.panels is not None:
        parts += ["--panels", str(args.panels)]
    return " ".join(shlex.quote(p) for p in parts)


def run(args: argparse.Namespace) -> int:
    methods = tuple(parse_list(args.methods, "methods", str))
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise InputError(f"--methods: expected a subset of {','.join(METHODS)}, got {bad[0]!r}")
    betas = tuple(parse_list(args.betas, "betas", float))
    if any(not b > 0 for b in betas):
        raise InputError("--betas: expected positive numbers")
    if args.jobs < 1:
        raise InputError(f"--jobs: expected at least 1, got {args.jobs}")
    if args.photometric_max is not None and not args.photometric_max >= 0:
        raise InputError(
            f"--photometric-max: expected a non-negative number, got {args.photometric_max}"
        )
    options = EvaluationOptions(
        flow=args.flow,
        jobs=args.jobs,
        methods=methods,
        betas=betas,
        depth=args.depth,
        arm_masks=args.arm_masks,
        photometric_max=args.photometric_max,
        panels=args.panels,
        progress=not args.quiet,
        command=_command_line(args),
    )
    report = run_evaluation(args.dataset_dir, args.out, options)
    print(report.text)
    print(f"\nreport: {report.report_path}")
    return 0


# --- segmentation cache -----------------------------------------------------------------------


def cache_dir(
    out_dir: Path,
    flow: str,
    depth: str,
    sequence: str,
    arm_masks: str = "off",
    photometric_max: float | None = None,
) -> Path:
    """Folder of the cached segmentation result of one sequence:
    ``segmentation/<flow>-<depth>[-arm|-armauto][-pcV]/<sequence>`` (``arm_masks``
    off / on / auto; ``V`` the photometric threshold when the check is on)."""
    if arm_masks not in _ARM_MASK_SUFFIX:
        raise InputError(
            f"arm masks: expected one of {', '.join(ARM_MASK_CHOICES)}, got {arm_masks!r}"
        )
    name = f"{flow}-{depth}{_ARM_MASK_SUFFIX[arm_masks]}"
    if photometric_max is not None:
        name += f"-pc{photometric_max:g}"
    return Path(out_dir) / "segmentation" / name / sequence


def _options_cache_dir(out_dir: Path, options: EvaluationOptions, sequence: str) -> Path:
    return cache_dir(
        out_dir, options.flow, options.depth, sequence, options.arm_masks, options.photometric_max
    )


def evaluation_config(
    arm_masks: str = "off", photometric_max: float | None = None
) -> SegmentationConfig:
    """The accumulation config of the evaluation (Table II; ``use_arm_masks`` of
    ``arm_masks``; the photometric check off unless ``photometric_max`` is given)."""
    from cablekit.interactive.config import SegmentationConfig

    return SegmentationConfig(
        use_arm_masks=_ARM_MASK_VALUES[arm_masks], photometric_max=photometric_max
    )


def _cache_is_current(path: Path, options: EvaluationOptions) -> bool:
    """Whether ``path`` holds a finished result of the same flow, depth and accumulation
    parameters (tau_n, tau_m, delta_g, the arm mask choice and, where masks were used,
    their margin and validity limits: the mask thresholds do not matter)."""
    from cablekit.io.results import read_result_json

    if not (path / "result.json").is_file():
        return False
    try:
        doc = read_result_json(path)
    except FormatError:
        return False
    wanted = evaluation_config(options.arm_masks, options.photometric_max)
    params = doc.get("parameters") or {}
    if params.get("photometric_max") != wanted.photometric_max:
        return False
    keys = ["tau_n", "tau_m", "delta_g"]
    used = params.get("use_arm_masks") or False  # results written before arm masks: False
    if wanted.use_arm_masks is not None and bool(used) != wanted.use_arm_masks:
        return False
    if used:
        keys += ["arm_margin", "min_valid_samples", "min_valid_fraction"]
        if bool(params.get("arm_follow_flow")) != wanted.arm_follow_flow:
            return False
    try:
        same = all(
            abs(float(params.get(k, float("nan"))) - float(getattr(wanted, k))) < 1e-12
            for k in keys
        )
    except (TypeError, ValueError):
        return False
    return same and doc.get("flow") == options.flow and doc.get("depth_mode") == options.depth


def write_cached_result(path: Path, result) -> None:
    """Write a segmentation result folder (the ``cablekit segment`` format, MCor masks)."""
    from cablekit.io.results import write_segmentation_result

    write_segmentation_result(path, result, "mcor")


@dataclass(frozen=True)
class SegmentJob:
    """One sequence to segment (picklable, for worker processes)."""

    sequence_dir: Path
    out_path: Path
    options: EvaluationOptions


def _segment_job(job: SegmentJob, progress=None) -> str:
    """Segment one sequence and write its result (runs in a worker process)."""
    from cablekit.flow import sequence_flow_estimator
    from cablekit.interactive.pipeline import metric_depth_for, segment_sequence
    from cablekit.io import read_sequence

    options = job.options
    sequence = read_sequence(job.sequence_dir)
    flow = sequence_flow_estimator(options.flow, job.sequence_dir, sequence.metadata.crop)
    metric = metric_depth_for(sequence, options.depth)
    config = evaluation_config(options.arm_masks, options.photometric_max)
    try:
        result = segment_sequence(sequence, flow, config, metric=metric, progress=progress)
    except InputError as exc:
        raise InputError(f"sequence {sequence.name}: {exc}") from None
    result.flow = options.flow
    result.depth_mode = options.depth
    write_cached_result(job.out_path, result)
    return sequence.name


def _frames_to_process(sequence_dir: Path) -> int:
    from cablekit.io import parse_actions_file

    actions = parse_actions_file(sequence_dir / "actions_gripper.json").actions
    return int(np.count_nonzero(actions >= 0)) + 1


def segment_missing(dataset, names: list[str], out_dir: Path, options: EvaluationOptions) -> int:
    """Segment every sequence of ``names`` without a cached result; returns how many ran."""
    jobs = [
        SegmentJob(dataset.sequence_dir(n), _options_cache_dir(out_dir, options, n), options)
        for n in names
    ]
    todo = [j for j in jobs if not _cache_is_current(j.out_path, options)]
    if not todo:
        return 0
    from tqdm import tqdm

    weights = {j.out_path: _frames_to_process(j.sequence_dir) for j in todo}
    bar = tqdm(
        total=sum(weights.values()),
        unit="img",
        desc=f"segment ({options.flow})",
        disable=not options.progress,
        dynamic_ncols=True,
    )
    try:
        if options.jobs == 1:
            for j in todo:
                done = [0]

                def tick(n: int, done: list = done) -> None:
                    bar.update(n - done[0])
                    done[0] = n

                _segment_job(j, tick)
                bar.update(max(weights[j.out_path] - done[0], 0))
        else:
            import multiprocessing

            ctx = multiprocessing.get_context("spawn")
            with ProcessPoolExecutor(max_workers=options.jobs, mp_context=ctx) as pool:
                pending = {pool.submit(_segment_job, j): j for j in todo}
                for f in as_completed(pending):
                    f.result()
                    bar.update(weights[pending[f].out_path])
    finally:
        bar.close()
    return len(todo)


# --- evaluation -------------------------------------------------------------------------------


def _load_scores(dataset, name: str, out_dir: Path, options: EvaluationOptions):
    from cablekit.evaluate.scores import scores_from_result
    from cablekit.io.results import read_segmentation_result

    path = _options_cache_dir(out_dir, options, name)
    result = read_segmentation_result(path)
    annotation = dataset.annotation(name)
    if annotation is None:
        raise FormatError(f"{dataset.root}: sequence {name} has no annotation")
    result.sequence = name
    return scores_from_result(result, annotation.mask), result, annotation.index


def _versions() -> dict[str, str]:
    import cv2
    import matplotlib
    import scipy

    import cablekit

    out = {
        "cablekit": cablekit.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "opencv": cv2.__version__,
        "matplotlib": matplotlib.__version__,
    }
    try:
        root = Path(cablekit.__file__).resolve().parent.parent
        commit = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        if commit.returncode == 0:
            out["git commit"] = commit.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return out


def _grasp_uv(sequence) -> tuple[float, float] | None:
    mask = sequence.grasped_segment
    if mask is None or not np.any(mask):
        return None
    rows, cols = np.nonzero(mask)
    return float(cols.mean()), float(rows.mean())


def _report_beta(betas: tuple[float, ...]) -> float:
    """The beta whose thresholds the panels, figures, Table VIII and claims use: 0.4 (the
    paper's choice) when searched, otherwise the first of ``betas``."""
    return 0.4 if 0.4 in betas else betas[0]


def _panel(dataset, scores, choices, beta: float, fig_dir: Path, split: str) -> Path:
    """Fig. 4-style panel of one sequence with every method's votes at ``beta``'s thresholds."""
    from cablekit.evaluate.figures import sequence_panel
    from cablekit.evaluate.metrics import confusion, metrics_from_confusion, union_mask
    from cablekit.evaluate.scores import METHOD_LABELS, method_masks

    sequence = dataset.read(scores.name)
    target = sequence.target_frame().rgb
    votes, captions = {}, {}
    for method in METHODS:
        if (method, beta) not in choices:
            continue
        masks = method_masks(scores, method, choices[(method, beta)].thresholds)
        label = METHOD_LABELS[method]
        votes[label] = masks.sum(axis=0)
        m = metrics_from_confusion(confusion(union_mask(masks), scores.ground_truth), beta)
        captions[label] = f"∪: R {m.recall:.2f}  P {m.precision:.2f}  F{beta:g} {m.f_beta:.2f}"
    fig = sequence_panel(
        target,
        scores.ground_truth,
        votes,
        captions,
        f"{split} / {scores.name}  (thresholds of β={beta:g}; green shades = votes V(p))",
        _grasp_uv(sequence),
    )
    path = fig_dir / "panels" / f"{split}_{scores.name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def _summary_figures(
    counts, choices, beta: float, table4_dicts, fig_dir: Path, options
) -> list[Path]:
    """The MCor validation F-beta surface at ``beta`` and the test bars of every beta."""
    from cablekit.evaluate.figures import f_beta_surface, table_iv_bars

    paths = []
    fig_dir.mkdir(parents=True, exist_ok=True)
    if "mcor" in counts:
        c = counts["mcor"]
        mean_f = c.metrics(beta, "union")[2].mean(axis=0)
        chosen = {
            b: (ch.thresholds["c0_min"], ch.thresholds["r2_min"])
            for (m, b), ch in choices.items()
            if m == "mcor"
        }
        fig = f_beta_surface(
            mean_f,
            c.grids["c0_min"],
            c.grids["r2_min"],
            chosen,
            f"MCor validation mean F{beta:g} of the union ({options.flow} flow)",
        )
        paths.append(fig_dir / "mcor_validation_surface.png")
        fig.savefig(paths[-1])
    for beta in options.betas:
        fig = table_iv_bars(
            table4_dicts, beta, f"test, union, thresholds of β={beta:g} ({options.flow} flow)"
        )
        paths.append(fig_dir / f"test_union_beta{beta:g}.png")
        fig.savefig(paths[-1])
    return paths


def _multigrasp_table(
    groups: list[list[str]], grasps: dict[str, tuple[np.ndarray, np.ndarray]], beta: float
):
    """Table VIII analogue over the dataset's multi-grasp groups (MCor, ``beta``'s thresholds);
    "1st grasp" rows are scored against the first sequence's annotation, "All grasps" rows
    against the last one's.

    ``grasps`` maps each annotated group member to its MCor masks (A, H, W) bool and its
    ground truth (H, W) bool. Groups with a member that has no annotation (so no
    segmentation) or another image size are skipped."""
    from cablekit.evaluate.multigrasp import MultiGraspCable, table_viii

    cables = []
    for group in groups:
        if len(group) < 2 or not set(group) <= grasps.keys():
            continue
        if len({grasps[n][1].shape for n in group}) != 1:
            continue
        cables.append(
            MultiGraspCable(
                name=group[0],
                kind="",
                action_masks=[list(grasps[n][0]) for n in group],
                ground_truths=[grasps[n][1] for n in group],
            )
        )
    return (table_viii(cables, beta) if cables else []), len(cables)


def _per_sequence_markdown(evaluations: list, beta: float, options: EvaluationOptions) -> str:
    """Per test sequence: recall / precision of each method's union at ``beta``'s thresholds."""
    from cablekit.evaluate.report import markdown_table
    from cablekit.evaluate.scores import METHOD_LABELS

    methods = [m for m in METHODS if m in options.methods]
    rows = []
    for e in evaluations:
        line = [e.name]
        for m in methods:
            r = e.metrics((m, beta, "union"))
            line.append(f"{r.recall:.2f} / {r.precision:.2f} / {r.f_beta:.2f}")
        rows.append(line)
    header = ["sequence", *[f"{METHOD_LABELS[m]} R / P / F{beta:g}" for m in methods]]
    return markdown_table(header, rows)


def run_evaluation(
    dataset_dir: Path, out_dir: Path, options: EvaluationOptions | None = None
) -> EvaluationReport:
    """Segment what is missing, search thresholds on validation, evaluate test, write the report.

    Parameters
    ----------
    dataset_dir : Path
        A CMCor-layout dataset (real or simulated) with validation and test annotations.
    out_dir : Path
        Output folder; holds the segmentation cache, report.md, CSV, JSON and figures.
    options : EvaluationOptions, optional

    Returns
    -------
    EvaluationReport
        The tables, the claims check and the printed summary text.
    """
    from cablekit.evaluate.multigrasp import table_viii_csv_rows, table_viii_markdown
    from cablekit.evaluate.protocol import evaluate_sequence, table_iii, table_iv, table_vi
    from cablekit.evaluate.report import (
        qualitative_claims,
        table_iii_csv_rows,
        table_iii_markdown,
        table_iv_csv_rows,
        table_iv_markdown,
        table_vi_markdown,
    )
    from cablekit.evaluate.scores import method_masks
    from cablekit.evaluate.search import search_with_counts
    from cablekit.io import CMCorDataset

    options = options or EvaluationOptions()
    out_dir = Path(out_dir)
    dataset = CMCorDataset(Path(dataset_dir))
    validation = dataset.split_names("validation")
    test = dataset.split_names("test")
    if not validation:
        raise FormatError(
            f"{dataset_dir}: no annotated validation sequence to search thresholds on"
        )
    if not test:
        raise FormatError(f"{dataset_dir}: no annotated test sequence to evaluate")
    out_dir.mkdir(parents=True, exist_ok=True)
    seconds: dict[str, float] = {}

    t0 = time.perf_counter()
    ran = segment_missing(dataset, validation + test, out_dir, options)
    seconds["segmentation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    val_scores = []
    timings = []
    for name in validation:
        s, result, _ = _load_scores(dataset, name, out_dir, options)
        val_scores.append(s)
        timings.append(result.timings.to_dict())
    choices, counts = search_with_counts(val_scores, options.betas, options.methods)
    seconds["threshold search"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    report_beta = _report_beta(options.betas)
    mcor = choices.get(("mcor", report_beta))
    groups = [g for g in dataset.multigrasp_groups() if len(g) >= 2] if mcor is not None else []
    members = {n for g in groups for n in g}
    # MCor masks and ground truth of the multi-grasp members, kept for Table VIII
    grasps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    fig_dir = out_dir / "figures"
    n_panels = options.panels if options.panels is not None else len(validation) + len(test)
    panels: list[Path] = []
    for s in val_scores:
        if s.name in members:
            grasps[s.name] = (method_masks(s, "mcor", mcor.thresholds), s.ground_truth)
        if len(panels) < n_panels:
            panels.append(_panel(dataset, s, choices, report_beta, fig_dir, "validation"))
    del val_scores
    evaluations = []
    mismatches = []
    for name in test:
        s, result, annotated = _load_scores(dataset, name, out_dir, options)
        timings.append(result.timings.to_dict())
        if result.target_index >= 0 and annotated != result.target_index:
            mismatches.append((name, annotated, result.target_index))
        evaluations.append(evaluate_sequence(s, choices))
        if s.name in members:
            grasps[s.name] = (method_masks(s, "mcor", mcor.thresholds), s.ground_truth)
        if len(panels) < n_panels:
            panels.append(_panel(dataset, s, choices, report_beta, fig_dir, "test"))
    seconds["test evaluation and panels"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    t8, n_groups = _multigrasp_table(groups, grasps, report_beta)
    seconds["multi-grasp"] = time.perf_counter() - t0

    t3 = table_iii(choices)
    t4 = table_iv(evaluations, options.betas, options.methods)
    t6 = table_vi(timings)
    claims = qualitative_claims(t4, report_beta)
    t4_dicts = [r.as_dict() for r in t4]
    summary_figs = _summary_figures(counts, choices, report_beta, t4_dicts, fig_dir, options)

    # files
    write_csv(out_dir / "table_iii.csv", table_iii_csv_rows(t3, options.flow))
    write_csv(out_dir / "table_iv.csv", table_iv_csv_rows(t4, options.flow))
    t8_rows = table_viii_csv_rows(t8)
    if t8_rows:
        write_csv(out_dir / "table_viii.csv", t8_rows)
    per_seq = []
    for e in evaluations:
        for (method, beta, combine), c in e.confusions.items():
            m = e.metrics((method, beta, combine))
            per_seq.append(
                {
                    "sequence": e.name,
                    "method": method,
                    "beta": beta,
                    "combine": combine,
                    "tp": c.tp,
                    "fp": c.fp,
                    "fn": c.fn,
                    **{k: v for k, v in m.as_dict().items() if k != "beta"},
                }
            )
    write_csv(out_dir / "per_sequence.csv", per_seq)
    versions = _versions()
    results = {
        "dataset": str(Path(dataset_dir).resolve()),
        "flow": options.flow,
        "depth": options.depth,
        "arm_masks": options.arm_masks,
        "photometric_max": options.photometric_max,
        "validation": validation,
        "test": test,
        "table_iii": t3,
        "table_iv": t4_dicts,
        "table_vi": [r.__dict__ for r in t6],
        "table_viii": t8_rows,
        "claims": [{"claim": c, "holds": h} for c, h in claims],
        "versions": versions,
        "command": options.command,
        "seconds": seconds,
    }
    write_json(out_dir / "results.json", results)

    text = "\n\n".join(
        [
            f"## Table III analogue (validation, {len(validation)} sequences, flow {options.flow}; "
            "paper values in parentheses)\n\n" + table_iii_markdown(t3),
            f"## Table IV analogue (test, {len(test)} sequences)\n\n" + table_iv_markdown(t4),
            "## Table VI analogue (runtimes)\n\n" + table_vi_markdown(t6),
            *(
                [
                    f"## Table VIII analogue (MCor multi-grasp, {n_groups} cables, thresholds of "
                    f"β = {report_beta:g}; 1st grasp vs its own target, all grasps vs the last grasp's "
                    "target)\n\n" + table_viii_markdown(t8)
                ]
                if t8
                else []
            ),
            f"## Claims of the paper (union, β = {report_beta:g})\n\n"
            + "\n".join(f"- {c}: {'holds' if h else 'does NOT hold'}" for c, h in claims),
        ]
    )
    per_seq_md = _per_sequence_markdown(evaluations, report_beta, options)
    if mismatches:
        text += "\n\nWarning: annotation index differs from the target image index for " + (
            ", ".join(f"{n} (annotation {a}, target {t})" for n, a, t in mismatches)
        )
    rel = [p.relative_to(out_dir) for p in summary_figs + panels]
    md = [
        "# cablekit evaluation report",
        "",
        f"- command: `{options.command or 'run_evaluation(...)'}`",
        f"- date: {datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- dataset: `{Path(dataset_dir).resolve()}` ({len(validation)} validation, "
        f"{len(test)} test sequences)",
        f"- flow: `{options.flow}`, depth of Eq. 3: `{options.depth}`, "
        f"arm masks: `{options.arm_masks}`, photometric check: "
        f"`{'off' if options.photometric_max is None else f'{options.photometric_max:g}'}`, "
        f"sequences segmented in this run: {ran}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        "- seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in seconds.items()),
        "",
        "Metrics are per sequence on the target image, then the mean over sequences. An empty "
        "prediction (or empty ground truth) scores 0 for recall, precision, F_β and IoU; both "
        "empty scores 1 ('empty' column: sequences with an empty prediction). Thresholds maximise "
        "the mean F_β of the union on the validation split.",
        "",
        text,
        "",
        "## Per test sequence (union)",
        "",
        per_seq_md,
        "",
        "## Figures",
        "",
        *[f"![{p.stem}]({p.as_posix()})" for p in rel],
        "",
    ]
    report_path = out_dir / "report.md"
    with atomic_path(report_path) as tmp:
        tmp.write_text("\n".join(md))
    return EvaluationReport(out_dir, report_path, t3, t4, t6, claims, text, seconds)
