"""The evaluation protocol of paper 000, Sec. V, end to end: :func:`run_evaluation`.

1. segments (MSeg, MCor and the no-gripper ablation in one pass) every
   annotated sequence that has no current cache entry
   (:mod:`cablekit.evaluate.cache`, :mod:`cablekit.evaluate.jobs`; resumable,
   run through an executor: local processes by default);
   Before any work, the dataset is checked (:mod:`cablekit.evaluate.dataset`: every
   annotated sequence must be complete, have actions and be annotated once, on its
   target image) and the output folder claimed (:func:`cablekit.io.outputs.claim_output_folder`);
2. searches the thresholds on the validation split (Table III);
3. evaluates the test split with the thresholds of every beta, union and
   intersection (Table IV), and the runtimes per stage (Table VI); with
   ``table_v`` (the default), scores the cable instance nearest the grasp point
   of every test target image beside MCor (Table V, :mod:`cablekit.evaluate.passive`);
4. with ``score_mask``, scores the learned cable mask and the ridge baselines on
   every target image against the simulator's instance masks
   (:mod:`cablekit.evaluate.mask_scoring`);
5. writes ``report.md``, ``table_iii.csv``, ``table_iv.csv``, ``table_v.csv`` (with
   ``table_v``), ``per_sequence.csv``,
   ``table_viii.csv`` (when the dataset groups sequences into multi-grasp cables),
   ``mask_scores.csv`` (with ``score_mask``),
   ``results.json`` and figures under ``figures/`` (:mod:`cablekit.evaluate.outputs`).

It runs unchanged on the real CMCor layout and on simulated datasets
(``cablekit simulate dataset``); ``cablekit evaluate`` is its command line.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError
from cablekit.evaluate.cache import options_cache_dir
from cablekit.evaluate.dataset import evaluation_splits
from cablekit.evaluate.grow_search import growth_grid_report, search_growth
from cablekit.evaluate.jobs import Executor, segment_missing
from cablekit.evaluate.mask_scoring import (
    MASK_SCORES_FILE,
    check_mask_scoring,
    mask_score_rows,
    mask_scores_json,
    mask_scores_markdown,
    remove_stale_mask_scores,
    score_masks,
)
from cablekit.evaluate.options import EvaluationOptions
from cablekit.evaluate.outputs import (
    multigrasp_table,
    package_versions,
    per_sequence_markdown,
    per_sequence_rows,
    report_beta,
    report_markdown,
    sequence_panel_file,
    summary_figures,
    summary_text,
)
from cablekit.evaluate.passive import (
    TABLE_V_FILE,
    check_table_v,
    remove_stale_table_v,
    score_passive_sequence,
    table_v,
    table_v_csv_rows,
    table_v_json,
    table_v_markdown,
)
from cablekit.io import atomic_path, write_csv, write_json
from cablekit.io.outputs import claim_output_folder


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
    table_v: list = field(default_factory=list)


def is_evaluation_output(path: Path) -> bool:
    """Whether ``path`` is an evaluation output written before output markers existed:
    its ``results.json`` holds Table III and the versions, or it holds a segmentation cache."""
    import json

    try:
        doc = json.loads((Path(path) / "results.json").read_text())
    except (OSError, ValueError):
        doc = None
    if isinstance(doc, dict) and "table_iii" in doc and "versions" in doc:
        return True
    return (Path(path) / "segmentation").is_dir()


def load_scores(dataset, name: str, out_dir: Path, options: EvaluationOptions):
    """The cached result of one sequence as :class:`~cablekit.evaluate.SequenceScores`.

    Returns the scores, the :class:`~cablekit.interactive.SegmentationResult` and the
    annotation's image index.
    """
    from cablekit.evaluate.scores import scores_from_result
    from cablekit.interactive.result_folder import read_segmentation_result

    path = options_cache_dir(out_dir, options, name)
    result = read_segmentation_result(path)
    annotation = dataset.annotation(name)
    if annotation is None:
        raise FormatError(f"{dataset.root}: sequence {name} has no annotation")
    result.sequence = name
    prior, image = sequence_prior(dataset, name, options)
    scores = scores_from_result(result, annotation.mask, prior, options.prior_soft, image)
    return scores, result, annotation.index


def sequence_prior(
    dataset, name: str, options: EvaluationOptions
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The cable prior of a sequence's target image under ``options.prior`` and that
    RGB image (growing's colour check needs it); (None, None) without a prior.

    The learned model runs once per target image; "truth" reads the simulator's
    cable masks; a folder holds ``<sequence>.png|.npy``.
    """
    from cablekit.detect.prior import cable_prior
    from cablekit.errors import InputError

    if options.prior == "none":
        return None, None
    sequence_dir = dataset.sequence_dir(name)
    rgb = dataset.read(name).target_frame().rgb
    try:
        return cable_prior(options.prior, rgb, sequence_dir, name), rgb
    except InputError as exc:
        if name in str(exc):
            raise
        raise InputError(f"sequence {name}: {exc}") from None


def run_evaluation(
    dataset_dir: Path,
    out_dir: Path,
    options: EvaluationOptions | None = None,
    executor: Executor | None = None,
) -> EvaluationReport:
    """Segment what is missing, search thresholds on validation, evaluate test, write the report.

    Parameters
    ----------
    dataset_dir : Path
        A CMCor-layout dataset (real or simulated) with validation and test annotations.
    out_dir : Path
        Output folder; holds the segmentation cache, report.md, CSV, JSON and figures.
    options : EvaluationOptions, optional
    executor : callable, optional
        Runs the segmentation jobs: ``executor(fn, tasks, progress)`` (see
        :mod:`cablekit.evaluate.jobs`); default: ``options.jobs`` local processes.

    Returns
    -------
    EvaluationReport
        The tables, the claims check and the printed summary text.

    Examples
    --------
    >>> from cablekit.evaluate import EvaluationOptions, run_evaluation
    >>> report = run_evaluation("CMCor", "eval_out", EvaluationOptions(jobs=2))  # doctest: +SKIP
    >>> print(report.text)  # doctest: +SKIP
    """
    from cablekit.evaluate.multigrasp import table_viii_csv_rows
    from cablekit.evaluate.protocol import evaluate_sequence, table_iii, table_iv, table_vi
    from cablekit.evaluate.report import (
        qualitative_claims,
        table_iii_csv_rows,
        table_iv_csv_rows,
    )
    from cablekit.evaluate.scores import method_masks
    from cablekit.evaluate.search import search_with_counts
    from cablekit.io import CMCorDataset

    options = (options or EvaluationOptions()).check()
    out_dir = Path(out_dir)
    dataset = CMCorDataset(Path(dataset_dir))
    splits = evaluation_splits(dataset)
    validation, test = splits.validation, splits.test
    if not validation:
        raise FormatError(
            f"{dataset_dir}: no annotated validation sequence to search thresholds on"
        )
    if not test:
        raise FormatError(f"{dataset_dir}: no annotated test sequence to evaluate")
    if options.score_mask:
        check_mask_scoring(dataset, test)
    if options.table_v:
        check_table_v(dataset, test)
    claim_output_folder(out_dir, "evaluation", "--out", is_evaluation_output)
    seconds: dict[str, float] = {}

    t0 = time.perf_counter()
    ran = segment_missing(dataset, validation + test, out_dir, options, executor)
    seconds["segmentation"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    val_scores = []
    timings = []
    for name in validation:
        s, result, _ = load_scores(dataset, name, out_dir, options)
        val_scores.append(s)
        timings.append(result.timings.to_dict())
    methods = options.evaluated_methods()
    choices, counts = search_with_counts(
        val_scores, options.betas, methods, objective=options.objective
    )
    if options.grow:
        choices = search_growth(val_scores, choices, options.objective)
    seconds["threshold search"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    beta = report_beta(options.betas)
    mcor = choices.get(("mcor", beta))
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
            panels.append(sequence_panel_file(dataset, s, choices, beta, fig_dir, "validation"))
    del val_scores
    evaluations = []
    passive = []  # Table V: the instance nearest the grasp point, per test sequence
    passive_s = 0.0
    for name in test:
        s, result, _ = load_scores(dataset, name, out_dir, options)
        timings.append(result.timings.to_dict())
        evaluations.append(evaluate_sequence(s, choices))
        if options.table_v:
            t1 = time.perf_counter()
            passive.append(score_passive_sequence(dataset, name, s.ground_truth, s.target_image))
            passive_s += time.perf_counter() - t1
        if s.name in members:
            grasps[s.name] = (method_masks(s, "mcor", mcor.thresholds), s.ground_truth)
        if len(panels) < n_panels:
            panels.append(sequence_panel_file(dataset, s, choices, beta, fig_dir, "test"))
    seconds["test evaluation and panels"] = time.perf_counter() - t0 - passive_s
    if options.table_v:
        seconds["Table V (passive instances)"] = passive_s

    t0 = time.perf_counter()
    t8, n_groups = multigrasp_table(groups, grasps, beta)
    seconds["multi-grasp"] = time.perf_counter() - t0

    mask_report = None
    if options.score_mask:
        t0 = time.perf_counter()
        mask_report = score_masks(dataset, validation, test, options, executor)
        seconds["mask scores"] = time.perf_counter() - t0

    t3 = table_iii(choices)
    t4 = table_iv(evaluations, options.betas, methods)
    t6 = table_vi(timings)
    t5 = table_v(passive, t4, beta) if options.table_v else []
    claims = qualitative_claims(t4, beta)
    t4_dicts = [r.as_dict() for r in t4]
    summary_figs = summary_figures(counts, choices, beta, t4_dicts, fig_dir, options)

    # files
    write_csv(out_dir / "table_iii.csv", table_iii_csv_rows(t3, options.flow))
    write_csv(out_dir / "table_iv.csv", table_iv_csv_rows(t4, options.flow))
    if options.table_v:
        write_csv(out_dir / TABLE_V_FILE, table_v_csv_rows(t5))
    else:
        remove_stale_table_v(out_dir / TABLE_V_FILE)
    t8_rows = table_viii_csv_rows(t8)
    if t8_rows:
        write_csv(out_dir / "table_viii.csv", t8_rows)
    write_csv(out_dir / "per_sequence.csv", per_sequence_rows(evaluations))
    if mask_report is not None:
        write_csv(out_dir / MASK_SCORES_FILE, mask_score_rows(mask_report))
    else:
        remove_stale_mask_scores(out_dir / MASK_SCORES_FILE)
    versions = package_versions()
    results = {
        "dataset": str(Path(dataset_dir).resolve()),
        "flow": options.flow,
        "depth": options.depth,
        "arm_masks": options.arm_masks,
        "photometric_max": options.photometric_max,
        "fb_max": options.fb_max,
        "prior": options.prior,
        "prior_soft": options.prior_soft,
        "grow": options.grow,
        "grow_grid": growth_grid_report() if options.grow else None,
        "objective": options.objective,
        "validation": validation,
        "test": test,
        "table_iii": t3,
        "table_iv": t4_dicts,
        "table_v": table_v_json(t5, passive, beta) if options.table_v else None,
        "table_vi": [r.__dict__ for r in t6],
        "table_viii": t8_rows,
        "mask_scores": None if mask_report is None else mask_scores_json(mask_report),
        "claims": [{"claim": c, "holds": h} for c, h in claims],
        "versions": versions,
        "command": options.command,
        "seconds": seconds,
    }
    write_json(out_dir / "results.json", results)

    tables = {"iii": t3, "iv": t4, "vi": t6, "viii": t8}
    tables["v"] = table_v_markdown(t5, passive, beta) if options.table_v else ""
    sizes = {"validation": len(validation), "test": len(test), "groups": n_groups}
    text = summary_text(tables, sizes, claims, beta, options.flow)
    if mask_report is not None:
        text += "\n\n" + mask_scores_markdown(mask_report)
    per_seq_md = per_sequence_markdown(evaluations, beta, options)
    header = {
        "dataset": Path(dataset_dir).resolve(),
        "validation": len(validation),
        "test": len(test),
        "ran": ran,
        "versions": versions,
        "seconds": seconds,
    }
    rel = [p.relative_to(out_dir) for p in summary_figs + panels]
    report_path = out_dir / "report.md"
    with atomic_path(report_path) as tmp:
        tmp.write_text(report_markdown(header, text, per_seq_md, rel, options))
    return EvaluationReport(out_dir, report_path, t3, t4, t6, claims, text, seconds, t5)
