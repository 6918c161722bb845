"""One action's flows streamed into exact moments (:mod:`cablekit.interactive.moments`).

:class:`ActionAccumulator` takes the samples of an action in order: the first is
the reference ``phi_a1``; each later one adds its relative flow
``r_k = phi_ak - phi_a1`` at the pixels where it exceeds ``min(tau_n, tau_m)``
(:func:`moving_pixels`), after removing the samples that are invalid there: the
robot arm covers the pixel (:func:`arm_invalid_mask`), the flow breaks brightness
constancy (:mod:`cablekit.interactive.photometric`) or fails the forward-backward
check (:mod:`cablekit.interactive.consistency`). :meth:`ActionAccumulator.result`
finishes with the exact fit (:func:`~cablekit.interactive.moments.finalize_moments`).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.flow.base import check_flow, warp_by_flow
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.consistency import forward_backward_mismatch
from cablekit.interactive.moments import ActionMoments, finalize_moments
from cablekit.interactive.photometric import photometric_mismatch
from cablekit.interactive.result import ActionResult


def _as_complex(flow: np.ndarray) -> np.ndarray:
    """View a contiguous ``(H, W, 2)`` float32 flow as ``(H*W,)`` complex64 ``du + i dv``."""
    return flow.reshape(-1, 2).view(np.complex64).reshape(-1)


@dataclass
class _Scratch:
    """Full-image buffers reused by :func:`moving_pixels` (no allocation per frame)."""

    absdiff: np.ndarray
    above: np.ndarray

    @classmethod
    def for_shape(cls, shape: tuple[int, int]) -> _Scratch:
        h, w = shape
        return cls(np.empty((h, w, 2), np.float32), np.empty((h, 2 * w), np.uint8))


def moving_pixels(
    flow: np.ndarray,
    reference: np.ndarray,
    threshold: float,
    scratch: _Scratch | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Pixels whose relative flow exceeds a threshold (Eq. 1 / noise suppression of Eq. 3).

    Parameters
    ----------
    flow, reference : (H, W, 2) float32 C-contiguous arrays
        ``phi_ak`` and ``phi_a1``, pixels. NaN counts as no motion.
    threshold : float
        Pixels; selected where ``|phi_ak - phi_a1| > threshold``.
    scratch : optional reusable buffers

    Returns
    -------
    indices : (n,) int64 array
        Flat (row-major) indices of the selected pixels, ascending.
    relative_flow : (n,) complex64 array
        ``r = phi_ak - phi_a1`` there, as ``du + i dv``.
    """
    h, w = flow.shape[:2]
    buffers = scratch if scratch is not None else _Scratch.for_shape((h, w))
    # Cheap necessary condition on the whole image: max(|du|, |dv|) > threshold / sqrt(2).
    cv2.absdiff(flow, reference, dst=buffers.absdiff)
    cv2.compare(
        buffers.absdiff.reshape(h, 2 * w),
        float(threshold) / np.sqrt(2.0) * (1.0 - 1e-6),
        cv2.CMP_GT,
        dst=buffers.above,
    )
    candidates = np.flatnonzero(buffers.above.view(np.uint16).reshape(-1) != 0)
    r = _as_complex(flow).take(candidates) - _as_complex(reference).take(candidates)
    keep = (r.real * r.real + r.imag * r.imag) > np.float32(threshold) ** 2
    return candidates[keep], r[keep]


def arm_invalid_mask(
    arm_mask: np.ndarray, margin: float, flow: np.ndarray | None = None
) -> np.ndarray:
    """Target pixels at which a sample is invalid because the robot arm covers them.

    The arm mask of image k, dilated by ``margin`` pixels (a disc), looked up at
    p; with ``flow`` also at ``p + phi_ak(p)`` (nearest pixel; outside the image
    counts as uncovered).

    Parameters
    ----------
    arm_mask : (H, W) bool
        True on the robot arm in image k.
    margin : float
        Dilation radius, pixels (0: none).
    flow : (H, W, 2) float, optional
        ``phi_ak`` (pixels, target frame).

    Returns
    -------
    (H, W) bool, True where sample k is invalid.
    """
    mask = np.asarray(arm_mask)
    if mask.ndim != 2:
        raise InputError(f"arm mask: expected an (H, W) array, got shape {mask.shape}")
    covered = np.ascontiguousarray(mask != 0).view(np.uint8)  # 0 / 1
    radius = round(float(margin))
    if radius > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))
        covered = cv2.dilate(covered, kernel)
    if flow is not None:
        f = check_flow(flow, "flow", mask.shape)
        covered = covered | warp_by_flow(covered, f, cv2.INTER_NEAREST, cv2.BORDER_CONSTANT)
    return covered.view(bool)


class ActionAccumulator:
    """Streams the flows of one action into :class:`ActionMoments`.

    The first sample added is the action's reference ``phi_a1`` (k = 1); it
    adds only to ``N_a`` and the gripper sums. Every later sample touches only
    the pixels whose relative flow exceeds ``min(tau_n, tau_m)``, and, when
    given an ``invalid`` mask (arm masks), the correction images at its
    invalid pixels.

    Parameters
    ----------
    action : int
        Action id.
    shape : (H, W)
        Image size in pixels.
    config : SegmentationConfig
        ``tau_n``, ``tau_m`` and ``photometric_max`` are used while accumulating.
    target : (H, W, 3) uint8 array, optional
        The target image, for the photometric check (``config.photometric_max``).

    Examples
    --------
    >>> import numpy as np
    >>> acc = ActionAccumulator(0, (4, 5), SegmentationConfig())
    >>> acc.add(np.zeros((4, 5, 2), np.float32), 0.0, 1.0)
    >>> acc.add(np.full((4, 5, 2), 3.0, np.float32), 0.01, 1.0)
    >>> acc.moments.n, acc.moments.mseg_count.reshape(4, 5)[0, 0]
    (2, np.float64(1.0))
    """

    def __init__(
        self,
        action: int,
        shape: tuple[int, int],
        config: SegmentationConfig,
        target: np.ndarray | None = None,
    ) -> None:
        self.action = int(action)
        self.shape = (int(shape[0]), int(shape[1]))
        self.config = config
        self.target = target
        self.moments = ActionMoments(self.shape)
        self.reference: np.ndarray | None = None
        self._scratch = _Scratch.for_shape(self.shape)
        self.indices: list[int] = []

    def add(
        self,
        flow: np.ndarray,
        d_g: float,
        metric_scale: float | np.ndarray,
        index: int | None = None,
        invalid: np.ndarray | None = None,
        image: np.ndarray | None = None,
        backward: np.ndarray | None = None,
    ) -> None:
        """Add one sample (Eq. 1-3).

        Parameters
        ----------
        flow : (H, W, 2) float array
            ``phi_ak``, from the target image to image k, pixels.
        d_g : float
            Gripper displacement of the sample along the action direction, m (Eq. 2).
        metric_scale : float or (H, W) float array
            ``Z / f`` in metres per pixel: the gripper depth over the focal
            length, or the per-pixel depth ``Z_ak(p) / f`` (Eq. 3).
        index : int, optional
            Image index of the sample, recorded in the result.
        invalid : (H, W) bool array, optional
            Target pixels where this sample is invalid (e.g. :func:`arm_invalid_mask`);
            it contributes nothing there. On the reference sample they make the
            pixels undefined for the whole action.
        image : (H, W, 3) array, optional
            Image k (RGB). With ``config.photometric_max`` and the ``target``
            given at construction, moving samples that fail
            :func:`~cablekit.interactive.photometric.photometric_mismatch` are
            excluded like ``invalid`` ones (not on the reference sample).
        backward : (H, W, 2) float array, optional
            Flow from image k back to the target (frame of image k). With
            ``config.fb_max``, moving samples that fail
            :func:`~cablekit.interactive.consistency.forward_backward_mismatch`
            are excluded (not on the reference sample).
        """
        d_g = float(d_g)
        if not np.isfinite(d_g):
            raise InputError(f"gripper displacement: expected a finite number, got {d_g}")
        flow = check_flow(flow, "flow", self.shape)
        flat_invalid = None
        if invalid is not None:
            flat_invalid = np.asarray(invalid, dtype=bool)
            if flat_invalid.shape != self.shape:
                raise InputError(
                    f"invalid: expected a mask of size {self.shape}, got {flat_invalid.shape}"
                )
            flat_invalid = flat_invalid.reshape(-1)
        if self.reference is None:
            self.reference = flow.copy()
            if flat_invalid is not None and flat_invalid.any():
                self.moments.reference_invalid = flat_invalid.copy()
            self._count(d_g, index)
            return
        cfg = self.config
        threshold = min(cfg.tau_n, cfg.tau_m)
        indices, r = moving_pixels(flow, self.reference, threshold, self._scratch)
        if flat_invalid is not None:
            excluded = np.flatnonzero(flat_invalid)
            if len(excluded):
                keep = ~flat_invalid[indices]
                indices, r = indices[keep], r[keep]
                self.moments.exclude_pixels(excluded, d_g)
        if cfg.photometric_max is not None and image is not None and self.target is not None:
            fails = photometric_mismatch(self.target, image, flow, indices, cfg.photometric_max)
            if fails.any():
                self.moments.exclude_pixels(indices[fails], d_g)
                indices, r = indices[~fails], r[~fails]
        if cfg.fb_max is not None and backward is not None:
            fails = forward_backward_mismatch(flow, backward, indices, cfg.fb_max)
            if fails.any():
                self.moments.exclude_pixels(indices[fails], d_g)
                indices, r = indices[~fails], r[~fails]
        abs2 = r.real * r.real + r.imag * r.imag
        # MSeg count S_a (Eq. 1): frames with |r| > tau_m.
        counted = 1.0 if cfg.tau_m == threshold else abs2 > np.float32(cfg.tau_m) ** 2
        m = _metric(r, indices, metric_scale)
        # Noise suppression (Sec. III-B): only |r| > tau_n enters MCor.
        if cfg.tau_n > threshold:
            m[abs2 <= np.float32(cfg.tau_n) ** 2] = 0.0
        self.moments.add_pixels(indices, m, d_g, counted)
        self._count(d_g, index)

    def _count(self, d_g: float, index: int | None) -> None:
        self.moments.add_scalars(d_g)
        if index is not None:
            self.indices.append(int(index))

    def result(self) -> ActionResult:
        """The action's c0, c1, R^2, flow-std and MSeg count images (Eq. 1, 4)."""
        cfg = self.config
        min_valid = (float(cfg.min_valid_samples), float(cfg.min_valid_fraction))
        return finalize_moments(self.moments, self.action, tuple(self.indices), min_valid)


def _metric(r: np.ndarray, indices: np.ndarray, metric_scale: float | np.ndarray) -> np.ndarray:
    """Eq. 3 before the projection: ``m = r Z / f`` at the selected pixels, complex128."""
    m = r.astype(np.complex128)
    if np.ndim(metric_scale) == 0:
        scale = float(metric_scale)  # type: ignore[arg-type]
        if not np.isfinite(scale) or scale <= 0:
            raise InputError(f"metric scale: expected a positive Z / f, got {scale}")
        m *= scale
    else:
        scale = np.asarray(metric_scale).reshape(-1).take(indices).astype(np.float64)
        if not np.isfinite(scale).all():
            raise InputError("metric scale: expected finite Z / f at every moving pixel")
        m *= scale
    return m
