"""Flow on a cropped, scaled region of interest (the CMCor ``crop_*`` / ``scale_factor`` keys).

The MCor paper computed flow on images cropped to the task board and scaled up
1.5x (Sec. V), because the flow network ignored cables thinner than about ten
pixels. :class:`CroppedFlow` does the same around any estimator and maps the
result back to the full image: inside the crop the flow vectors are divided
by the scale, outside it the flow is 0 and marked invalid.
"""

from __future__ import annotations

import numpy as np

from cablekit.errors import InputError
from cablekit.flow.base import (
    FlowEstimator,
    check_image_pair,
    resize_flow,
    resize_image,
    scaled_size,
)
from cablekit.sequence import ImageCrop


def check_crop_inside(crop: ImageCrop, height: int, width: int) -> None:
    """Raise :class:`InputError` unless ``crop`` lies inside a ``width x height`` image."""
    x, y = crop.origin
    w, h = crop.size
    if x + w > width or y + h > height:
        raise InputError(
            f"crop: origin {crop.origin} size {crop.size} does not fit a {width}x{height} image"
        )


def crop_and_scale(image: np.ndarray, crop: ImageCrop) -> np.ndarray:
    """Cut ``crop`` out of an ``(H, W, ...)`` image and resize it by ``crop.scale_factor``."""
    rows, cols = crop.slices()
    size = scaled_size(crop.size[0], crop.size[1], crop.scale_factor)
    return resize_image(np.ascontiguousarray(image[rows, cols]), size)


def uncrop_flow(flow: np.ndarray, crop: ImageCrop, height: int, width: int) -> np.ndarray:
    """Map a flow field of the scaled crop back to the full image.

    The field is resized to ``crop.size`` with its vectors divided by the
    actual scale in u and v (see :func:`~cablekit.flow.base.resize_flow`) and
    placed at ``crop.origin``; the rest of the ``(height, width, 2)`` field is 0.
    """
    out = np.zeros((height, width, 2), dtype=np.float32)
    rows, cols = crop.slices()
    out[rows, cols] = resize_flow(flow, crop.size)
    return out


def uncrop_mask(mask: np.ndarray, crop: ImageCrop, height: int, width: int) -> np.ndarray:
    """Map a bool mask of the scaled crop back to the full image (False outside the crop)."""
    out = np.zeros((height, width), dtype=bool)
    rows, cols = crop.slices()
    inner = resize_image(mask.astype(np.uint8), crop.size) > 0
    out[rows, cols] = inner
    return out


class CroppedFlow:
    """Run an estimator on the crop of both images, scaled by ``crop.scale_factor``.

    Parameters
    ----------
    estimator : FlowEstimator
        The inner estimator; it sees ``(round(h * s), round(w * s), 3)`` images.
    crop : ImageCrop
        Region of interest and scale factor ``s``.

    Examples
    --------
    >>> import numpy as np
    >>> from cablekit.flow import make_flow_estimator
    >>> from cablekit.sequence import ImageCrop
    >>> flow = CroppedFlow(make_flow_estimator("dis"), ImageCrop((8, 4), (48, 40), 1.5))
    >>> flow.valid_mask(60, 80).sum()
    np.int64(1920)
    """

    def __init__(self, estimator: FlowEstimator, crop: ImageCrop) -> None:
        self.estimator = estimator
        self.crop = crop
        self.name = estimator.name

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image`` in full-image pixels, 0 outside the crop."""
        target, image = check_image_pair(target, image)
        h, w = target.shape[:2]
        check_crop_inside(self.crop, h, w)
        inner = self.estimator(
            crop_and_scale(target, self.crop), crop_and_scale(image, self.crop), index=index
        )
        return uncrop_flow(inner, self.crop, h, w)

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        check_crop_inside(self.crop, height, width)
        sw, sh = scaled_size(self.crop.size[0], self.crop.size[1], self.crop.scale_factor)
        return uncrop_mask(self.estimator.valid_mask(sh, sw), self.crop, height, width)
