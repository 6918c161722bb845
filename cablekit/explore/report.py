"""The report of an exploration: Tables VII, VIII, Fig. 5 and Fig. 6 analogues (MCor paper, Sec. V-B).

:func:`write_exploration_report` scores an exploration folder with
:mod:`cablekit.evaluate.multigrasp` (proposal categories, Table VII; votes
after 1 and all grasps, Table VIII; the metrics against the number of grasps,
Fig. 5; the cable spline and its endpoints, Fig. 6) and writes
``multigrasp.md``, the CSV files, ``multigrasp.json`` and the pictures.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.explore.names import EXPLORATION_DIR
from cablekit.explore.proposals import check_counts
from cablekit.explore.records import CableExploration, load_exploration
from cablekit.explore.votes import (
    aligned_vote_images,
    load_multigrasp_cable,
    record_sequences,
    target_images,
)
from cablekit.grasp import CableSplineConfig, SegmentPose
from cablekit.grasp.overlay import (
    ENDPOINT_COLOUR,
    GRASP_MARK_COLOUR,
    PROPOSAL_COLOUR,
    SPLINE_COLOUR,
    legend_strip,
    vote_colour,
)
from cablekit.io import atomic_path, read_mask, write_csv, write_image_rgb


@dataclass(frozen=True)
class ReportConfig:
    """How :func:`write_exploration_report` scores and draws an exploration.

    Parameters
    ----------
    beta : float
        F-beta weight (the paper's multi-grasp results: 0.4).
    curve_threshold : int
        Action threshold of the Fig. 5 curve (2).
    min_spline_grasps : int
        Cables with at least this many grasps get the endpoint check (3).
    endpoint_tolerance : float
        A spline end matches a true endpoint within this many metres (converted
        to pixels at the endpoint's depth).
    spline : CableSplineConfig
    register : bool
        Also score the vote images with every earlier grasp's masks registered
        into the latest target image (OpenCV DIS flow between the two target
        images, MEDIUM preset at 2x): the cables, ropes especially, settle a
        pixel or two differently after every grasp, so plain votes of earlier
        grasps land beside the cable of the latest image.
    """

    beta: float = 0.4
    curve_threshold: int = 2
    min_spline_grasps: int = 3
    endpoint_tolerance: float = 0.05
    spline: CableSplineConfig = field(default_factory=CableSplineConfig)
    register: bool = True


def proposal_objects(root: Path, record: CableExploration) -> list:
    """The recorded proposals of a cable as :class:`~cablekit.grasp.GraspProposal` (pixel,
    bbox, segment mask, pose, vote level; the sampler's scores are NaN)."""
    from cablekit.grasp import GraspProposal

    folder = Path(root) / EXPLORATION_DIR / record.name
    out = []
    for p in record.proposals:
        pose = SegmentPose(np.asarray(p.center), np.asarray(p.axis), 0)
        out.append(
            GraspProposal(
                (p.pixel[0], p.pixel[1]),
                tuple(p.bbox),
                read_mask(folder / p.mask_file),
                pose,
                p.vote_level,
                float("nan"),
                float("nan"),
                float("nan"),
            )
        )
    return out


def multigrasp_picture(
    root: Path,
    record: CableExploration,
    cable,
    check,
    first_target: np.ndarray,
    last_target: np.ndarray,
) -> np.ndarray:
    """Fig. 6-like picture: votes after the first grasp | after all grasps, with the
    proposals (yellow, numbered), grasps (white +), the >= 2-vote spline (red) and the
    true endpoints (magenta circles), and below both a legend of these marks.

    ``first_target`` and ``last_target`` are the (H, W, 3) uint8 target images of the
    first and last grasp. Returns (H + legend, 2 W, 3) uint8 RGB.
    """
    import cv2

    from cablekit.grasp import draw_multigrasp

    pixels = np.array([g.pixel for g in record.grasps])
    left = draw_multigrasp(first_target, cable.votes(1), pixels[:1])
    right = draw_multigrasp(
        last_target,
        cable.votes(),
        pixels,
        proposal_objects(root, record),
        None if check is None else check.spline,
    )
    if cable.true_endpoints is not None:
        for u, v in np.asarray(cable.true_endpoints):
            cv2.circle(right, (round(u), round(v)), 7, ENDPOINT_COLOUR, 2)
    label = f"{cable.n_grasps} grasp{'s' if cable.n_grasps != 1 else ''}"
    for img, text in ((left, "1 grasp"), (right, label)):
        cv2.putText(img, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
    pictures = np.hstack([left, right])
    first = vote_colour(first_target, cable.votes(1))
    last = vote_colour(last_target, cable.votes())
    if first == last:
        entries = [("swatch", last, "votes (stronger: more actions)")]
    else:  # each image's votes take the colour that stands out on it
        entries = [("swatch", first, "votes, left"), ("swatch", last, "votes, right")]
    entries += [
        ("cross", GRASP_MARK_COLOUR, "executed grasp"),
        ("outline", PROPOSAL_COLOUR, "grasp proposal, numbered"),
        ("line", SPLINE_COLOUR, "cable spline (>= 2 votes)"),
        ("circle", ENDPOINT_COLOUR, "true cable endpoint"),
    ]
    return np.vstack([pictures, legend_strip(pictures.shape[1], entries)])


def registered_cables(cables: list, targets: list[list[np.ndarray]]) -> list:
    """The cables with every earlier grasp's masks registered into each grasp's target image
    (:func:`~cablekit.explore.votes.aligned_vote_images`, OpenCV DIS, MEDIUM preset at 2x)."""
    from cablekit.flow import make_flow_estimator

    flow = make_flow_estimator("dis", preset="medium", upscale=2.0)
    return [
        replace(c, aligned_votes=aligned_vote_images(t, c.action_masks, flow))
        for c, t in zip(cables, targets, strict=True)
    ]


def unreachable_reasons(records: list[CableExploration]) -> dict[str, int]:
    """How many proposals were unreachable for each reason (the reason's text before " (")."""
    reasons: dict[str, int] = {}
    for r in records:
        for p in r.proposals:
            if not p.reachable:
                key = p.reason.split(" (")[0]
                reasons[key] = reasons.get(key, 0) + 1
    return reasons


def segmentation_method(config: dict) -> str:
    """How an exploration segmented its grasps, from its recorded configuration, e.g.
    ``"mcor_prior (prior model, grown)"``; records written before the method was
    recorded used MCor."""
    method = config.get("method") or "mcor"
    if method != "mcor_prior":
        return method
    seg = config.get("segmentation") or {}
    growing = seg.get("grow_c0_min") is not None or seg.get("grow_occluded") is not None
    grown = ", grown" if growing else ""
    return f"mcor_prior (prior {config.get('prior', 'model')}{grown})"


def exploration_summary(
    records: list[CableExploration], cables: list, tables, registered, checks: dict, extra: dict
) -> dict:
    """``multigrasp.json``: counts, Tables VII and VIII, Fig. 5 (plain and registered votes,
    :class:`~cablekit.evaluate.multigrasp.MultiGraspTables`), the spline check and the
    claims. ``extra`` holds "tolerance_m" and "pictures"."""
    from cablekit.evaluate import multigrasp as mg

    curve = tables.curve
    first_all = {(r.grasps, r.threshold): r.metrics for r in tables.table_viii}
    return {
        "cables": len(cables),
        "hoses": sum(c.kind == "hose" for c in cables),
        "ropes": sum(c.kind == "rope" for c in cables),
        "grasps": sum(c.n_grasps for c in cables),
        "grasps_per_cable": [c.n_grasps for c in cables],
        "stop_reasons": [r.stop_reason for r in records],
        "unreachable_reasons": unreachable_reasons(records),
        "sampler": records[0].config.get("proposal_sampler", "paper"),
        "proposal_checks": check_counts(records),
        "table_vii": {k: asdict(v) for k, v in tables.table_vii.items()},
        "table_viii": mg.table_viii_json_rows(tables.table_viii),
        "fig5": mg.grasp_curve_json_rows(curve),
        "spline": {
            "matched": sum(c.matched for c in checks.values()),
            "matched_at_twice_tolerance": sum(
                bool(c.end_error_px <= 2.0 * c.tolerance_px) for c in checks.values()
            ),
            "tolerance_m": extra["tolerance_m"],
            "checked": len(checks),
            "cables": {n: bool(c.matched) for n, c in checks.items()},
        },
        "table_viii_registered": mg.table_viii_json_rows(registered.table_viii if registered else []),
        "fig5_registered": mg.grasp_curve_json_rows(registered.curve if registered else []),
        "recall_rises": bool(curve[-1].carried.recall > curve[0].carried.recall),
        "precision_holds": bool(curve[-1].carried.precision >= curve[0].carried.precision - 0.05),
        "all_vs_first_f_beta": [
            round(first_all[("first", 1)].f_beta, 4),
            round(first_all[("all", 2)].f_beta, 4),
        ],
        "pictures": extra["pictures"],
        "method": segmentation_method(records[0].config),
        "config": records[0].config,
    }


def exploration_markdown(
    summary: dict, tables, registered, checks: dict, curve_threshold: int
) -> str:
    """``multigrasp.md``: the report section of an exploration (paper values in parentheses)."""
    from cablekit.evaluate import multigrasp as mg
    from cablekit.evaluate import multigrasp_spline as mgs

    config = summary["config"]
    reasons = summary["unreachable_reasons"]
    text = [
        "## Closed-loop multi-grasp exploration (simulation)",
        "",
        f"{summary['cables']} cables ({summary['hoses']} hoses, {summary['ropes']} ropes), "
        f"{summary['grasps']} grasps; segmented with {summary['method']}, "
        f"`{config.get('flow')}` flow at {config.get('width')}x{config.get('height')}. "
        "Paper values (MCor paper, Tables VII, VIII) in parentheses.",
        "",
        "### Grasp proposals (Table VII)",
        "",
        mg.table_vii_markdown(tables.table_vii),
        "",
        "Unreachable proposals by reason: "
        + (", ".join(f"{k}: {v}" for k, v in sorted(reasons.items())) or "none")
        + ".",
        "",
        *_check_lines(summary),
        "### Segmentation from multiple grasps (Table VIII)",
        "",
        mg.table_viii_markdown(tables.table_viii),
        "",
        f"### Mean performance against the number of grasps (Fig. 5, action thr. "
        f"{curve_threshold})",
        "",
        mg.grasp_curve_markdown(tables.curve),
        "",
        "![Fig. 5 analogue](fig5_grasps.png)",
        "",
        f"Recall rises with more grasps: **{'yes' if summary['recall_rises'] else 'no'}**; "
        f"precision holds (within 0.05): **{'yes' if summary['precision_holds'] else 'no'}**.",
        "",
        *(
            [
                "### The same with votes registered into the latest target image",
                "",
                "Every earlier grasp's masks warped into grasp g's target image with OpenCV DIS "
                "flow between the two target images (not in the paper, which adds the votes "
                "as they are).",
                "",
                mg.table_viii_markdown(registered.table_viii),
                "",
                mg.grasp_curve_markdown(registered.curve),
                "",
            ]
            if registered is not None and registered.table_viii
            else []
        ),
        "Table VIII precision counts an empty prediction as 0 (cablekit's rule): a cable "
        "explored with a single grasp has no pixel with 3 or 4 votes, which lowers the "
        "precision of the @ 3 and @ 4 rows.",
        "",
        "### Cable spline and endpoints (Fig. 6)",
        "",
        mgs.spline_markdown(list(checks.values())),
        "",
        "Pictures (left: votes after the first grasp; right: after all grasps, proposals in "
        "yellow, grasps as white +, the spline in red, true endpoints as magenta circles):",
        "",
        *[f"- [{p}]({p})" for p in summary["pictures"]],
        "",
    ]
    return "\n".join(text)


def _check_lines(summary: dict) -> list[str]:
    """The sampler paragraph of ``multigrasp.md``: which sampler, and the checked sampler's
    outcomes (dropped proposals were never tried and are not in Table VII)."""
    if summary["sampler"] != "checked":
        return ["Proposals by Algorithm 1 as published (`--sampler paper`).", ""]
    checks = summary["proposal_checks"]
    counts = ", ".join(f"{k}: {v}" for k, v in checks.items()) or "none"
    return [
        "Proposals checked against the target image's cable prior, instances and colour "
        f"(`--sampler checked`): {counts}. Dropped proposals were never tried and are not "
        "counted above.",
        "",
    ]


def check_report_folder(report_dir: Path) -> None:
    """Raise :class:`~cablekit.errors.InputError` unless ``report_dir`` may receive the report:
    missing, empty, or an earlier report (it holds ``multigrasp.json``)."""
    report_dir = Path(report_dir)
    if report_dir.exists() and not report_dir.is_dir():
        raise InputError(f"--out: {report_dir} exists and is not a folder")
    if report_dir.is_dir() and any(report_dir.iterdir()):
        if not (report_dir / "multigrasp.json").is_file():
            raise InputError(
                f"--out: {report_dir} is not a cablekit exploration report; refusing to "
                "write into it"
            )


def write_exploration_report(
    root: Path, report_dir: Path, config: ReportConfig | None = None
) -> dict:
    """Score an exploration folder and write its report section.

    Writes ``multigrasp.md`` (Tables VII and VIII analogues, the Fig. 5 data,
    the spline endpoint count, with the paper's values), ``table_vii.csv``,
    ``table_viii.csv``, ``fig5_grasps.csv``, ``fig5_grasps.png``,
    ``fig6_<cable>.png`` per cable and ``multigrasp.json`` (the summary); with
    ``config.register`` also ``table_viii_registered.csv`` and
    ``fig5_grasps_registered.csv``. The tables are
    :func:`cablekit.evaluate.multigrasp.multigrasp_tables`.

    Returns
    -------
    dict, the summary also written to ``multigrasp.json``.
    """
    from cablekit.evaluate import multigrasp as mg
    from cablekit.evaluate import multigrasp_spline as mgs

    config = config or ReportConfig()
    root, report_dir = Path(root), Path(report_dir)
    check_report_folder(report_dir)
    records = [r for r in load_exploration(root) if r.grasps]
    if not records:
        raise FormatError(f"{root}: no explored cable with a grasp")
    sequences = [record_sequences(root, r) for r in records]
    cables = [
        load_multigrasp_cable(root, r, config.endpoint_tolerance, seqs[-1].camera)
        for r, seqs in zip(records, sequences, strict=True)
    ]
    targets = [target_images(seqs, config.register) for seqs in sequences]
    report_dir.mkdir(parents=True, exist_ok=True)
    tables = mg.multigrasp_tables(cables, config.beta, config.curve_threshold)
    registered = None
    if config.register:
        registered = mg.multigrasp_tables(
            registered_cables(cables, targets), config.beta, config.curve_threshold
        )
        write_csv(
            report_dir / "table_viii_registered.csv", mg.table_viii_csv_rows(registered.table_viii)
        )
        write_csv(
            report_dir / "fig5_grasps_registered.csv", mg.grasp_curve_csv_rows(registered.curve)
        )
    checks = {c.name: c for c in mgs.spline_checks(cables, config.min_spline_grasps, config.spline)}
    pictures = []
    for record, cable, images in zip(records, cables, targets, strict=True):
        name = f"fig6_{record.name}.png"
        picture = multigrasp_picture(
            root, record, cable, checks.get(record.name), images[0], images[-1]
        )
        write_image_rgb(report_dir / name, picture)
        pictures.append(name)
    fig = mg.grasp_curve_figure(tables.curve, config.curve_threshold)
    with atomic_path(report_dir / "fig5_grasps.png") as tmp:
        fig.savefig(tmp, format="png")
    write_csv(report_dir / "table_vii.csv", mg.table_vii_csv_rows(tables.table_vii))
    write_csv(report_dir / "table_viii.csv", mg.table_viii_csv_rows(tables.table_viii))
    write_csv(report_dir / "fig5_grasps.csv", mg.grasp_curve_csv_rows(tables.curve))
    extra = {"tolerance_m": config.endpoint_tolerance, "pictures": pictures}
    summary = exploration_summary(records, cables, tables, registered, checks, extra)
    text = exploration_markdown(summary, tables, registered, checks, config.curve_threshold)
    with atomic_path(report_dir / "multigrasp.md") as tmp:
        tmp.write_text(text)
    with atomic_path(report_dir / "multigrasp.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    return summary
