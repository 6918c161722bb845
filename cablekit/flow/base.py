"""The optical-flow protocol and the helpers every estimator shares.

Convention (DESIGN.md, Sec. III of the MCor paper): a flow field is an
``(H, W, 2)`` float32 array of ``(du, dv)`` pixel displacements expressed in the
**target** frame, so that ``I_image(p + flow(p)) ~ I_target(p)`` for every
non-occluded target pixel ``p``. Pixels an estimator does not estimate (outside
a crop) hold 0 and are False in its ``valid_mask``.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from typing import Protocol, runtime_checkable

import cv2
import numpy as np

from cablekit.errors import InputError


@runtime_checkable
class FlowEstimator(Protocol):
    """Dense optical flow from a target image to another image.

    Attributes
    ----------
    name : str
        Short method name (``"dis"``, ``"farneback"``, ``"raft"``, ``"oracle"``...).
    """

    name: str

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image`` in the target frame.

        Parameters
        ----------
        target, image : (H, W, 3) uint8 arrays
            RGB images of the same size.
        index : int or None
            Index of ``image`` in its sequence (only the oracle needs it).

        Returns
        -------
        (H, W, 2) float32 array
            ``(du, dv)`` in pixels with ``I_image(p + flow(p)) ~ I_target(p)``.
        """
        ...

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        """``(height, width)`` bool mask of the pixels the estimator estimates."""
        ...


def check_rgb(image: np.ndarray, name: str) -> np.ndarray:
    """Validate an ``(H, W, 3)`` uint8 RGB image; returns it unchanged."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
        raise InputError(
            f"{name}: expected an (H, W, 3) uint8 RGB image, got shape {arr.shape} dtype {arr.dtype}"
        )
    if arr.shape[0] < 2 or arr.shape[1] < 2:
        raise InputError(f"{name}: expected an image of at least 2x2 pixels, got {arr.shape}")
    return arr


def check_image_pair(target: np.ndarray, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a target/image pair: both ``(H, W, 3)`` uint8 RGB of the same size."""
    t = check_rgb(target, "target")
    i = check_rgb(image, "image")
    if t.shape != i.shape:
        raise InputError(f"image: expected the target's size {t.shape}, got {i.shape}")
    return t, i


def to_gray(rgb: np.ndarray) -> np.ndarray:
    """``(H, W)`` uint8 luminance of an ``(H, W, 3)`` uint8 RGB image."""
    return cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)


def full_valid_mask(height: int, width: int) -> np.ndarray:
    """All-True ``(height, width)`` mask: the estimator estimates every pixel."""
    return np.ones((int(height), int(width)), dtype=bool)


def check_flow(
    flow: np.ndarray, name: str = "flow", shape: tuple[int, int] | None = None
) -> np.ndarray:
    """Validate an ``(H, W, 2)`` flow field; returns it as C-contiguous float32.

    Parameters
    ----------
    flow : (H, W, 2) float array
        ``(du, dv)``, pixels.
    name : str
        Name used in the error message.
    shape : (H, W), optional
        The size the flow must have.

    Returns
    -------
    (H, W, 2) float32 C-contiguous array (``flow`` itself when it already is one).
    """
    arr = np.asarray(flow)
    if arr.ndim != 3 or arr.shape[2] != 2:
        raise InputError(f"{name}: expected an (H, W, 2) array, got shape {arr.shape}")
    if shape is not None and arr.shape[:2] != tuple(shape):
        raise InputError(f"{name}: expected flow of size {tuple(shape)}, got {arr.shape[:2]}")
    return np.ascontiguousarray(arr, dtype=np.float32)


def resize_flow(flow: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resample a flow field to ``size`` and rescale its vectors to the new pixel grid.

    Resizing an image by ``(sx, sy)`` scales displacements by the same factors,
    so ``du`` is multiplied by ``new_w / w`` and ``dv`` by ``new_h / h``.

    Parameters
    ----------
    flow : (h, w, 2) float array
    size : (new_w, new_h)
        Size of the output field, pixels.

    Returns
    -------
    (new_h, new_w, 2) float32 array
    """
    flow = check_flow(flow)
    h, w = flow.shape[:2]
    new_w, new_h = int(size[0]), int(size[1])
    if (new_w, new_h) == (w, h):
        return flow.copy()
    out = cv2.resize(flow, (new_w, new_h), interpolation=cv2.INTER_LINEAR)
    out[..., 0] *= new_w / w
    out[..., 1] *= new_h / h
    return out


def resize_image(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize an image to ``size = (w, h)``: area averaging down, bilinear up."""
    h, w = image.shape[:2]
    if (int(size[0]), int(size[1])) == (w, h):
        return image
    shrink = size[0] < w and size[1] < h
    interpolation = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
    return cv2.resize(image, (int(size[0]), int(size[1])), interpolation=interpolation)


def scaled_size(width: int, height: int, factor: float) -> tuple[int, int]:
    """``(round(w * factor), round(h * factor))``, at least 1 pixel each."""
    return max(1, round(width * factor)), max(1, round(height * factor))


@lru_cache(maxsize=8)
def _pixel_grid(height: int, width: int) -> np.ndarray:
    """Read-only ``(height, width, 2)`` float32 grid of pixel coordinates ``(u, v)``."""
    grid = np.empty((height, width, 2), np.float32)
    grid[..., 0] = np.arange(width, dtype=np.float32)
    grid[..., 1] = np.arange(height, dtype=np.float32)[:, None]
    grid.flags.writeable = False
    return grid


def warp_by_flow(
    image: np.ndarray,
    flow: np.ndarray,
    interpolation: int = cv2.INTER_LINEAR,
    border: int = cv2.BORDER_REPLICATE,
) -> np.ndarray:
    """Sample ``image`` at ``p + flow(p)``: ``I_image(p + flow(p))``.

    With a correct target-frame flow the result approximates the target image.

    Parameters
    ----------
    image : (H, W) or (H, W, C) array
    flow : (H, W, 2) float array, pixels
    interpolation : int
        OpenCV interpolation flag (default bilinear).
    border : int
        OpenCV border mode: by default the border pixel is repeated outside the
        image; ``cv2.BORDER_CONSTANT`` reads 0 there.

    Returns
    -------
    Array of the image's shape and dtype.
    """
    flow = check_flow(flow)
    grid = _pixel_grid(*flow.shape[:2])
    return cv2.remap(image, grid + flow, None, interpolation, borderMode=border)


def endpoint_error(
    flow: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None
) -> np.ndarray:
    """Per-pixel end-point error ``|flow(p) - truth(p)|``, pixels.

    Parameters
    ----------
    flow, truth : (H, W, 2) float arrays
    mask : (H, W) bool array or None
        When given, only these pixels are returned.

    Returns
    -------
    (H, W) float32 array, or (N,) for the N masked pixels.
    """
    flow, truth = check_flow(flow), check_flow(truth, "truth")
    if flow.shape != truth.shape:
        raise InputError(f"truth: expected the flow's shape {flow.shape}, got {truth.shape}")
    epe = np.linalg.norm(flow - truth, axis=2)
    return epe if mask is None else epe[np.asarray(mask, dtype=bool)]


@contextmanager
def opencv_threads(threads: int | None) -> Iterator[None]:
    """Run a block with ``cv2.setNumThreads(threads)``, restoring the previous count.

    ``None`` leaves OpenCV's setting alone. OpenCV's thread count is
    process-wide, so concurrent estimators with different counts interfere.
    """
    if threads is None:
        yield
        return
    if int(threads) < 1:
        raise InputError(f"threads: expected a positive number of threads, got {threads}")
    previous = cv2.getNumThreads()
    cv2.setNumThreads(int(threads))
    try:
        yield
    finally:
        cv2.setNumThreads(previous)
