"""Eye-in-hand camera trajectories (Sec. III of the multi-view paper).

``n`` camera poses between two reference poses: the position is interpolated
linearly and the orientation by spherical linear interpolation (SLERP). The
paper's two trajectories are a linear one (10 cm, fixed orientation) and a
circular one (about 90 degrees around an axis approximating the cable).
Quaternions are ``(w, x, y, z)``, unit norm; poses are camera-to-world 4x4.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cablekit.camera import Camera, check_transform, principal_axis
from cablekit.errors import InputError


def quaternion_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion ``(w, x, y, z)`` with ``w >= 0`` of a rotation matrix, (4,)."""
    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=np.float64)).as_quat()
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


def matrix_from_quaternion(q: np.ndarray) -> np.ndarray:
    """Rotation matrix of a quaternion ``(w, x, y, z)`` (normalised first), (3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q)
    if q.shape != (4,) or not np.isfinite(n) or n == 0:
        raise InputError(f"quaternion: expected 4 finite values, not all zero, got {q.tolist()}")
    w, x, y, z = q / n
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def slerp(q0: np.ndarray, q1: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions.

    ``q(t) = sin((1 - t) theta) / sin(theta) q0 + sin(t theta) / sin(theta) q1``
    with ``cos(theta) = q0 . q1``, along the shorter arc (``q1`` is negated when
    ``q0 . q1 < 0``); linear interpolation, renormalised, when ``theta`` is tiny.

    Parameters
    ----------
    q0, q1 : (4,) float arrays
        Unit quaternions ``(w, x, y, z)``.
    t : (N,) float array
        Interpolation parameters in ``[0, 1]``.

    Returns
    -------
    (N, 4) float array of unit quaternions; ``t = 0`` gives ``q0``, ``t = 1`` gives ``q1``.
    """
    q0 = np.asarray(q0, dtype=np.float64) / np.linalg.norm(q0)
    q1 = np.asarray(q1, dtype=np.float64) / np.linalg.norm(q1)
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))[:, None]
    dot = float(q0 @ q1)
    if dot < 0.0:
        q1, dot = -q1, -dot
    theta = np.arccos(min(dot, 1.0))
    if theta < 1e-8:
        q = (1.0 - t) * q0 + t * q1
    else:
        q = (np.sin((1.0 - t) * theta) * q0 + np.sin(t * theta) * q1) / np.sin(theta)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def interpolate_poses(start: np.ndarray, end: np.ndarray, n: int) -> np.ndarray:
    """``n`` poses from ``start`` to ``end``: position linear, orientation SLERP (Sec. III).

    Parameters
    ----------
    start, end : (4, 4) float arrays
        Reference camera-to-world poses.
    n : int
        Number of poses, at least 2 (both references included).

    Returns
    -------
    (n, 4, 4) float array of camera-to-world poses.
    """
    T0 = check_transform(start, "start")
    T1 = check_transform(end, "end")
    if int(n) < 2:
        raise InputError(f"n: expected at least 2 poses, got {n}")
    t = np.linspace(0.0, 1.0, int(n))
    quats = slerp(quaternion_from_matrix(T0[:3, :3]), quaternion_from_matrix(T1[:3, :3]), t)
    poses = np.tile(np.eye(4), (int(n), 1, 1))
    poses[:, :3, 3] = (1.0 - t)[:, None] * T0[:3, 3] + t[:, None] * T1[:3, 3]
    for k, q in enumerate(quats):
        poses[k, :3, :3] = matrix_from_quaternion(q)
    return poses


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world pose at ``eye`` looking at ``target`` (+z forward, y down), (4, 4).

    ``up`` is the world direction that appears upwards in the image (-y of the camera).
    """
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    if np.linalg.norm(z) == 0:
        raise InputError("look_at: eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    if np.linalg.norm(x) < 1e-9:
        raise InputError("look_at: up is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, y, z])
    T[:3, 3] = eye
    return T


def rotation_about_axis(point: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` (radians) about the line through ``point`` along ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    if np.linalg.norm(axis) == 0:
        raise InputError("axis: expected a non-zero direction")
    R = Rotation.from_rotvec(axis / np.linalg.norm(axis) * float(angle)).as_matrix()
    p = np.asarray(point, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p - R @ p
    return T


@dataclass(frozen=True)
class LinearTrajectory:
    """A straight camera path with fixed orientation (Sec. IV-C: 10 cm along robot y).

    Parameters
    ----------
    reference : (4, 4) float array
        Camera-to-world pose at the middle of the path.
    direction : (3,) float array
        World direction of travel (normalised).
    length : float
        Path length, metres (paper: 0.10).
    """

    reference: np.ndarray
    direction: np.ndarray = (0.0, 1.0, 0.0)
    length: float = 0.10

    def poses(self, n: int) -> np.ndarray:
        """``n`` poses, (n, 4, 4), via :func:`interpolate_poses`."""
        T = check_transform(self.reference, "reference")
        d = np.asarray(self.direction, dtype=np.float64)
        d = d / np.linalg.norm(d)
        start, end = T.copy(), T.copy()
        start[:3, 3] -= 0.5 * self.length * d
        end[:3, 3] += 0.5 * self.length * d
        return interpolate_poses(start, end, n)


@dataclass(frozen=True)
class CircularTrajectory:
    """A camera path on a circle around an axis that approximates the cable (Sec. IV-C).

    The reference pose is rotated about the axis from ``-angle / 2`` to ``+angle / 2``
    in ``n`` equal steps: position and orientation both follow the arc, so the
    camera keeps looking at the axis (for any angle; linear interpolation of the
    position would cut the chord).

    Parameters
    ----------
    reference : (4, 4) float array
        Camera-to-world pose at the middle of the arc.
    axis_point : (3,) float array
        A point on the rotation axis, metres.
    axis_direction : (3,) float array
        Direction of the axis (along the cable; paper: robot x).
    angle : float
        Total swept angle, radians (paper: about 90 degrees).
    """

    reference: np.ndarray
    axis_point: np.ndarray
    axis_direction: np.ndarray = (1.0, 0.0, 0.0)
    angle: float = np.pi / 2

    def poses(self, n: int) -> np.ndarray:
        """``n`` poses, (n, 4, 4)."""
        T = check_transform(self.reference, "reference")
        if int(n) < 2:
            raise InputError(f"n: expected at least 2 poses, got {n}")
        half = 0.5 * float(self.angle)
        angles = -half + np.linspace(0.0, 1.0, int(n)) * 2 * half
        return np.stack(
            [rotation_about_axis(self.axis_point, self.axis_direction, a) @ T for a in angles]
        )


def baseline_across_cable(camera: Camera, curve_points: np.ndarray) -> np.ndarray:
    """World direction, in the image plane, perpendicular to the cable seen by ``camera``, (3,).

    The paper keeps the cable roughly along robot x so that a trajectory along y
    sees the same cable section in every view; this finds that direction from
    the first view instead: the principal axis of the detected 2D cable, turned
    by 90 degrees in the image plane and rotated to the world frame. Use it as
    the ``direction`` of a :class:`LinearTrajectory` (epipolar lines then cross
    the cable at right angles).

    Parameters
    ----------
    camera : Camera
        The view's camera with its pose.
    curve_points : (N, 2) float array
        Points of the cable's 2D curve in that view, pixels.
    """
    px = np.asarray(curve_points, dtype=np.float64)
    if px.ndim != 2 or px.shape[1] != 2 or len(px) < 2:
        raise InputError(f"curve_points: expected an (N >= 2, 2) array, got shape {px.shape}")
    xy = camera.normalized_coordinates(px)
    axis = principal_axis(xy)
    across = np.array([-axis[1], axis[0], 0.0])
    return camera.world_T_camera[:3, :3] @ across
