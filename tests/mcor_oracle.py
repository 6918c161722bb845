"""Clarity-first reference implementations of MSeg / MCor, for tests and benchmarks.

* :func:`pixel_oracle` - one pixel, straight from Eq. 1-4 of the MCor paper
  (``np.cov``, ``np.linalg.eigh``, ``np.polyfit``, ``R^2 = 1 - SS_res / SS_tot``).
  With ``valid`` (per-sample validity, e.g. arm masks) the invalid samples are
  simply dropped before Eq. 1-4; a pixel invalid in the reference sample, or with
  too few valid samples, is undefined (NaN).
* :class:`OracleAccumulator` - the same per-equation algorithm over whole images in
  plain numpy (float64, every pixel every frame, batched ``eigh`` at the end); the
  benchmark times it against cablekit.
* :class:`OriginalOnlineMCor` - a re-implementation, from the description in
  DESIGN.md, of the original online variant: psi re-estimated every frame from the
  running covariance (``eigh``, whose eigenvector sign may flip between frames),
  each frame projected onto the psi of the moment and never revisited, and the
  gripper sums stored as full images. It is the ~70 ms reference of the benchmark.

Nothing here is fast on purpose; it is written to be obviously right.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class PixelFit:
    """Oracle outputs at one pixel."""

    c0: float
    c1: float
    r2: float
    flow_std: float
    mseg_count: int
    n_valid: int = -1


def pixel_oracle(
    flows: np.ndarray,
    d_g: np.ndarray,
    scale: np.ndarray | float,
    tau_n: float = 0.67,
    tau_m: float = 2.0,
    valid: np.ndarray | None = None,
    min_valid: tuple[float, float] = (3.0, 0.25),
) -> PixelFit:
    """MSeg count and MCor fit of one pixel.

    Parameters
    ----------
    flows : (N, 2) flow phi_ak(p) of samples k = 1..N (pixels); sample 0 is the reference.
    d_g : (N,) gripper displacement (m, Eq. 2).
    scale : Z / f per sample (m / px), scalar or (N,).
    valid : (N,) bool, optional
        Per-sample validity: invalid samples are dropped. Reference invalid, or
        (with some sample dropped) fewer than ``max(min_valid[0], min_valid[1] N)``
        valid samples: every output NaN.
    """
    flows = np.asarray(flows, dtype=np.float64)
    d_g = np.asarray(d_g, dtype=np.float64)
    scale = np.broadcast_to(np.asarray(scale, dtype=np.float64), (len(d_g),))
    if valid is not None:
        valid = np.asarray(valid, dtype=bool)
        n_all = len(d_g)
        if not valid[0] or (
            not valid.all() and valid.sum() < max(min_valid[0], min_valid[1] * n_all)
        ):
            nan = float("nan")
            return PixelFit(nan, nan, nan, nan, -1, int(valid.sum()))
        flows, d_g, scale = flows[valid], d_g[valid], scale[valid]
    n = len(d_g)
    r = flows - flows[0]  # relative flow, Eq. 1
    magnitude = np.linalg.norm(r, axis=1)
    mseg_count = int(np.sum(magnitude > tau_m))  # Eq. 1
    r[magnitude <= tau_n] = 0.0  # noise suppression
    m = r * scale[:, None]  # Eq. 3, metres
    cov = np.cov(m.T, bias=True)
    eigenvalues, eigenvectors = np.linalg.eigh(cov)
    psi = eigenvectors[:, np.argmax(eigenvalues)]
    d_phi = m @ psi  # Eq. 3
    flow_std = float(np.std(d_phi))
    if n < 2 or np.std(d_g) < 1e-6:
        return PixelFit(np.nan, np.nan, np.nan, flow_std, mseg_count, n)
    c0, c1 = np.polyfit(d_g, d_phi, 1)  # Eq. 4
    if c0 < 0:  # orient psi along the gripper motion
        c0, c1, d_phi = -c0, -c1, -d_phi
    ss_tot = float(np.sum((d_phi - d_phi.mean()) ** 2))
    ss_res = float(np.sum((d_phi - (c0 * d_g + c1)) ** 2))
    r2 = 1.0 - ss_res / ss_tot if ss_tot > 1e-18 else np.nan
    return PixelFit(float(c0), float(c1), r2, flow_std, mseg_count, n)


def image_oracle(
    flows: np.ndarray,
    d_g: np.ndarray,
    scales: np.ndarray | float,
    tau_n: float,
    tau_m: float,
    valid: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """:func:`pixel_oracle` at every pixel of ``(N, H, W, 2)`` flows (a Python loop).

    ``scales``: scalar, or ``(N, H, W)`` per-pixel Z / f; ``valid``: optional
    ``(N, H, W)`` bool per-sample validity (then ``n_valid`` is also returned).
    """
    flows = np.asarray(flows, dtype=np.float64)
    n, h, w = flows.shape[:3]
    scales = np.broadcast_to(np.asarray(scales, dtype=np.float64), (n, h, w))
    keys = ("c0", "c1", "r2", "flow_std", "mseg_count", "n_valid")
    out = {k: np.zeros((h, w)) for k in keys}
    for i in range(h):
        for j in range(w):
            v = None if valid is None else valid[:, i, j]
            fit = pixel_oracle(flows[:, i, j], d_g, scales[:, i, j], tau_n, tau_m, v)
            for k in out:
                out[k][i, j] = getattr(fit, k)
    return out


class OracleAccumulator:
    """The per-equation algorithm over whole images, plain numpy, float64.

    Every frame updates full-image sums of r, r r^T and r d_g; ``finish`` solves
    the 2 x 2 eigenproblems of all pixels with ``np.linalg.eigh``.
    """

    def __init__(self, shape: tuple[int, int], tau_n: float = 0.67, tau_m: float = 2.0) -> None:
        h, w = shape
        self.tau_n, self.tau_m = tau_n, tau_m
        self.reference: np.ndarray | None = None
        self.n = 0
        self.sum_g = 0.0
        self.sum_gg = 0.0
        self.sum_m = np.zeros((h, w, 2))
        self.sum_mm = np.zeros((h, w, 2, 2))
        self.sum_mg = np.zeros((h, w, 2))
        self.count = np.zeros((h, w))

    def add(self, flow: np.ndarray, d_g: float, scale: float | np.ndarray) -> None:
        flow = np.asarray(flow, dtype=np.float64)
        self.n += 1
        self.sum_g += d_g
        self.sum_gg += d_g * d_g
        if self.reference is None:
            self.reference = flow.copy()
            return
        r = flow - self.reference
        magnitude = np.linalg.norm(r, axis=2)
        self.count += magnitude > self.tau_m
        r[magnitude <= self.tau_n] = 0.0
        m = r * np.asarray(scale, dtype=np.float64)[..., None] if np.ndim(scale) else r * scale
        self.sum_m += m
        self.sum_mm += m[..., :, None] * m[..., None, :]
        self.sum_mg += m * d_g

    def finish(self) -> dict[str, np.ndarray]:
        n = self.n
        mean = self.sum_m / n
        cov = self.sum_mm / n - mean[..., :, None] * mean[..., None, :]
        _, vectors = np.linalg.eigh(cov)
        psi = vectors[..., :, 1]
        s_gg = self.sum_gg - self.sum_g**2 / n
        s_mg = self.sum_mg - self.sum_m * self.sum_g / n
        sign = np.where(np.sum(psi * s_mg, axis=-1) < 0, -1.0, 1.0)
        psi = psi * sign[..., None]
        sum_f = np.sum(psi * self.sum_m, axis=-1)
        sum_ff = np.einsum("...i,...ij,...j->...", psi, self.sum_mm, psi)
        sum_fg = np.sum(psi * self.sum_mg, axis=-1)
        s_ff = np.maximum(sum_ff - sum_f**2 / n, 0.0)
        s_fg = sum_fg - sum_f * self.sum_g / n
        with np.errstate(divide="ignore", invalid="ignore"):
            c0 = s_fg / s_gg
            r2 = np.where(s_ff > 1e-9 * sum_ff, s_fg**2 / (s_gg * s_ff), np.nan)
        return {
            "c0": c0,
            "c1": (sum_f - c0 * self.sum_g) / n,
            "r2": np.clip(r2, 0, 1),
            "flow_std": np.sqrt(s_ff / n),
            "mseg_count": self.count,
        }


class OriginalOnlineMCor:
    """The original online variant, re-implemented from DESIGN.md's description.

    Per frame, over the whole image: relative flow, noise suppression, running
    covariance update, psi re-estimated by ``np.linalg.eigh`` of the running
    covariance, the frame's metric flow projected onto that psi (earlier
    projections are never revisited), and full-image running sums of d_phi,
    d_phi^2, d_phi d_g, d_g, d_g^2 and the count.
    """

    def __init__(self, shape: tuple[int, int], tau_n: float = 0.67) -> None:
        h, w = shape
        self.tau_n = tau_n
        self.reference: np.ndarray | None = None
        self.n = np.zeros((h, w))
        self.sum_r = np.zeros((h, w, 2))
        self.sum_rr = np.zeros((h, w, 2, 2))
        self.sum_f = np.zeros((h, w))
        self.sum_ff = np.zeros((h, w))
        self.sum_fg = np.zeros((h, w))
        self.sum_g = np.zeros((h, w))
        self.sum_gg = np.zeros((h, w))

    def add(self, flow: np.ndarray, d_g: float, scale: float) -> None:
        flow = np.asarray(flow, dtype=np.float64)
        if self.reference is None:
            self.reference = flow.copy()
        r = flow - self.reference
        r[np.linalg.norm(r, axis=2) <= self.tau_n] = 0.0
        self.n += 1
        self.sum_r += r
        self.sum_rr += r[..., :, None] * r[..., None, :]
        mean = self.sum_r / self.n[..., None]
        cov = self.sum_rr / self.n[..., None, None] - mean[..., :, None] * mean[..., None, :]
        _, vectors = np.linalg.eigh(cov)
        psi = vectors[..., :, 1]
        d_phi = scale * np.sum(r * psi, axis=-1)
        self.sum_f += d_phi
        self.sum_ff += d_phi * d_phi
        self.sum_fg += d_phi * d_g
        self.sum_g += d_g
        self.sum_gg += d_g * d_g

    def finish(self) -> dict[str, np.ndarray]:
        n = self.n
        with np.errstate(divide="ignore", invalid="ignore"):
            s_gg = self.sum_gg - self.sum_g**2 / n
            s_ff = self.sum_ff - self.sum_f**2 / n
            s_fg = self.sum_fg - self.sum_f * self.sum_g / n
            c0 = s_fg / s_gg
            r2 = s_fg**2 / (s_gg * s_ff)
        return {"c0": c0, "r2": r2, "flow_std": np.sqrt(np.maximum(s_ff, 0) / n)}
