"""The files of an evaluation run: Fig. 4 panels, summary figures, Table VIII, report text.

Assembly for :func:`~cablekit.evaluate.run_evaluation` (paper 000, Sec. V): a
Fig. 4-style panel per sequence (:func:`sequence_panel_file`), the validation
F-beta surface of MCor and the Table IV bars (:func:`summary_figures`), the
Table VIII analogue over the dataset's multi-grasp groups
(:func:`multigrasp_table`), the per-sequence CSV rows and the text of
``report.md`` (:func:`summary_text`, :func:`report_markdown`).
"""

from __future__ import annotations

import datetime
import platform
import subprocess
from pathlib import Path

import numpy as np

from cablekit.evaluate.options import EvaluationOptions
from cablekit.evaluate.scores import ALL_METHODS, METHOD_LABELS


def package_versions() -> dict[str, str]:
    """Versions of cablekit and its main dependencies, and the git commit when known."""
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


def grasp_uv(sequence) -> tuple[float, float] | None:
    """``(u, v)`` pixels of the centre of the sequence's grasped segment, or None."""
    mask = sequence.grasped_segment
    if mask is None or not np.any(mask):
        return None
    rows, cols = np.nonzero(mask)
    return float(cols.mean()), float(rows.mean())


def report_beta(betas: tuple[float, ...]) -> float:
    """The beta whose thresholds the panels, figures, Table VIII and claims use: 0.4 (the
    paper's choice) when searched, otherwise the first of ``betas``."""
    return 0.4 if 0.4 in betas else betas[0]


def sequence_panel_file(dataset, scores, choices, beta: float, fig_dir: Path, split: str) -> Path:
    """Fig. 4-style panel of one sequence with every method's votes at ``beta``'s thresholds,
    written to ``fig_dir/panels/<split>_<sequence>.png``."""
    from cablekit.evaluate.figures import sequence_panel
    from cablekit.evaluate.metrics import confusion, metrics_from_confusion, union_mask
    from cablekit.evaluate.scores import method_masks

    sequence = dataset.read(scores.name)
    target = sequence.target_frame().rgb
    votes, captions = {}, {}
    for method in ALL_METHODS:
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
        grasp_uv(sequence),
    )
    path = fig_dir / "panels" / f"{split}_{scores.name}.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def summary_figures(
    counts, choices, beta: float, table4_dicts, fig_dir: Path, options: EvaluationOptions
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
    for b in options.betas:
        fig = table_iv_bars(
            table4_dicts, b, f"test, union, thresholds of β={b:g} ({options.flow} flow)"
        )
        paths.append(fig_dir / f"test_union_beta{b:g}.png")
        fig.savefig(paths[-1])
    return paths


def multigrasp_table(
    groups: list[list[str]], grasps: dict[str, tuple[np.ndarray, np.ndarray]], beta: float
):
    """Table VIII analogue over the dataset's multi-grasp groups (MCor, ``beta``'s thresholds);
    "1st grasp" rows are scored against the first sequence's annotation, "All grasps" rows
    against the last one's.

    ``grasps`` maps each annotated group member to its MCor masks (A, H, W) bool and its
    ground truth (H, W) bool. Groups with a member that has no annotation (so no
    segmentation) or another image size are skipped. Returns the rows and the number of
    cables scored."""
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


def per_sequence_rows(evaluations: list, order: str | None = None) -> list[dict]:
    """``per_sequence.csv``: confusion counts and metrics of every sequence, method, beta
    and combination; with ``order`` (offline / online), an ``order`` column after ``method``."""
    rows = []
    for e in evaluations:
        for (method, beta, combine), c in e.confusions.items():
            m = e.metrics((method, beta, combine))
            rows.append(
                {
                    "sequence": e.name,
                    "method": method,
                    **({"order": order} if order is not None else {}),
                    "beta": beta,
                    "combine": combine,
                    "tp": c.tp,
                    "fp": c.fp,
                    "fn": c.fn,
                    **{k: v for k, v in m.as_dict().items() if k != "beta"},
                }
            )
    return rows


def per_sequence_markdown(evaluations: list, beta: float, options: EvaluationOptions) -> str:
    """Per test sequence: recall / precision of each method's union at ``beta``'s thresholds."""
    from cablekit.evaluate.report import markdown_table

    methods = [m for m in ALL_METHODS if m in options.evaluated_methods()]
    rows = []
    for e in evaluations:
        line = [e.name]
        for m in methods:
            r = e.metrics((m, beta, "union"))
            line.append(f"{r.recall:.2f} / {r.precision:.2f} / {r.f_beta:.2f}")
        rows.append(line)
    header = ["sequence", *[f"{METHOD_LABELS[m]} R / P / F{beta:g}" for m in methods]]
    return markdown_table(header, rows)


#: The report's line on what ``--online`` adds and what stays offline.
ONLINE_NOTE = (
    "- orders: offline and online (online: each kept frame flowed against its action's first "
    "image as it arrives, mapped into the target frame when the target arrives; "
    "cablekit.interactive.online). Each order is segmented, searched on validation and "
    "evaluated on its own: Tables III and IV give each method in both orders, Table VI the "
    "latency after the target. Table V, Table VIII, the claims, the per-sequence table and the "
    "figures are of the offline order (per_sequence.csv holds both)."
)

#: Fewer validation or test sequences than this, and the claims' verdicts are flagged as
#: anecdotal: one sequence more or less can turn a verdict.
CLAIM_MIN_SEQUENCES = 10


def sample_size_caveat(counts: dict[str, int]) -> str | None:
    """The warning of a verdict on too few sequences (None with enough of both splits)."""
    few = min(counts["validation"], counts["test"])
    if few >= CLAIM_MIN_SEQUENCES:
        return None
    return (
        f"warning: {counts['validation']} validation and {counts['test']} test sequences are "
        f"too few for these verdicts (one sequence can turn them); use {CLAIM_MIN_SEQUENCES} "
        "or more of each"
    )


def summary_text(tables: dict, counts: dict[str, int], claims, beta: float, flow: str) -> str:
    """The printed summary: Tables III, IV, (V,) VI (and VIII) analogues and the paper's claims.

    ``tables`` holds "iii", "iv", "vi", "viii" (rows) and optionally "v" (the Table V
    section's text, :func:`~cablekit.evaluate.passive.table_v_markdown`) and "online" (the
    online order's runtimes, appended to Table VI's section; with it, Tables III and IV hold
    both orders); ``counts`` "validation", "test", "groups" (numbers of sequences and of
    multi-grasp cables)."""
    from cablekit.evaluate.multigrasp import table_viii_markdown
    from cablekit.evaluate.report import (
        table_iii_markdown,
        table_iv_markdown,
        table_vi_markdown,
    )

    t8 = tables["viii"]
    online = tables.get("online") or ""
    orders = ", each method offline and online" if online else ""
    return "\n\n".join(
        [
            f"## Table III analogue (validation, {counts['validation']} sequences, flow {flow}; "
            "paper values in parentheses)\n\n" + table_iii_markdown(tables["iii"]),
            f"## Table IV analogue (test, {counts['test']} sequences{orders})\n\n"
            + table_iv_markdown(tables["iv"]),
            *([tables["v"]] if tables.get("v") else []),
            "## Table VI analogue (runtimes)\n\n"
            + table_vi_markdown(tables["vi"])
            + (f"\n\n{online}" if online else ""),
            *(
                [
                    f"## Table VIII analogue (MCor multi-grasp, {counts['groups']} cables, "
                    f"thresholds of β = {beta:g}; 1st grasp vs its own target, all grasps vs "
                    "the last grasp's target)\n\n" + table_viii_markdown(t8)
                ]
                if t8
                else []
            ),
            f"## Claims of the paper (union, β = {beta:g})\n\n"
            + "\n".join(f"- {c}: {'holds' if h else 'does NOT hold'}" for c, h in claims)
            + (f"\n\n{caveat}" if (caveat := sample_size_caveat(counts)) else ""),
        ]
    )


def report_markdown(
    header: dict, text: str, per_sequence_md: str, figures: list[Path], options
) -> str:
    """``report.md``: run details (``header``: "dataset", "validation", "test", "ran",
    "versions", "seconds"), the summary text, the per-sequence table and the figures
    (paths relative to the report)."""
    versions, seconds = header["versions"], header["seconds"]
    md = [
        "# cablekit evaluation report",
        "",
        f"- command: `{options.command or 'run_evaluation(...)'}`",
        f"- date: {datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- dataset: `{header['dataset']}` ({header['validation']} validation, "
        f"{header['test']} test sequences)",
        f"- flow: `{options.flow}`, depth of Eq. 3: `{options.depth}`, "
        f"arm masks: `{options.arm_masks}`, photometric check: "
        f"`{'off' if options.photometric_max is None else f'{options.photometric_max:g}'}`, "
        f"sequences segmented in this run: {header['ran']}",
        "- versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        "- seconds: " + ", ".join(f"{k} {v:.1f}" for k, v in seconds.items()),
        *([ONLINE_NOTE] if getattr(options, "online", False) else []),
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
        per_sequence_md,
        "",
        "## Figures",
        "",
        *[f"![{p.stem}]({p.as_posix()})" for p in figures],
        "",
    ]
    return "\n".join(md)
