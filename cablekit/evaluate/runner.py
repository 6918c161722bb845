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

   steps 1-3 run once per order (:func:`cablekit.evaluate.orders.evaluate_order`):
   offline and, with ``online``, online, whose rows stand beside the offline
   ones in Tables III and IV, with its latency after the target beside Table VI
   (Table V, Table VIII, the claims and the figures are of the offline order);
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
from cablekit.evaluate.dataset import evaluation_splits
from cablekit.evaluate.grow_search import growth_grid_report
from cablekit.evaluate.jobs import Executor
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
from cablekit.evaluate.orders import (  # noqa: F401 (load_scores, sequence_prior: the runner's API)
    TargetPriors,
    evaluate_order,
    load_scores,
    sequence_prior,
)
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
    latency: list = field(default_factory=list)


class _OfflineExtras:
    """What the offline order adds sequence by sequence (an :func:`evaluate_order` visit):
    the Fig. 4 panels, the MCor masks of the multi-grasp members (Table VIII) and the
    passive instance nearest the grasp point of every test sequence (Table V)."""

    def __init__(self, dataset, options: EvaluationOptions, n_sequences: int, fig_dir: Path):
        self.dataset, self.options, self.fig_dir = dataset, options, fig_dir
        self.beta = report_beta(options.betas)
        self.groups = [g for g in dataset.multigrasp_groups() if len(g) >= 2]
        self.members = {n for g in self.groups for n in g}
        self.n_panels = options.panels if options.panels is not None else n_sequences
        self.panels: list[Path] = []
        # MCor masks and ground truth of the multi-grasp members, kept for Table VIII
        self.grasps: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.passive: list = []  # Table V: the instance nearest the grasp point, per test sequence
        self.passive_s = 0.0

    def __call__(self, split: str, s, choices: dict) -> None:
        from cablekit.evaluate.scores import method_masks

        if split == "test" and self.options.table_v:
            t0 = time.perf_counter()
            self.passive.append(
                score_passive_sequence(self.dataset, s.name, s.ground_truth, s.target_image)
            )
            self.passive_s += time.perf_counter() - t0
        mcor = choices.get(("mcor", self.beta))
        if mcor is not None and s.name in self.members:
            self.grasps[s.name] = (method_masks(s, "mcor", mcor.thresholds), s.ground_truth)
        if len(self.panels) < self.n_panels:
            self.panels.append(
                sequence_panel_file(self.dataset, s, choices, self.beta, self.fig_dir, split)
            )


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
        The tables, the claims check and the printed summary text; with ``options.online``
        Tables III and IV hold the rows of both orders (``order``) and ``latency`` the
        seconds after the target image of each.

    Examples
    --------
    >>> from cablekit.evaluate import EvaluationOptions, run_evaluation
    >>> report = run_evaluation("CMCor", "eval_out", EvaluationOptions(jobs=2))  # doctest: +SKIP
    >>> print(report.text)  # doctest: +SKIP
    """
    from cablekit.evaluate.multigrasp import table_viii_csv_rows
    from cablekit.evaluate.protocol import latency_after_target, table_iii, table_iv, table_vi
    from cablekit.evaluate.report import (
        latency_markdown,
        qualitative_claims,
        table_iii_csv_rows,
        table_iv_csv_rows,
        table_vi_markdown,
    )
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

    fig_dir = out_dir / "figures"
    extras = _OfflineExtras(dataset, options, len(validation) + len(test), fig_dir)
    priors = TargetPriors(dataset, options, keep=options.online)
    orders = {}
    for order in options.orders():
        visit = extras if order == "offline" else None
        orders[order] = evaluate_order(
            dataset, splits, out_dir, options, order, executor, priors, visit
        )
    offline, online = orders["offline"], orders.get("online")
    seconds: dict[str, float] = {}
    for result in orders.values():
        seconds.update(result.seconds)
    seconds["test evaluation and panels"] -= extras.passive_s
    if options.table_v:
        seconds["Table V (passive instances)"] = extras.passive_s

    beta = report_beta(options.betas)
    t0 = time.perf_counter()
    t8, n_groups = multigrasp_table(extras.groups, extras.grasps, beta)
    seconds["multi-grasp"] = time.perf_counter() - t0

    mask_report = None
    if options.score_mask:
        t0 = time.perf_counter()
        mask_report = score_masks(dataset, validation, test, options, executor)
        seconds["mask scores"] = time.perf_counter() - t0

    methods = options.evaluated_methods()
    if online is None:
        t3 = table_iii(offline.choices)
    else:
        t3 = table_iii(offline.choices, "offline") + table_iii(online.choices, "online")
    t4 = table_iv(
        offline.evaluations, options.betas, methods, online.evaluations if online else None
    )
    t4_offline = [r for r in t4 if r.order == "offline"]
    t6 = table_vi(offline.timings)
    latency, online_text = [], ""
    if online is not None:
        prior_s = list(priors.seconds.values()) if options.prior != "none" else []
        latency = latency_after_target(offline.timings, online.timings, online.online, prior_s)
        online_text = (
            "Online order, per stage (stage 1 runs while the robot moves):\n\n"
            + table_vi_markdown(table_vi(online.timings))
            + "\n\nAfter the target image:\n\n"
            + latency_markdown(latency)
        )
    t5 = table_v(extras.passive, t4_offline, beta) if options.table_v else []
    claims = qualitative_claims(t4_offline, beta)
    t4_dicts = [r.as_dict(online is not None) for r in t4]
    offline_dicts = [r.as_dict() for r in t4_offline]
    summary_figs = summary_figures(
        offline.counts, offline.choices, beta, offline_dicts, fig_dir, options
    )

    # files
    write_csv(out_dir / "table_iii.csv", table_iii_csv_rows(t3, options.flow))
    write_csv(out_dir / "table_iv.csv", table_iv_csv_rows(t4, options.flow, online is not None))
    if options.table_v:
        write_csv(out_dir / TABLE_V_FILE, table_v_csv_rows(t5))
    else:
        remove_stale_table_v(out_dir / TABLE_V_FILE)
    t8_rows = table_viii_csv_rows(t8)
    if t8_rows:
        write_csv(out_dir / "table_viii.csv", t8_rows)
    if online is None:
        per_sequence = per_sequence_rows(offline.evaluations)
    else:
        per_sequence = per_sequence_rows(offline.evaluations, "offline")
        per_sequence += per_sequence_rows(online.evaluations, "online")
    write_csv(out_dir / "per_sequence.csv", per_sequence)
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
        **({"orders": list(options.orders())} if online is not None else {}),
        "validation": validation,
        "test": test,
        "table_iii": t3,
        "table_iv": t4_dicts,
        "table_v": table_v_json(t5, extras.passive, beta) if options.table_v else None,
        "table_vi": [r.__dict__ for r in t6],
        **(
            {
                "table_vi_online": {
                    "stages": [r.__dict__ for r in table_vi(online.timings)],
                    "latency_after_target": [r.__dict__ for r in latency],
                }
            }
            if online is not None
            else {}
        ),
        "table_viii": t8_rows,
        "mask_scores": None if mask_report is None else mask_scores_json(mask_report),
        "claims": [{"claim": c, "holds": h} for c, h in claims],
        "versions": versions,
        "command": options.command,
        "seconds": seconds,
    }
    write_json(out_dir / "results.json", results)

    tables = {"iii": t3, "iv": t4, "vi": t6, "viii": t8, "online": online_text}
    tables["v"] = table_v_markdown(t5, extras.passive, beta) if options.table_v else ""
    sizes = {"validation": len(validation), "test": len(test), "groups": n_groups}
    text = summary_text(tables, sizes, claims, beta, options.flow)
    if mask_report is not None:
        text += "\n\n" + mask_scores_markdown(mask_report)
    per_seq_md = per_sequence_markdown(offline.evaluations, beta, options)
    header = {
        "dataset": Path(dataset_dir).resolve(),
        "validation": len(validation),
        "test": len(test),
        "ran": sum(r.ran for r in orders.values()),
        "versions": versions,
        "seconds": seconds,
    }
    rel = [p.relative_to(out_dir) for p in summary_figs + extras.panels]
    report_path = out_dir / "report.md"
    with atomic_path(report_path) as tmp:
        tmp.write_text(report_markdown(header, text, per_seq_md, rel, options))
    return EvaluationReport(out_dir, report_path, t3, t4, t6, claims, text, seconds, t5, latency)
