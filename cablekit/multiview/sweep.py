"""Initial 3D curve by a depth sweep along the reference view's rays, solved by dynamic programming.

Matching points one by one along epipolar lines is ambiguous where the cable's
image runs along them (the failure mode of a baseline along the cable): the
line crosses the curve at a grazing angle, or several times. Here each sample
of the reference curve is moved along its ray over a set of depths; at every
depth the candidate point is projected into all other views and scored by the
truncated squared distance to their 2D centre lines. A view contributes in
proportion to how well it fixes depth there: ``|grad d . e|``, the sine of
the angle between the view's curve and the epipolar direction ``e`` (the image
of the ray), times a factor for the triangulation angle. Depths are then
chosen jointly for all samples by dynamic programming with a penalty on depth
slope between neighbouring samples, so degenerate stretches, whose costs are
flat, take their depth from the rest of the curve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.multiview.distance import DistanceMap, DistanceStack
from cablekit.multiview.projection import PinholeViews


@dataclass(frozen=True)
class SweepConfig:
    """Settings of :func:`depth_sweep`.

    Attributes
    ----------
    n_depths : int
        Depth candidates per sample (log-spaced over the depth range).
    truncate_px : float
        Distances are truncated here (pixels): a view that does not see the
        candidate costs at most ``truncate_px ** 2``.
    slope_weight : float
        Cost (pixels squared) of a depth slope of 1 between neighbouring samples.
    unobserved_cost : float
        Fraction of ``truncate_px ** 2`` charged where a candidate leaves a view.
    min_angle_deg : float
        Views whose ray makes less than this angle with the reference ray are
        down-weighted proportionally.
    """

    n_depths: int = 160
    truncate_px: float = 6.0
    slope_weight: float = 2.0
    unobserved_cost: float = 0.25
    min_angle_deg: float = 5.0


def sweep_costs(
    views: PinholeViews,
    maps: list[DistanceMap],
    origins: np.ndarray,
    rays: np.ndarray,
    depths: np.ndarray,
    config: SweepConfig,
) -> np.ndarray:
    """Weighted mean truncated cost of every candidate, ``(n_s, n_d)``.

    Parameters
    ----------
    views : PinholeViews
        The views other than the reference.
    maps : list of DistanceMap, one per view.
    origins : (3,) float array
        Reference camera centre.
    rays : (n_s, 3) float array
        Reference rays scaled to unit depth (``X = origin + z * ray``).
    depths : (n_d,) float array
    config : SweepConfig
    """
    n_s, n_d = len(rays), len(depths)
    X = origins + rays[:, None, :] * depths[None, :, None]
    uv, jac, z = views.project(X.reshape(-1, 3))
    tau2 = config.truncate_px**2
    min_sin = np.sin(np.deg2rad(config.min_angle_deg))
    total = np.zeros(n_s * n_d)
    weight = np.zeros(n_s * n_d)
    ray_dirs = np.repeat(rays / np.linalg.norm(rays, axis=1, keepdims=True), n_d, axis=0)
    dist, grads, observed = DistanceStack.from_maps(maps).sample(uv)
    observed &= z > 0
    for i in range(len(maps)):
        d, grad, obs = dist[i], grads[i], observed[i]
        e = np.matmul(jac[i], ray_dirs[:, :, None])[:, :, 0]
        e /= np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-12)
        gnorm = np.maximum(np.linalg.norm(grad, axis=1), 1e-12)
        w_epi = np.abs((grad * e).sum(axis=1)) / gnorm
        centre = views.t[i]
        to_pt = X.reshape(-1, 3) - centre
        cosang = np.abs((to_pt * ray_dirs).sum(1)) / np.maximum(
            np.linalg.norm(to_pt, axis=1), 1e-12
        )
        sin_tri = np.sqrt(np.maximum(0.0, 1.0 - cosang**2))
        w = np.clip(w_epi, 0.05, 1.0) * np.clip(sin_tri / min_sin, 0.0, 1.0)
        c = np.where(obs, np.minimum(d * d, tau2), config.unobserved_cost * tau2)
        w = np.where(obs, w, np.clip(sin_tri / min_sin, 0.0, 1.0) * 0.5)
        total += w * c
        weight += w
    with np.errstate(invalid="ignore", divide="ignore"):
        cost = np.where(weight > 0, total / weight, tau2)
    return cost.reshape(n_s, n_d)


def dynamic_programming_depths(
    cost: np.ndarray, depths: np.ndarray, spacing: np.ndarray, slope_weight: float
) -> np.ndarray:
    """Depth index per sample minimising ``sum cost + w sum ((z_j - z_{j-1}) / s_j)^2``, ``(n_s,)``.

    Parameters
    ----------
    cost : (n_s, n_d) float array
    depths : (n_d,) float array, metres.
    spacing : (n_s - 1,) float array
        3D distance between neighbouring samples at unit depth (scaled by depth inside).
    slope_weight : float
    """
    n_s, n_d = cost.shape
    acc = cost[0].copy()
    back = np.zeros((n_s, n_d), dtype=np.int64)
    dz = depths[:, None] - depths[None, :]
    for j in range(1, n_s):
        step = np.maximum(spacing[j - 1] * depths, 1e-9)[:, None]
        trans = acc[None, :] + slope_weight * (dz / step) ** 2
        back[j] = trans.argmin(axis=1)
        acc = cost[j] + trans[np.arange(n_d), back[j]]
    path = np.empty(n_s, dtype=np.int64)
    path[-1] = int(acc.argmin())
    for j in range(n_s - 1, 0, -1):
        path[j - 1] = back[j, path[j]]
    return path


def depth_sweep(
    reference: PinholeViews,
    reference_px: np.ndarray,
    others: PinholeViews,
    maps: list[DistanceMap],
    depth_range: tuple[float, float],
    config: SweepConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """3D points along the reference samples' rays at the jointly best depths.

    Parameters
    ----------
    reference : PinholeViews
        The reference view alone.
    reference_px : (n_s, 2) float array
        Ordered samples of the reference curve, undistorted pixels.
    others : PinholeViews
        The other views; ``maps`` holds their distance maps.
    maps : list of DistanceMap
    depth_range : (near, far)
        Depth interval searched, metres.
    config : SweepConfig, optional

    Returns
    -------
    points : (n_s, 3) float array, metres.
    cost : (n_s,) float array
        The chosen candidates' cost, pixels squared.
    """
    cfg = config or SweepConfig()
    K = reference.K[0]
    px = np.asarray(reference_px, dtype=np.float64)
    y = (px[:, 1] - K[1, 2]) / K[1, 1]
    x = (px[:, 0] - K[0, 2] - K[0, 1] * y) / K[0, 0]
    rays_cam = np.column_stack([x, y, np.ones(len(px))])
    rays = rays_cam @ reference.R[0].T
    near, far = depth_range
    depths = np.geomspace(max(near, 1e-3), max(far, near * 1.01), cfg.n_depths)
    cost = sweep_costs(others, maps, reference.t[0], rays, depths, cfg)
    spacing = np.linalg.norm(np.diff(rays_cam, axis=0), axis=1)
    path = dynamic_programming_depths(cost, depths, spacing, cfg.slope_weight)
    points = reference.t[0] + rays * depths[path][:, None]
    return points, cost[np.arange(len(px)), path]
