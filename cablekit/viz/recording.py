"""Rerun recordings: open one (to a file or a viewer), cameras, colour maps.

Conventions of every cablekit view: the world is the robot base frame
(metres, z up); a camera entity holds its pose (``Transform3D`` from
``world_T_camera``) and a ``Pinhole`` with RDF axes (x right, y down, z
forward, as cablekit and ROS optical frames), so the images logged under it
appear in the 3D view as the camera saw them.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np

from cablekit.camera import Camera
from cablekit.errors import MissingDependencyError

APPLICATION_ID = "cablekit"


def rerun() -> Any:
    """The ``rerun`` module, or a MissingDependencyError saying what to install."""
    try:
        import rerun as rr
    except ImportError:
        raise MissingDependencyError(
            "cablekit view needs the Rerun SDK: pip install 'cablekit[viz]'"
        ) from None
    return rr


def has_display() -> bool:
    """Whether a viewer window could open (a display on Linux; always elsewhere)."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def new_recording(name: str, save: Path | None) -> Any:
    """A ``RecordingStream`` writing to ``save`` (an ``.rrd`` file) or to a spawned viewer."""
    rr = rerun()
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=name)
    if save is not None:
        rec.save(str(save))
    else:
        rec.spawn()
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def log_camera(rec: Any, entity: str, camera: Camera, static: bool = True) -> None:
    """A camera's pose and pinhole (RDF axes) at ``entity``; images go to ``entity/...``."""
    rr = rerun()
    T = camera.world_T_camera
    rec.log(entity, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=static)
    rec.log(
        entity,
        rr.Pinhole(
            image_from_camera=camera.K,
            resolution=[camera.width, camera.height],
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=0.05,
        ),
        static=static,
    )


def colormap(values: np.ndarray, vmin: float, vmax: float, name: str = "viridis") -> np.ndarray:
    """A float image as ``(H, W, 3)`` uint8 RGB through a matplotlib colour map (NaN black)."""
    v = np.asarray(values, dtype=np.float64)
    span = vmax - vmin if vmax > vmin else 1.0
    t = np.clip((v - vmin) / span, 0.0, 1.0)
    rgb = matplotlib.colormaps[name](np.nan_to_num(t))[..., :3]
    rgb[~np.isfinite(v)] = 0.0
    return np.round(rgb * 255).astype(np.uint8)


def finish(rec: Any) -> None:
    """Flush everything logged and close the sink (the ``.rrd`` gets its footer)."""
    rec.flush()
    rec.disconnect()
