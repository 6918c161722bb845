"""From the reference image's frame to the target's: the gather (O3) of :mod:`cablekit.interactive.online`.

An online action is accumulated and fitted in the frame of its first kept
image ``R``; once the target ``T`` arrives, the flow ``phi_a1`` (``T -> R``)
gives every target pixel ``p`` its reference pixel ``round(p + phi_a1(p))``
(:func:`reference_pixels`), and the action's images are read there
(:func:`map_result_to_target`; the moments themselves, :func:`map_moments_to_target`,
give the same fit). Nearest pixel, not bilinear: the derivation in
:mod:`cablekit.interactive.online` says why.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.moments import ActionMoments
from cablekit.interactive.result import ActionResult


def reference_pixels(flow_to_reference: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(O3)'s gather: ``round(q(p))`` with ``q(p) = p + phi_a1(p)``, as flat indices into ``R``.

    Parameters
    ----------
    flow_to_reference : (H, W, 2) float
        ``phi_a1``, from the target to the reference image, pixels (target frame).

    Returns
    -------
    source : (H*W,) int64
        Row-major index of ``round(q(p))`` in ``R`` per target pixel (0 where outside).
    inside : (H*W,) bool
        ``round(q(p))`` lies in ``R`` (and the flow is finite).

    Examples
    --------
    >>> f = np.zeros((2, 3, 2), np.float32); f[..., 0] = 1.4   # everything 1.4 px right
    >>> source, inside = reference_pixels(f)
    >>> source.tolist(), inside.tolist()
    ([1, 2, 0, 4, 5, 0], [True, True, False, True, True, False])
    """
    flow = np.asarray(flow_to_reference)
    if flow.ndim != 3 or flow.shape[2] != 2:
        raise InputError(f"flow to the reference: expected (H, W, 2), got shape {flow.shape}")
    h, w = flow.shape[:2]
    flow = flow.astype(np.float32, copy=False)
    u = np.rint(flow[..., 0] + np.arange(w, dtype=np.float32)).reshape(-1)
    v = np.rint(flow[..., 1] + np.arange(h, dtype=np.float32)[:, None]).reshape(-1)
    inside = (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)  # NaN: outside
    outside = ~inside
    u[outside] = 0.0
    v[outside] = 0.0
    source = v.astype(np.int64) * w + u.astype(np.int64)
    return source, inside


def _gather(image: np.ndarray, source: np.ndarray, outside: np.ndarray) -> np.ndarray:
    """An (H, W) image read at the flat ``source`` pixels, float32; NaN at the flat
    ``outside`` indices."""
    out = np.take(np.asarray(image, np.float32).reshape(-1), source)
    out[outside] = np.nan
    return out.reshape(np.shape(image))


def map_result_to_target(
    result: ActionResult, source: np.ndarray, inside: np.ndarray
) -> ActionResult:
    """One action's result images from ``R``'s frame to the target's (O3, O4).

    Parameters
    ----------
    result : ActionResult
        Fitted in ``R``'s frame, (H, W) float32 images.
    source, inside : (H*W,) arrays from :func:`reference_pixels`

    Returns
    -------
    ActionResult in the target frame; undefined (NaN in every image, ``valid_count``
    NaN too) where ``q(p)`` falls outside ``R``.
    """
    outside = np.flatnonzero(~inside)
    images = {name: _gather(getattr(result, name), source, outside) for name in ActionResult.IMAGES}
    valid = result.valid_count
    if valid is None and len(outside):
        valid = np.full(result.shape, np.float32(result.n_samples), np.float32)
    if valid is not None:
        valid = _gather(valid, source, outside)
    return replace(result, valid_count=valid, **images)


def map_moments_to_target(
    moments: ActionMoments, source: np.ndarray, inside: np.ndarray
) -> ActionMoments:
    """(O3) on the moments themselves: ``M_T(p) = M_R(round(q(p)))``, outside undefined.

    :func:`~cablekit.interactive.moments.finalize_moments` of the result equals
    :func:`map_result_to_target` of the fit in ``R``'s frame (O4).
    """

    def take(image: np.ndarray | None) -> np.ndarray | None:
        return None if image is None else image[source]

    undefined = ~inside
    if moments.reference_invalid is not None:
        undefined |= moments.reference_invalid[source]
    return ActionMoments(
        moments.shape,
        moments.n,
        moments.sum_g,
        moments.sum_gg,
        take(moments.sum_m),  # type: ignore[arg-type]
        take(moments.sum_m2),  # type: ignore[arg-type]
        take(moments.sum_mg),  # type: ignore[arg-type]
        take(moments.abs2_and_count),  # type: ignore[arg-type]
        take(moments.excluded_count),
        take(moments.excluded_g),
        undefined if undefined.any() else None,
    )
