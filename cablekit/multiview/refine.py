"""Joint refinement of the 3D spline's control points against every view.

Minimised over the control points ``P`` of the clamped cubic B-spline
``q(u) = sum_b B_b(u) P_b`` with :func:`scipy.optimize.least_squares` (robust
``soft_l1`` loss) and its analytic Jacobian, ``dr/dP_b = B_b(u) grad d^T dpi/dX``
(basis x distance gradient x projection Jacobian). Residual blocks:

* **data**: signed distance of the projected curve ``pi_i(q(u_k))`` to view
  ``i``'s 2D centre line (:class:`~cablekit.multiview.distance.DistanceMap`),
  per sample in the image; each view weighted by ``1 / sqrt(n_k)`` so every
  view counts the same however much of the cable it sees;
* **coverage**: from points of each view's 2D curve to the nearest point of the
  projected curve (the parameter of that point is held fixed in the
  derivative, which is exact at the minimum): the projected curve must reach
  the whole observed cable, ends included;
* **ends**: the projected ends ``pi_i(q(0))``, ``pi_i(q(1))`` on the view's
  2D ends, where those are the cable's ends: not at the image border and
  reaching as far along the cable as any view's. A view cut short (occlusion,
  crop) keeps no end term, and its data term stops at the cut;
* **regulariser**: second differences of the control points (bending, and an
  even spread of the parameter along the cable), in pixels at the cable's depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from cablekit.detect.spline import BSplineCurve, basis_matrix, clamped_uniform_knots, fit_bspline
from cablekit.multiview.distance import DistanceMap, DistanceStack
from cablekit.multiview.projection import PinholeViews


@dataclass(frozen=True)
class RefineConfig:
    """Settings of :func:`refine_spline`.

    Attributes
    ----------
    n_control : int
        Control points of the refined spline (at least the initial spline's).
    n_eval : int
        Curve samples of the data term.
    n_coverage : int
        Points per view's 2D curve of the coverage term.
    loss_scale_px : float
        Scale of the robust loss (pixels): residuals beyond it count linearly.
    coverage_weight, end_weight : float
        Weights of the coverage and end terms relative to the data term.
    bending_weight : float
        Weight of the control-point second differences (in pixels).
    border_px : float
        A 2D end within this distance of the image border is a cut, not a tip.
    max_nfev : int
        Evaluation budget of each least-squares solve.
    tolerance : float
        ``ftol`` and ``xtol`` of each solve (relative change of cost / step).
    tr_solver : str
        Trust-region solver of :func:`scipy.optimize.least_squares`: ``"lsmr"``
        (iterative; measured faster here) or ``"exact"`` (dense SVD).
    """

    n_control: int = 14
    n_eval: int = 60
    n_coverage: int = 40
    loss_scale_px: float = 1.5
    coverage_weight: float = 0.5
    end_weight: float = 1.0
    bending_weight: float = 0.05
    border_px: float = 3.0
    max_nfev: int = 60
    tolerance: float = 1e-4
    tr_solver: str = "lsmr"


@dataclass(frozen=True)
class ViewData:
    """What the refinement uses of one view: its distance map, 2D curve and tips.

    Attributes
    ----------
    dmap : DistanceMap
    curve_px : (M, 2) float array
        Ordered dense 2D curve, undistorted pixels, oriented like the other views.
    tips : (2,) bool array
        Whether the curve's start / end is a cable tip (not at the image border).
    weight : float
        Weight of the view (0 leaves it out).
    known : (M,) bool array or None
        Points of ``curve_px`` that were seen (not interpolated across a gap);
        None = all. The coverage term skips the others.
    """

    dmap: DistanceMap
    curve_px: np.ndarray
    tips: np.ndarray
    weight: float = 1.0
    known: np.ndarray | None = None


def curve_tips(curve_px: np.ndarray, size: tuple[int, int], border_px: float) -> np.ndarray:
    """Whether each end of a 2D curve lies inside the image (farther than ``border_px``), (2,)."""
    w, h = size
    ends = np.asarray(curve_px)[[0, -1]]
    return (
        (ends[:, 0] > border_px - 0.5)
        & (ends[:, 0] < w - 0.5 - border_px)
        & (ends[:, 1] > border_px - 0.5)
        & (ends[:, 1] < h - 0.5 - border_px)
    )


class _Problem:
    """Residuals and Jacobian of the refinement for fixed views and basis."""

    def __init__(
        self,
        views: PinholeViews,
        data: list[ViewData],
        knots: np.ndarray,
        scale_px_per_m: float,
        cfg: RefineConfig,
    ) -> None:
        self.views, self.data, self.cfg = views, data, cfg
        self.knots = knots
        self.n_c = len(knots) - 4
        self.u = np.linspace(0.0, 1.0, cfg.n_eval)
        self.B = basis_matrix(self.u, knots)
        self.u_dense = np.linspace(0.0, 1.0, 2 * cfg.n_eval)
        self.B_dense = basis_matrix(self.u_dense, knots)
        self.B_ends = basis_matrix(np.array([0.0, 1.0]), knots)
        cov_idx = [
            np.linspace(0, len(d.curve_px) - 1, cfg.n_coverage).round().astype(int) for d in data
        ]
        self.cov_pts = np.stack([d.curve_px[i] for d, i in zip(data, cov_idx, strict=True)])
        self.cov_known = np.stack(
            [
                np.ones(len(i)) if d.known is None else d.known[i].astype(np.float64)
                for d, i in zip(data, cov_idx, strict=True)
            ]
        )
        self.tips = np.stack([d.tips for d in data]).astype(np.float64)
        # parameter range each view shows (set by :meth:`set_extents`): beyond a
        # view's cut end its data term is off
        self.u_range = np.tile([0.0, 1.0], (len(data), 1))
        self.tip_px = np.stack([d.curve_px[[0, -1]] for d in data])
        self.stack = DistanceStack.from_maps([d.dmap for d in data])
        self._x: np.ndarray | None = None
        self._res = np.zeros(0)
        self._jac: np.ndarray | None = None
        self.w = np.array([d.weight for d in data])
        self.reg = cfg.bending_weight * scale_px_per_m
        D = np.zeros((self.n_c - 2, self.n_c))
        for k in range(self.n_c - 2):
            D[k, k : k + 3] = [1.0, -2.0, 1.0]
        self.D = D
        self.reg_jac = self.reg * np.kron(D, np.eye(3))

    def _evaluate(
        self, P: np.ndarray, with_jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """All residuals and (optionally) their Jacobian at control points ``P``.

        Returns ``(m,)`` residuals and the ``(m, 3 n_c)`` Jacobian (None when
        ``with_jacobian`` is False).
        """
        parts = [
            self._data_term(P, with_jacobian),
            self._coverage_term(P, with_jacobian),
            self._end_term(P, with_jacobian),
            (self.reg * (self.D @ P).ravel(), self.reg_jac),
        ]
        res = np.concatenate([r for r, _ in parts])
        if not with_jacobian:
            return res, None
        return res, np.vstack([j for _, j in parts])

    def _data_term(self, P: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of the projected samples to each view's 2D centre line."""
        uv, J, z = self.views.project(self.B @ P, with_jacobian)
        dist, grad, obs = self.stack.sample(uv)
        obs &= z > 0
        obs &= self.in_range
        wi = self.w / np.sqrt(np.maximum(obs.sum(axis=1), 1)) * np.sqrt(self.cfg.n_eval)
        wo = obs * wi[:, None]
        res = (dist * wo).ravel()
        if not with_jacobian:
            return res, None
        g = np.einsum("vsa,vsad->vsd", grad, np.nan_to_num(J)) * wo[..., None]
        return res, (self.B[None, :, :, None] * g[:, :, None, :]).reshape(-1, 3 * self.n_c)

    def _coverage_term(
        self, P: np.ndarray, with_jacobian: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """From points of each view's 2D curve to the nearest point of the projected curve."""
        cfg = self.cfg
        uvd, Jd, _ = self.views.project(self.B_dense @ P, with_jacobian)
        proj = np.nan_to_num(uvd, nan=1e6)
        c = self.cov_pts  # (n_v, m, 2)
        # nearest projected point: argmin of |p|^2 - 2 c . p (the |c|^2 term is constant)
        score = (proj * proj).sum(-1)[:, None, :] - 2.0 * np.matmul(c, proj.transpose(0, 2, 1))
        near = score.argmin(axis=2)  # (n_v, m)
        rows = np.arange(len(c))[:, None]
        # point-to-line along the projected curve's normal; the full offset past its ends
        n_d = proj.shape[1]
        tang = proj[rows, np.minimum(near + 1, n_d - 1)] - proj[rows, np.maximum(near - 1, 0)]
        tang /= np.maximum(np.linalg.norm(tang, axis=2, keepdims=True), 1e-12)
        normal = np.stack([-tang[..., 1], tang[..., 0]], axis=-1)
        proj_op = normal[..., :, None] * normal[..., None, :]  # (n_v, m, 2, 2)
        at_end = (near == 0) | (near == n_d - 1)
        proj_op[at_end] = np.eye(2)
        wc = cfg.coverage_weight * np.sqrt(cfg.n_eval / cfg.n_coverage) * self.w[:, None, None]
        wc = wc * self.cov_known[..., None]
        res = (np.einsum("vmab,vmb->vma", proj_op, proj[rows, near] - c) * wc).ravel()
        if not with_jacobian:
            return res, None
        Jn = np.einsum("vmab,vmbd->vmad", proj_op, np.nan_to_num(Jd[rows, near]))
        Jn = Jn * wc[..., None]  # (n_v, m, 2, 3)
        Bn = self.B_dense[near]  # (n_v, m, n_c)
        return res, (Bn[:, :, None, :, None] * Jn[:, :, :, None, :]).reshape(-1, 3 * self.n_c)

    def _end_term(self, P: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Projected ends on the observed tips."""
        uve, Je, _ = self.views.project(self.B_ends @ P, with_jacobian)
        we = (self.cfg.end_weight * self.w[:, None] * self.tips)[..., None]  # (n_v, 2, 1)
        res = (np.nan_to_num(uve - self.tip_px) * we).ravel()
        if not with_jacobian:
            return res, None
        Jb = (
            self.B_ends[None, :, None, :, None]
            * (np.nan_to_num(Je) * we[..., None])[:, :, :, None, :]
        )
        return res, Jb.reshape(-1, 3 * self.n_c)

    def set_extents(self, P: np.ndarray, slack: float = 0.03) -> None:
        """Find which 2D ends are the cable's ends and which are cuts (occlusion, crop).

        Each view's 2D ends are located on the projection of the curve ``P``
        (parameters ``u_lo``, ``u_hi``); the views reaching the farthest (within
        ``slack``) show the cable's ends; the others are cut short: their end
        term is dropped and their data term stops at the cut.
        """
        uvd, _, _ = self.views.project(self.B_dense @ P, False)
        proj = np.nan_to_num(uvd, nan=1e6)
        ends = np.stack([d.curve_px[[0, -1]] for d in self.data])  # (n_v, 2, 2)
        near = ((ends[:, :, None, :] - proj[:, None]) ** 2).sum(-1).argmin(axis=2)
        u_end = self.u_dense[near]  # (n_v, 2)
        lo, hi = u_end.min(axis=1), u_end.max(axis=1)
        reach_lo = lo <= lo.min() + slack
        reach_hi = hi >= hi.max() - slack
        self.tips = self.tips * np.column_stack([reach_lo, reach_hi])
        self.u_range = np.column_stack(
            [np.where(reach_lo, 0.0, lo - 0.5 * slack), np.where(reach_hi, 1.0, hi + 0.5 * slack)]
        )

    @property
    def in_range(self) -> np.ndarray:
        """Samples inside each view's parameter range, ``(n_v, n_eval)`` bool."""
        return (self.u[None] >= self.u_range[:, :1]) & (self.u[None] <= self.u_range[:, 1:])

    def reset(self) -> None:
        """Forget the cached evaluation (after changing the terms)."""
        self._x = None
        self._jac = None

    def residuals(self, x: np.ndarray) -> np.ndarray:
        if self._x is None or not np.array_equal(x, self._x):
            self._x = x.copy()
            self._res, self._jac = self._evaluate(x.reshape(-1, 3), with_jacobian=False)
        return self._res

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        if self._jac is None or not np.array_equal(x, self._x):
            self._x = x.copy()
            self._res, self._jac = self._evaluate(x.reshape(-1, 3))
        return self._jac


def _problem(
    initial: BSplineCurve, views: PinholeViews, data: list[ViewData], cfg: RefineConfig
) -> tuple[_Problem, np.ndarray]:
    """The refinement problem and the start's control points refitted to ``n_control``."""
    n_c = max(cfg.n_control, len(initial.control_points))
    knots = clamped_uniform_knots(n_c)
    pts = initial.sample(max(4 * n_c, 60))
    P0 = fit_bspline(pts, n_control=n_c).control_points
    depth = float(np.nanmedian(views.project(P0, False)[2]))
    scale = float(np.mean(views.K[:, 0, 0])) / max(depth, 1e-6)
    return _Problem(views, data, knots, scale, cfg), P0


def start_cost(
    initial: BSplineCurve, views: PinholeViews, data: list[ViewData], config: RefineConfig
) -> float:
    """Robust (``soft_l1``, loose scale) cost of a starting spline before refinement."""
    problem, P0 = _problem(initial, views, data, config)
    r = problem.residuals(P0.ravel())
    f = 4.0 * config.loss_scale_px
    return float(np.sum(2.0 * f * f * (np.sqrt(1.0 + (r / f) ** 2) - 1.0)))


def refine_spline(
    initial: BSplineCurve,
    views: PinholeViews,
    data: list[ViewData],
    config: RefineConfig | None = None,
) -> tuple[BSplineCurve, object]:
    """Refine a 3D spline against every view's 2D centre line (module docstring).

    Parameters
    ----------
    initial : BSplineCurve
        Starting 3D spline (metres), refitted to ``n_control`` control points.
    views : PinholeViews
        The views, undistorted pinhole.
    data : list of ViewData, one per view.
    config : RefineConfig, optional

    Returns
    -------
    spline : BSplineCurve
    result : scipy.optimize.OptimizeResult
        Of the last solve.
    """
    cfg = config or RefineConfig()
    problem, P0 = _problem(initial, views, data, cfg)
    x = P0.ravel()
    tips = problem.tips.copy()
    result = None
    # first stretch the curve over what every view shows (no end terms), then
    # decide which 2D ends are the cable's and refine with them
    for stage, f_scale in enumerate((4.0 * cfg.loss_scale_px, cfg.loss_scale_px)):
        problem.tips = tips.copy()
        if stage == 0:
            problem.tips[:] = 0.0
        else:
            problem.set_extents(x.reshape(-1, 3))
        problem.reset()
        result = least_squares(
            problem.residuals,
            x,
            jac=problem.jacobian,
            loss="soft_l1",
            f_scale=f_scale,
            x_scale="jac",
            max_nfev=cfg.max_nfev,
            ftol=cfg.tolerance,
            xtol=cfg.tolerance,
            method="trf",
            tr_solver=cfg.tr_solver,
        )
        x = result.x
    return BSplineCurve(problem.knots, x.reshape(-1, 3)), result
