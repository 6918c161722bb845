"""Text of the evaluation report: Markdown tables (Tables III, IV, VI analogues) and CSV rows.

Pure functions from the protocol's results to strings and row dicts; the
``cablekit evaluate`` command writes them to ``report.md``, ``*.csv`` and
``results.json``. Rows with an ``order`` (``cablekit evaluate --online``) get an
order column in the Markdown tables and an ``order`` column in the CSV files.
"""

from __future__ import annotations

from cablekit.evaluate.protocol import (
    OFFLINE,
    PAPER_TABLE_III,
    LatencyRow,
    StageRuntime,
    TableIVRow,
)
from cablekit.evaluate.scores import METHOD_LABELS, METHODS


def _fmt(value: float | None, digits: int = 4) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    """A GitHub-flavoured Markdown table."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def table_iii_markdown(rows: list[dict]) -> str:
    """Table III analogue: chosen thresholds per beta, with the paper's values in parentheses
    (and, for rows of both orders, the order after β)."""
    header = [
        *_beta_header(rows),
        "τ_s (MSeg)",
        "c0_min (MCor)",
        "R²_min (MCor)",
        "std_min (ablation, m)",
        "val. F_β MSeg / abl. / MCor",
    ]
    out = []
    for r in rows:
        paper = r.get("paper") or {}

        def cell(key: str, row: dict = r, paper: dict = paper) -> str:
            if key not in row:
                return "–"
            ref = f" ({paper[key]:.2f})" if key in paper else ""
            return f"{row[key]:.3f}{ref}"

        std = f"{r['std_min']:.5f}" if "std_min" in r else "–"
        val = " / ".join(_fmt(r.get(f"{m}_validation_f_beta"), 3) for m in METHODS)
        out.append([*_beta_cells(r), cell("tau_s"), cell("c0_min"), cell("r2_min"), std, val])
    table = markdown_table(header, out)
    prior = prior_table_iii_markdown(rows)
    return table if not prior else f"{table}\n\nWith the cable prior:\n\n{prior}"


def prior_table_iii_markdown(rows: list[dict]) -> str:
    """The prior methods' chosen thresholds per beta ("" when none was searched)."""
    keys = [
        ("mseg_prior_tau_s", "τ_s (MSeg + prior)"),
        ("mseg_prior_prior_min", "P_min (MSeg + prior)"),
        ("mcor_prior_c0_min", "c0_min (MCor + prior)"),
        ("mcor_prior_r2_min", "R²_min (MCor + prior)"),
        ("mcor_prior_prior_min", "P_min (MCor + prior)"),
        ("mcor_prior_grow_c0_min", "grow c0 (MCor + prior)"),
        ("mcor_prior_grow_r2_min", "grow R² (MCor + prior)"),
        ("mcor_prior_grow_crossing", "grow crossing (MCor + prior)"),
        ("mcor_prior_grow_occluded", "grow occluded P_min (MCor + prior)"),
        ("mcor_prior_grow_colour", "grow colour ΔE (MCor + prior)"),
        ("mcor_prior_grow_colour_share", "grow colour share (MCor + prior)"),
    ]
    if not any(k in r for r in rows for k, _ in keys):
        return ""
    header = [*_beta_header(rows), *[label for _, label in keys], "val. F_β MSeg+P / MCor+P"]
    out = []
    for r in rows:
        val = " / ".join(
            _fmt(r.get(f"{m}_validation_f_beta"), 3) for m in ("mseg_prior", "mcor_prior")
        )
        out.append([*_beta_cells(r), *[_fmt(r.get(k), 3) for k, _ in keys], val])
    return markdown_table(header, out)


def _beta_header(rows: list[dict]) -> list[str]:
    """The first columns of a Table III row: β, and the order when the rows have one."""
    return ["β", "order"] if any("order" in r for r in rows) else ["β"]


def _beta_cells(row: dict) -> list[str]:
    return [f"{row['beta']:g}", *([row["order"]] if "order" in row else [])]


def table_iv_markdown(rows: list[TableIVRow], with_paper: bool = True) -> str:
    """Table IV analogue: mean test metrics; with the paper's row beside each when it has one."""
    header = ["Method", "β", "Recall", "Precision", "F_β", "IoU", "empty"]
    if with_paper:
        header += ["paper R / P / F_β / IoU"]
    out = []
    for r in rows:
        m = r.metrics
        line = [
            r.label,
            f"{r.beta:g}",
            _fmt(m.recall),
            _fmt(m.precision),
            _fmt(m.f_beta),
            _fmt(m.iou),
            f"{r.n_empty}/{r.n_sequences}",
        ]
        if with_paper:
            paper = r.paper
            line.append("–" if paper is None else " / ".join(f"{v:.3f}" for v in paper))
        out.append(line)
    return markdown_table(header, out)


def table_vi_markdown(rows: list[StageRuntime]) -> str:
    """Table VI analogue: mean seconds per processed image of each stage."""
    return markdown_table(
        ["Stage", "seconds per image", "total seconds", "images"],
        [
            [r.stage, f"{r.seconds_per_image:.4f}", f"{r.total_seconds:.1f}", str(r.images)]
            for r in rows
        ],
    )


def latency_markdown(rows: list[LatencyRow]) -> str:
    """Seconds per sequence after the target image arrives, offline and online."""
    return markdown_table(
        ["Order", "Step after the target image", "mean s per sequence", "max s", "sequences"],
        [
            [r.order, r.step, f"{r.mean_seconds:.3f}", f"{r.max_seconds:.3f}", str(r.sequences)]
            for r in rows
        ],
    )


def table_iv_csv_rows(rows: list[TableIVRow], flow: str, order: bool = False) -> list[dict]:
    """Flat rows (one per Table IV line) for a CSV file; with ``order``, an ``order`` column
    (offline / online) after ``method``."""
    out = []
    for r in rows:
        paper = r.paper
        out.append(
            {
                "flow": flow,
                "method": r.method,
                **({"order": r.order} if order else {}),
                "label": METHOD_LABELS.get(r.method, r.method),
                "combine": r.combine,
                "beta": r.beta,
                "recall": r.metrics.recall,
                "precision": r.metrics.precision,
                "f_beta": r.metrics.f_beta,
                "iou": r.metrics.iou,
                "n_sequences": r.n_sequences,
                "n_empty_predictions": r.n_empty,
                "paper_recall": None if paper is None else paper[0],
                "paper_precision": None if paper is None else paper[1],
                "paper_f_beta": None if paper is None else paper[2],
                "paper_iou": None if paper is None else paper[3],
            }
        )
    return out


def table_iii_csv_rows(rows: list[dict], flow: str) -> list[dict]:
    """Flat rows (one per beta, and per order when the rows have one) for a CSV file."""
    out = []
    for r in rows:
        paper = PAPER_TABLE_III.get(r["beta"], {}) if r.get("order", OFFLINE) == OFFLINE else {}
        flat = {"flow": flow, **{k: v for k, v in r.items() if k != "paper"}}
        flat.update({f"paper_{k}": v for k, v in paper.items()})
        out.append(flat)
    return out


def qualitative_claims(rows: list[TableIVRow], beta: float = 0.4) -> list[tuple[str, bool | None]]:
    """The paper's qualitative claims (Sec. V-A) checked on the union rows at ``beta``."""
    by = {r.method: r.metrics for r in rows if r.beta == beta and r.combine == "union"}
    if not {"mseg", "mcor"} <= by.keys():
        return []
    claims: list[tuple[str, bool | None]] = [
        ("MCor more precise than MSeg", by["mcor"].precision > by["mseg"].precision),
        ("MSeg higher recall than MCor", by["mseg"].recall > by["mcor"].recall),
        (f"MCor higher F_{beta:g} than MSeg", by["mcor"].f_beta > by["mseg"].f_beta),
    ]
    if "flowstd" in by:
        claims.append(
            ("ablation less precise than MCor", by["flowstd"].precision < by["mcor"].precision)
        )
        claims.append(
            (f"ablation lower F_{beta:g} than MCor", by["flowstd"].f_beta < by["mcor"].f_beta)
        )
    return claims
