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


def equal_aspect_3d(ax, points: np.ndarray) -> None:
    """One millimetre is as long on every axis of a 3D plot; at most 4 ticks per axis."""
    from matplotlib.ticker import MaxNLocator

    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.maximum(hi - lo, 0.05 * float(np.max(hi - lo)) + 1e-9)
    mid = 0.5 * (lo + hi)
    ax.set_xlim(mid[0] - span[0] / 2, mid[0] + span[0] / 2)
    ax.set_ylim(mid[1] - span[1] / 2, mid[1] + span[1] / 2)
    ax.set_zlim(mid[2] - span[2] / 2, mid[2] + span[2] / 2)
    ax.set_box_aspect(tuple(span))
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))


def plot_shape(path: Path, result: Reconstruction, ground_truth: np.ndarray | None) -> None:
    """Fig. 3: the 3D spline, its XZ and XY projections, the grasp; the ground truth if known."""
    est = result.estimate
    q = est.spline.sample(300) * 1e3
    g = est.grasp
    fig = new_figure(13, 4.2)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    ax.plot(q[:, 0], q[:, 1], q[:, 2], "-", color="tab:blue", lw=2, label="estimate")
    if ground_truth is not None:
        t = np.asarray(ground_truth) * 1e3
        ax.plot(t[:, 0], t[:, 1], t[:, 2], "k--", lw=1, label="ground truth")
    ax.scatter(*(g.position * 1e3), color="tab:orange", s=30, label="grasp (u = 0.5)")
    ax.quiver(*(g.position * 1e3), *(g.axis * 20), color="tab:orange")
    equal_aspect_3d(ax, q)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]", labelpad=10)
    ax.set_zlabel("z [mm]")
    ax.legend(loc="upper left", fontsize=8)
    for k, (a, b, name) in enumerate(((0, 2, "XZ"), (0, 1, "XY"))):
        ax2 = fig.add_subplot(1, 3, 2 + k)
        ax2.plot(q[:, a], q[:, b], "-", color="tab:blue", lw=2)
        if ground_truth is not None:
            ax2.plot(t[:, a], t[:, b], "k--", lw=1)
        ax2.plot(g.position[a] * 1e3, g.position[b] * 1e3, "o", color="tab:orange")
        ax2.set_xlabel("xyz"[a] + " [mm]")
        ax2.set_ylabel("xyz"[b] + " [mm]")
        ax2.set_title(f"{name} projection")
        ax2.set_aspect("equal", adjustable="datalim")
        ax2.grid(alpha=0.3)
    fig.suptitle(f"3D cable shape ({est.correspondence}, {len(result.used_views)} views)")
    fig.tight_layout()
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


def plot_study(path: Path, rows: list[dict]) -> None:
    """Fig. 6: reprojection and 3D error against the number of views, per trajectory and method."""
    fig = new_figure(12, 4.5)
    axes = fig.subplots(1, 2)
    colors = {"linear": "tab:blue", "circular": "tab:orange"}
    marks = {"epipolar": "o-", "same_parameter": "s--"}
    for traj in sorted({r["trajectory"] for r in rows}):
        for method in sorted({r["correspondence"] for r in rows}):
            sel = [r for r in rows if r["trajectory"] == traj and r["correspondence"] == method]
            n = [r["views"] for r in sel]
            for ax, key in zip(axes, ("reproj_mean_px", "mean_3d_mm"), strict=True):
                ax.plot(
                    n,
                    [r[key] for r in sel],
                    marks[method],
                    color=colors.get(traj),
                    label=f"{traj}, {method}",
                )
    ref = PAPER_FIG6["linear"]
    axes[0].plot(list(ref), list(ref.values()), "k*", ms=10, label="paper, linear (real robot)")
    axes[0].set_ylabel("mean reprojection error [px]")
    axes[1].set_ylabel("mean 3D error [mm]")
    axes[1].axhline(0.5, color="gray", lw=0.8, ls=":", label="target 0.5 mm")
    counts = sorted({r["views"] for r in rows} | set(ref))
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xticks(counts, [str(c) for c in counts])
        ax.minorticks_off()
        ax.set_xlabel("number of views n_p")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.suptitle("Effect of trajectory and number of views (simulated racks, 640x480)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
