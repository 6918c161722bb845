"""Grasp at the middle of the 3D spline (Sec. IV-B of the multi-view paper)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.detect.spline import BSplineCurve
from cablekit.errors import InputError


@dataclass(frozen=True)
class SplineGrasp:
    """A grasp on the cable.

    Attributes
    ----------
    position : (3,) float array
        Grasp point ``q(u)``, metres, world frame.
    axis : (3,) float array
        Unit cable tangent ``q'(u) / |q'(u)|`` at the grasp: the grasp axis.
    pose : (4, 4) float array
        Gripper-to-world pose: x along the cable axis, z the approach direction
        made perpendicular to the axis, y = z x x (the closing direction).
    u : float
        Spline parameter of the grasp.
    """

    position: np.ndarray
    axis: np.ndarray
    pose: np.ndarray
    u: float

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "u": self.u,
            "position": self.position.tolist(),
            "axis": self.axis.tolist(),
            "world_T_gripper": self.pose.tolist(),
        }


def grasp_from_spline(
    spline: BSplineCurve, u: float = 0.5, approach: np.ndarray = (0.0, 0.0, -1.0)
) -> SplineGrasp:
    """Grasp at ``q(u)`` with the spline tangent as the grasp axis (paper: ``u = 0.5``).

    Parameters
    ----------
    spline : BSplineCurve
        The 3D cable spline, metres.
    u : float
        Spline parameter in ``[0, 1]``.
    approach : (3,) float array
        Preferred approach direction of the gripper (world; default straight down);
        its component along the cable axis is removed.

    Returns
    -------
    SplineGrasp
    """
    if spline.dim != 3:
        raise InputError(f"spline: expected a 3D spline, got dimension {spline.dim}")
    if not 0.0 <= float(u) <= 1.0:
        raise InputError(f"u: expected a value in [0, 1], got {u}")
    position = spline(u)[0]
    axis = spline.tangent(u)[0]
    z = np.asarray(approach, dtype=np.float64)
    z = z - (z @ axis) * axis
    if np.linalg.norm(z) < 1e-6:
        # approach along the cable: take any perpendicular direction
        helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
        z = helper - (helper @ axis) * axis
    z /= np.linalg.norm(z)
    y = np.cross(z, axis)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([axis, y, z])
    pose[:3, 3] = position
    return SplineGrasp(position=position, axis=axis, pose=pose, u=float(u))
