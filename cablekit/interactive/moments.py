"""Exact per-pixel moments of MSeg and MCor (MCor paper, Eq. 1-4; DESIGN.md).

Per action ``a`` and pixel ``p`` the relative flow ``r_k = phi_ak - phi_a1``
(Eq. 1) is noise-suppressed (``r := 0`` where ``|r| <= tau_n``), turned into
metres, ``m_k = r_k Z / f`` (Eq. 3 before the projection), and accumulated as

* ``sum m``      (2 values, stored as one complex number ``u + i v``),
* ``sum m m^T``  (3 values, stored as ``sum |m|^2`` and the complex ``sum m^2``),
* ``sum m d_g``  (2 values, complex),

plus the per-action scalars ``N_a``, ``sum d_g`` and ``sum d_g^2`` (the same for
every pixel, so never stored as images) and the MSeg count ``S_a`` (Eq. 1).
A static pixel adds zeros, so a frame only touches the pixels where
``|r| > min(tau_n, tau_m)``.

The projection onto any unit direction ``psi`` then has exact moments
(``sum f = psi . sum m``, ``sum f^2 = psi^T (sum m m^T) psi``,
``sum f d_g = psi . sum m d_g``), so the principal flow direction is chosen
once, at the end, from the full scatter; the fit (Eq. 4) is exact and
independent of the frame order. The complex encoding makes the 2 x 2 algebra
closed-form: for the centred second moment ``C``, ``(C_xx - C_yy) + 2i C_xy``
is the complex centred mean of ``m^2`` and its argument is twice the angle of
the principal axis.

Per-sample validity (not in the paper). A sample may be marked invalid at
some pixels: where the dilated arm mask of image k covers p
(:func:`~cablekit.interactive.accumulator.arm_invalid_mask`), or, for a moving sample, where its flow breaks
brightness constancy (:mod:`cablekit.interactive.photometric`). There it adds
nothing to the sums of ``m`` and to ``S_a``, and its ``1``, ``d_g`` and ``d_g^2`` are added to per-pixel
correction images (touched only on the invalid pixels) that are subtracted
from the scalar sums at the end: the fit stays exact for the valid samples.
A pixel invalid in the reference image (k = 1) is undefined for the action
(``r = phi_ak - phi_a1`` has no meaning there), and so is a pixel with fewer
than ``max(min_valid_samples, min_valid_fraction N_a)`` valid samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.interactive.result import ActionResult

#: Relative size below which a centred sum of squares counts as zero (round-off).
_ROUND_OFF = 1e-9


@dataclass
class ActionMoments:
    """The exact per-pixel moments of one action (see the module docstring).

    All images are flat ``(H*W,)`` arrays in row-major pixel order; flow values
    are metric (metres, Eq. 3 before projection).

    Parameters
    ----------
    shape : (H, W)
    n : int
        ``N_a``, samples so far (the reference included).
    sum_g, sum_gg : float
        ``sum d_g`` (m) and ``sum d_g^2`` (m^2) over the samples (Eq. 2).
    sum_m : (H*W,) complex128
        ``sum m`` (m).
    sum_m2 : (H*W,) complex128
        ``sum m^2`` as complex squares (m^2).
    sum_mg : (H*W,) complex128
        ``sum m d_g`` (m^2).
    abs2_and_count : (H*W,) complex128
        ``sum |m|^2`` (m^2) in the real part and the MSeg count ``S_a`` of
        Eq. 1 (frames with ``|r| > tau_m``) in the imaginary part: one
        scatter-add updates both. Read them as :attr:`sum_abs2` and
        :attr:`mseg_count`.
    excluded_count : (H*W,) float64 or None
        Invalid samples per pixel (arm masks); None while there is none.
    excluded_g : (H*W,) complex128 or None
        ``sum d_g + i sum d_g^2`` of the invalid samples per pixel (m, m^2).
    reference_invalid : (H*W,) bool or None
        Pixels invalid in the reference sample (undefined for the action).
    """

    shape: tuple[int, int]
    n: int = 0
    sum_g: float = 0.0
    sum_gg: float = 0.0
    sum_m: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    sum_m2: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    sum_mg: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    abs2_and_count: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    excluded_count: np.ndarray | None = field(default=None, repr=False)
    excluded_g: np.ndarray | None = field(default=None, repr=False)
    reference_invalid: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        size = self.shape[0] * self.shape[1]
        if self.sum_m is None:
            self.sum_m = np.zeros(size, np.complex128)
            self.sum_m2 = np.zeros(size, np.complex128)
            self.sum_mg = np.zeros(size, np.complex128)
            self.abs2_and_count = np.zeros(size, np.complex128)

    @property
    def sum_abs2(self) -> np.ndarray:
        """``sum |m|^2`` (m^2), (H*W,) float64 view."""
        return self.abs2_and_count.real

    @property
    def mseg_count(self) -> np.ndarray:
        """``S_a`` of Eq. 1, (H*W,) float64 view (whole numbers)."""
        return self.abs2_and_count.imag

    def add_scalars(self, d_g: float) -> None:
        """Count one sample and its gripper displacement ``d_g`` (m, Eq. 2)."""
        self.n += 1
        self.sum_g += d_g
        self.sum_gg += d_g * d_g

    def add_pixels(
        self, indices: np.ndarray, metric_flow: np.ndarray, d_g: float, counted: np.ndarray | float
    ) -> None:
        """Add one sample at unique pixels.

        Parameters
        ----------
        indices : (n,) int flat pixel indices, unique
        metric_flow : (n,) complex128 ``m`` (m), 0 where noise-suppressed
        d_g : float gripper displacement (m)
        counted : (n,) bool or 1.0, pixels with ``|r| > tau_m`` (Eq. 1)
        """
        self.sum_m[indices] += metric_flow
        self.sum_m2[indices] += metric_flow * metric_flow
        both = np.empty(len(indices), np.complex128)
        both.real = metric_flow.real**2 + metric_flow.imag**2
        both.imag = counted
        self.abs2_and_count[indices] += both
        if d_g != 0.0:
            self.sum_mg[indices] += metric_flow * d_g

    def exclude_pixels(self, indices: np.ndarray, d_g: float) -> None:
        """Record one sample as invalid at unique pixels: add ``1, d_g, d_g^2`` to the corrections.

        Parameters
        ----------
        indices : (n,) int flat pixel indices, unique
        d_g : float gripper displacement of the sample (m)
        """
        if self.excluded_count is None:
            size = self.shape[0] * self.shape[1]
            self.excluded_count = np.zeros(size, np.float64)
            self.excluded_g = np.zeros(size, np.complex128)
        self.excluded_count[indices] += 1.0
        self.excluded_g[indices] += complex(d_g, d_g * d_g)  # type: ignore[index]

    def sample_sums(self, pixels: np.ndarray) -> SampleSums:
        """``N_a(p)``, ``sum d_g`` and ``sum d_g^2`` over the valid samples at ``pixels``.

        Scalars when no sample was excluded anywhere, else (n,) float64 arrays.
        """
        if self.excluded_count is None:
            return SampleSums(float(self.n), self.sum_g, self.sum_gg)
        g = self.excluded_g[pixels]  # type: ignore[index]
        return SampleSums(
            self.n - self.excluded_count[pixels], self.sum_g - g.real, self.sum_gg - g.imag
        )


@dataclass(frozen=True)
class SampleSums:
    """Count, ``sum d_g`` (m) and ``sum d_g^2`` (m^2) of the valid samples (Eq. 2, 4).

    Each is a float (the same for every pixel) or an (n,) float64 array (per
    pixel, after excluding invalid samples).
    """

    n: float | np.ndarray
    sum_g: float | np.ndarray
    sum_gg: float | np.ndarray


def principal_flow_direction(
    moments: ActionMoments, pixels: np.ndarray, sums: SampleSums
) -> np.ndarray:
    """``psi_a(p)``: unit principal axis of the scatter of ``m`` (Sec. III-B), complex.

    The axis of the largest eigenvalue of the centred 2 x 2 covariance; its
    sign is chosen so that the flow grows with the gripper displacement
    (``psi . cov(m, d_g) >= 0``), which makes ``c0 >= 0``. An isotropic or
    empty scatter gives the x axis.

    Parameters
    ----------
    moments : ActionMoments
    pixels : (n,) int array of flat pixel indices
    sums : SampleSums
        Valid-sample count and gripper sums at ``pixels`` (``moments.sample_sums(pixels)``).

    Returns
    -------
    (n,) complex128 array of unit directions ``psi_x + i psi_y``.
    """
    n = sums.n
    mean = moments.sum_m[pixels] / n
    centred_square = moments.sum_m2[pixels] / n - mean * mean  # (Cxx - Cyy) + 2i Cxy
    psi = np.exp(0.5j * np.angle(centred_square))
    cov_mg = moments.sum_mg[pixels] - moments.sum_m[pixels] * (sums.sum_g / n)
    flip = (psi.real * cov_mg.real + psi.imag * cov_mg.imag) < 0
    psi[flip] = -psi[flip]
    return psi


@dataclass(frozen=True)
class ProjectedMoments:
    """Moments of ``d_phi = m . psi`` (Eq. 3) at some pixels, from :func:`project_moments`.

    ``sum_f`` (m), ``sum_ff`` (m^2), ``sum_fg`` (m^2): (n,) float64 arrays.
    """

    sum_f: np.ndarray
    sum_ff: np.ndarray
    sum_fg: np.ndarray


def project_moments(
    moments: ActionMoments, pixels: np.ndarray, psi: np.ndarray
) -> ProjectedMoments:
    """Exact moments of the projection ``d_phi = m . psi`` (Eq. 3) from the stored sums.

    ``sum f = psi . sum m``, ``sum f d_g = psi . sum m d_g`` and
    ``sum f^2 = psi^T (sum m m^T) psi = (sum |m|^2 + Re(conj(psi)^2 sum m^2)) / 2``.
    """
    conj = np.conj(psi)
    sum_f = (conj * moments.sum_m[pixels]).real
    sum_fg = (conj * moments.sum_mg[pixels]).real
    sum_ff = 0.5 * (moments.sum_abs2[pixels] + (conj * conj * moments.sum_m2[pixels]).real)
    return ProjectedMoments(sum_f, np.maximum(sum_ff, 0.0), sum_fg)


def pixel_gripper_variance(sums: SampleSums) -> np.ndarray:
    """``sum (d_g - mean d_g)^2`` (m^2) over the valid samples, NaN where their gripper did
    not move (< 1 um std) or fewer than 2 are valid: float64, (n,) or 0-d like ``sums.n``."""
    n = np.asarray(sums.n, dtype=np.float64)
    safe_n = np.maximum(n, 1.0)
    s_gg = sums.sum_gg - sums.sum_g * sums.sum_g / safe_n
    still = (n < 2) | (s_gg <= n * 1e-12) | (s_gg <= _ROUND_OFF * sums.sum_gg)
    return np.where(still, np.nan, s_gg)


def linear_fit(
    projected: ProjectedMoments, s_gg: float | np.ndarray, sums: SampleSums
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 4: least-squares ``d_phi = c0 d_g + c1``, its ``R^2``, and ``std(d_phi)``.

    Parameters
    ----------
    projected : ProjectedMoments
        Moments of ``d_phi`` at n pixels.
    s_gg : float or (n,) float array
        Centred gripper sum of squares, m^2 (:func:`pixel_gripper_variance`);
        NaN where the gripper did not move, which leaves c0, c1 and R^2
        undefined (NaN) there.
    sums : SampleSums
        Valid-sample count and gripper sums at the n pixels.

    Returns
    -------
    c0 : (n,) slope (dimensionless), c1 : (n,) offset (m),
    r2 : (n,) coefficient of determination in [0, 1], NaN where ``d_phi`` or
    ``d_g`` is constant, flow_std : (n,) population std of ``d_phi`` (m).
    """
    n = sums.n
    s_ff = projected.sum_ff - projected.sum_f * projected.sum_f / n
    tiny = s_ff <= _ROUND_OFF * projected.sum_ff
    s_ff = np.where(tiny, 0.0, s_ff)
    flow_std = np.sqrt(s_ff / n)
    s_fg = projected.sum_fg - projected.sum_f * (sums.sum_g / n)
    c0 = s_fg / s_gg
    c1 = (projected.sum_f - c0 * sums.sum_g) / n
    r2 = np.full(s_ff.shape, np.nan)
    np.divide(s_fg * s_fg, s_gg * s_ff, out=r2, where=~tiny & np.isfinite(s_gg))
    return c0, c1, np.clip(r2, 0.0, 1.0, out=r2), flow_std


def finalize_moments(
    moments: ActionMoments,
    action: int,
    indices: tuple[int, ...],
    min_valid: tuple[float, float],
) -> ActionResult:
    """Turn an action's moments into its result images (Eq. 1, 3, 4).

    Untouched pixels (static: every relative flow was suppressed) get
    ``c0 = c1 = 0``, ``R^2 = NaN`` (a constant has no coefficient of
    determination) and ``flow_std = 0``; when the gripper did not move
    (one-sample action, zero motion) c0, c1 and R^2 are NaN everywhere.

    Pixels with excluded samples (arm masks) are fitted on their valid samples
    only; ``mseg_count`` there is ``S_a(p) N_a / N_a(p)`` (the count of the
    valid samples scaled to the action's ``N_a``, so ``mseg_count > tau_s N_a``
    is Eq. 1 with the pixel's valid count ``N_a(p)``). A pixel invalid in the
    reference sample, or with fewer than ``max(min_valid[0], min_valid[1] N_a)``
    valid samples, is undefined: NaN in every image (never masked).

    Parameters
    ----------
    moments : ActionMoments
    action : int
    indices : tuple of int
        Image indices of the samples.
    min_valid : (float, float)
        ``(min_valid_samples, min_valid_fraction)`` of :class:`SegmentationConfig`.

    Returns
    -------
    ActionResult with (H, W) float32 images; ``valid_count`` (``N_a(p)``) is
    set when samples were excluded.
    """
    h, w = moments.shape
    size = h * w
    action_sums = SampleSums(float(moments.n), moments.sum_g, moments.sum_gg)
    s_gg = float(pixel_gripper_variance(action_sums))
    base = np.nan if np.isnan(s_gg) else 0.0
    c0 = np.full(size, base, np.float32)
    c1 = np.full(size, base, np.float32)
    r2 = np.full(size, np.nan, np.float32)
    flow_std = np.zeros(size, np.float32)
    mseg = moments.mseg_count.astype(np.float32)
    valid_count = None
    if moments.n > 0:
        if moments.excluded_count is None:
            pixels = np.flatnonzero(moments.sum_abs2)
            sums, pixel_s_gg = action_sums, s_gg
        else:
            pixels = np.flatnonzero((moments.sum_abs2 != 0) | (moments.excluded_count != 0))
            sums = moments.sample_sums(pixels)
            pixel_s_gg = pixel_gripper_variance(sums)
        psi = principal_flow_direction(moments, pixels, sums)
        projected = project_moments(moments, pixels, psi)
        fit_c0, fit_c1, fit_r2, fit_std = linear_fit(projected, pixel_s_gg, sums)
        c0[pixels], c1[pixels], r2[pixels], flow_std[pixels] = fit_c0, fit_c1, fit_r2, fit_std
        if moments.excluded_count is not None or moments.reference_invalid is not None:
            valid_count = _apply_validity(moments, (c0, c1, r2, flow_std, mseg), min_valid)
    return ActionResult(
        action=int(action),
        n_samples=int(moments.n),
        c0=c0.reshape(h, w),
        c1=c1.reshape(h, w),
        r2=r2.reshape(h, w),
        flow_std=flow_std.reshape(h, w),
        mseg_count=mseg.reshape(h, w),
        indices=tuple(int(i) for i in indices),
        valid_count=None if valid_count is None else valid_count.reshape(h, w),
    )


def _apply_validity(
    moments: ActionMoments, images: tuple[np.ndarray, ...], min_valid: tuple[float, float]
) -> np.ndarray:
    """Rescale the MSeg count by ``N_a / N_a(p)`` and set undefined pixels to NaN in ``images``
    (flat float32: c0, c1, r2, flow_std, mseg_count, modified in place); returns ``N_a(p)``."""
    n = moments.n
    valid_count = np.full(moments.mseg_count.shape, np.float32(n), np.float32)
    undefined = np.zeros(valid_count.shape, bool)
    if moments.excluded_count is not None:
        touched = np.flatnonzero(moments.excluded_count)
        n_p = n - moments.excluded_count[touched]
        valid_count[touched] = n_p
        mseg = images[4]
        mseg[touched] = mseg[touched] * (n / np.maximum(n_p, 1.0))
        limit = max(float(min_valid[0]), float(min_valid[1]) * n)
        undefined[touched[n_p < limit]] = True
    if moments.reference_invalid is not None:
        undefined |= moments.reference_invalid
    for image in images:
        image[undefined] = np.nan
    valid_count[undefined] = np.nan
    return valid_count
