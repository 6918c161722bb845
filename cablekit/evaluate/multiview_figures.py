"""Figures of ``cablekit reconstruct``: the 3D shape (Fig. 3), the reprojection over a view
(Fig. 5) and the trajectory / number-of-views study (Fig. 6) of the multi-view paper."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cablekit.camera import Camera
from cablekit.evaluate.figures import new_figure
from cablekit.multiview.pipeline import Reconstruction

#: The paper's Fig. 6: mean reprojection error (px) of the real-robot linear trajectory.
PAPER_FIG6 = {"linear": {2: 4.8, 100: 2.8}}


#: The shortest axis of a 3D plot spans at least this share of the longest (equal scale
#: kept: a flat cable gets room around it, so the short axes' ticks do not pile up).
MIN_AXIS_SHARE = 0.35


def equal_aspect_3d(ax, points: np.ndarray) -> None:
    """One millimetre is as long on every axis of a 3D plot; ticks spaced apart.

    Every axis spans at least :data:`MIN_AXIS_SHARE` of the longest; each gets at most
    4 ticks (2 on an axis under half the longest), integer labels, and its label
    is padded clear of the tick labels.
    """
    from matplotlib.ticker import MaxNLocator

    lo, hi = points.min(axis=0), points.max(axis=0)
    longest = float(np.max(hi - lo)) + 1e-9
    span = np.maximum(hi - lo, MIN_AXIS_SHARE * longest)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span))
    for axis, extent in zip((ax.xaxis, ax.yaxis, ax.zaxis), span, strict=True):
        ticks = 4 if extent >= 0.5 * longest else 2
        axis.set_major_locator(MaxNLocator(ticks, integer=True))
    ax.tick_params(labelsize=7, pad=1)


def plot_shape(path: Path, result: Reconstruction, ground_truth: np.ndarray | None) -> None:
    """Fig. 3: the 3D spline, its XZ and XY projections, the grasp; the ground truth if known."""
    est = result.estimate
    q = est.spline.sample(300) * 1e3
    g = est.grasp
    fig = new_figure(13, 4.6)
    grid = fig.add_gridspec(1, 3, width_ratios=(1.3, 1, 1), wspace=0.3)
    ax = fig.add_subplot(grid[0], projection="3d")
    ax.plot(q[:, 0], q[:, 1], q[:, 2], "-", color="tab:blue", lw=2, label="estimate")
    if ground_truth is not None:
        t = np.asarray(ground_truth) * 1e3
        ax.plot(t[:, 0], t[:, 1], t[:, 2], "k--", lw=1, label="ground truth")
    ax.scatter(*(g.position * 1e3), color="tab:orange", s=30, label="grasp (u = 0.5)")
    ax.quiver(*(g.position * 1e3), *(g.axis * 20), color="tab:orange")
    equal_aspect_3d(ax, q)
    for set_label, name in ((ax.set_xlabel, "x"), (ax.set_ylabel, "y"), (ax.set_zlabel, "z")):
        set_label(f"{name} [mm]", labelpad=6, fontsize=8)
    for k, (a, b, name) in enumerate(((0, 2, "XZ"), (0, 1, "XY"))):
        ax2 = fig.add_subplot(grid[1 + k])
        ax2.plot(q[:, a], q[:, b], "-", color="tab:blue", lw=2)
        if ground_truth is not None:
            ax2.plot(t[:, a], t[:, b], "k--", lw=1)
        ax2.plot(g.position[a] * 1e3, g.position[b] * 1e3, "o", color="tab:orange")
        ax2.set_xlabel("xyz"[a] + " [mm]")
        ax2.set_ylabel("xyz"[b] + " [mm]")
        ax2.set_title(f"{name} projection")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(alpha=0.3)
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=3, fontsize=8,
               frameon=False)  # fmt: skip
    fig.suptitle(f"3D cable shape ({est.correspondence}, {len(result.used_views)} views)")
    fig.subplots_adjust(left=0.02, right=0.98, top=0.86, bottom=0.17)
    fig.savefig(path, dpi=110)


def plot_reprojection(
    path: Path,
    image: np.ndarray,
    camera: Camera,
    result: Reconstruction,
    methods: dict[str, Reconstruction],
    view: int,
) -> None:
    """Fig. 5: the 3D splines projected over one view next to its detected 2D curve."""
    fig = new_figure(8, 6.2)
    ax = fig.subplots()
    ax.imshow(image)
    c = result.models[view].curve.sample(400)
    ax.plot(c[:, 0], c[:, 1], "-", color="lime", lw=3, alpha=0.6, label="detected 2D spline")
    # not red: the cable itself often is
    styles = {"epipolar": "b-", "same_parameter": "c--"}
    for name, res in methods.items():
        uv, _ = camera.project(res.estimate.spline.sample(400))
        ax.plot(uv[:, 0], uv[:, 1], styles.get(name, "m-"), lw=1.2, label=f"3D spline, {name}")
    held = "held-out view" if view in result.held_out_views.tolist() else "view"
    ax.set_title(f"Reprojection over {held} {view}")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_axis_off()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


#: Mean 3D error the study aims below (mm), drawn as a line where the axis reaches it.
TARGET_3D_MM = 0.5


def _fit_y(ax, values: list[float]) -> tuple[float, float]:
    """Y limits from 0 to 15 % above the largest of ``values`` (the data studied)."""
    top = max([v for v in values if np.isfinite(v)] + [1e-6])
    ax.set_ylim(0.0, 1.15 * top)
    return ax.get_ylim()


def _paper_marks(ax, ref: dict[int, float], counts: list[int]) -> None:
    """The paper's points: a star where one lies inside the axes, a triangle on the top
    edge (with its value) for one above them; every value, also those beyond the view
    counts studied, in the panel's title."""
    hi = ax.get_ylim()[1]
    for n, value in ref.items():
        if not counts[0] <= n <= counts[-1]:
            continue
        if value <= hi:
            ax.plot([n], [value], "k*", ms=10, label="paper, linear (real robot)")
            continue
        ax.plot([n], [hi], "k^", ms=7, clip_on=False, label="paper: above the axis")
        ax.annotate(
            f"paper: {value:g} px",
            (n, hi),
            xytext=(7, -10),
            textcoords="offset points",
            fontsize=7,
        )
    note = ", ".join(f"{v:g} px at {n} views" for n, v in sorted(ref.items()))
    ax.set_title(f"paper, linear trajectory (real robot): {note}", fontsize=8)


def _target_line(ax, target: float) -> None:
    """The 3D target as a dotted line where the axis reaches it, else a title saying so."""
    if target <= ax.get_ylim()[1]:
        ax.axhline(target, color="gray", lw=0.8, ls=":", label=f"target {target:g} mm")
        ax.set_title(f"target: below {target:g} mm (dotted)", fontsize=8)
    else:
        ax.set_title(f"every row below the {target:g} mm target (above the axis)", fontsize=8)


def study_figure(rows: list[dict]):
    """Fig. 6: reprojection and 3D error against the number of views, per trajectory and method.

    The axes fit the rows studied: x runs from the fewest to the most views studied
    (log scale, a tick at each count), y from 0 to just above the largest error. The
    paper's real-robot values (:data:`PAPER_FIG6`) are annotated where they fall
    outside: an arrow at the top edge, and a note of every value.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = new_figure(12, 4.8)
    axes = fig.subplots(1, 2)
    colors = {"linear": "tab:blue", "circular": "tab:orange"}
    marks = {"epipolar": "o-", "same_parameter": "s--"}
    counts = sorted({int(r["views"]) for r in rows})
    keys = ("reproj_mean_px", "mean_3d_mm")
    for traj in sorted({r["trajectory"] for r in rows}):
        for method in sorted({r["correspondence"] for r in rows}):
            sel = [r for r in rows if r["trajectory"] == traj and r["correspondence"] == method]
            for ax, key in zip(axes, keys, strict=True):
                ax.plot(
                    [r["views"] for r in sel],
                    [r[key] for r in sel],
                    marks.get(method, "^-"),
                    color=colors.get(traj),
                    label=f"{traj}, {method}",
                    clip_on=False,
                )
    for ax, key in zip(axes, keys, strict=True):
        _fit_y(ax, [float(r[key]) for r in rows])
        ax.set_xscale("log")
        if len(counts) > 1:
            ax.set_xlim(counts[0], counts[-1])  # the views studied, no more
        else:
            ax.set_xlim(counts[0] / 1.5, counts[0] * 1.5)
        ax.set_xticks(counts, [str(c) for c in counts])
        ax.minorticks_off()
        ax.set_xlabel("number of views n_p")
        ax.grid(alpha=0.3)
    _paper_marks(axes[0], PAPER_FIG6["linear"], counts)
    _target_line(axes[1], TARGET_3D_MM)
    axes[0].set_ylabel("mean reprojection error [px]")
    axes[1].set_ylabel("mean 3D error [mm]")
    handles, labels = axes[0].get_legend_handles_labels()
    extra = [(h, lab) for h, lab in zip(*axes[1].get_legend_handles_labels(), strict=True)
             if lab not in labels]  # fmt: skip
    handles += [h for h, _ in extra]
    labels += [lab for _, lab in extra]
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 6), fontsize=8,
               frameon=False)  # fmt: skip
    fig.suptitle("Effect of trajectory and number of views (simulated racks, 640x480)")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_study(path: Path, rows: list[dict]) -> None:
    """Write :func:`study_figure` of ``rows`` to ``path`` (PNG)."""
    study_figure(rows).savefig(path, dpi=110)
