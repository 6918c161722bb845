"""Eq. 3 of the MCor paper: the metric scale ``Z / f`` that turns pixel flow into metres.

:class:`MetricDepth` holds the focal length and the depth (the gripper's, as
the paper's experiments used, or per pixel); :func:`metric_depth_for` builds it
from a sequence's metadata.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.errors import InputError
from cablekit.sequence import Sequence, check_gripper_depth

#: The depth used by Eq. 3: the gripper depth (as the paper's experiments did) or per pixel.
DEPTH_MODES = ("gripper", "pixel")


@dataclass(frozen=True)
class MetricDepth:
    """How Eq. 3 turns pixel flow into metres: ``m = r Z / f``.

    Parameters
    ----------
    focal_length : float
        ``f`` in pixels.
    gripper_depth : float or None
        Gripper depth in the camera frame, metres (needed in ``gripper`` mode;
        in ``pixel`` mode it fills pixels without depth).
    mode : str
        ``"gripper"``: ``Z`` = gripper depth for every pixel (Sec. IV);
        ``"pixel"``: ``Z = Z_ak(p)``, the depth of pixel p in image k (Eq. 3
        as written).
    """

    focal_length: float
    gripper_depth: float | None = None
    mode: str = "gripper"

    def __post_init__(self) -> None:
        if self.mode not in DEPTH_MODES:
            raise InputError(
                f"depth mode: expected one of {', '.join(DEPTH_MODES)}, got {self.mode!r}"
            )
        focal = self.focal_length
        if not isinstance(focal, int | float | np.number) or not np.isfinite(focal) or focal <= 0:
            raise InputError(
                f"focal length: expected a positive number of pixels, got {self.focal_length}"
            )
        if self.gripper_depth is not None:
            check_gripper_depth(self.gripper_depth, "gripper depth")
        if self.mode == "gripper" and self.gripper_depth is None:
            raise InputError(
                "gripper depth: unknown (actions_gripper.json has neither gripper_depth nor "
                "robot_base_to_camera_transform); give it explicitly or use per-pixel depth"
            )

    def scale(self, depth: np.ndarray | None) -> float | np.ndarray:
        """``Z / f`` of Eq. 3, metres per pixel: a float, or (H, W) float32 in ``pixel`` mode.

        In ``pixel`` mode, pixels without depth (0, NaN, inf) use the gripper
        depth, or the median depth of the image when the gripper depth is
        unknown; an image without any depth falls back to the gripper depth.

        Raises
        ------
        InputError
            ``pixel`` mode, no valid depth in the image and no gripper depth.
        """
        f = float(self.focal_length)
        if self.mode == "gripper":
            return float(self.gripper_depth) / f  # type: ignore[arg-type]
        valid = None
        if depth is not None:
            depth = np.asarray(depth, dtype=np.float32)
            valid = np.isfinite(depth) & (depth > 0)
        if valid is None or not valid.any():
            if self.gripper_depth is None:
                raise InputError(
                    "depth: per-pixel depth requested but an image has no valid depth "
                    "and the gripper depth is unknown"
                )
            return float(self.gripper_depth) / f
        fill = (
            self.gripper_depth if self.gripper_depth is not None else float(np.median(depth[valid]))
        )
        return (np.where(valid, depth, np.float32(fill)) / np.float32(f)).astype(np.float32)


def metric_depth_for(
    sequence: Sequence,
    mode: str = "gripper",
    gripper_depth: float | None = None,
    focal_length: float | None = None,
) -> MetricDepth:
    """The :class:`MetricDepth` of a sequence from its metadata (explicit values win).

    Raises
    ------
    InputError
        Unknown focal length, or ``gripper`` mode with an unknown gripper depth.
    """
    f = focal_length if focal_length is not None else sequence.metadata.focal_length_px()
    if f is None:
        raise InputError(
            f"sequence {sequence.name}: focal length unknown (actions_gripper.json has neither "
            "focal_length nor camera_matrix)"
        )
    z = gripper_depth if gripper_depth is not None else sequence.gripper_depth()
    return MetricDepth(float(f), None if z is None else float(z), mode)
