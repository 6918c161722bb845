"""``actions_gripper.json``: the actions, gripper positions and camera metadata of a sequence.

Parsing validates every field (types, shapes, plausible ranges, a rigid
camera transform) and raises :class:`~cablekit.errors.FormatError` naming the
file and the problem; :func:`actions_file_dict` writes the same object back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.jsonio import finite_array, json_bool, json_int, read_json
from cablekit.sequence import (
    MAX_IMAGE_SIDE,
    MAX_SCALE_FACTOR,
    ImageCrop,
    SequenceMetadata,
    check_gripper_depth,
)

#: Largest plausible gripper or camera coordinate, metres (beyond it: a unit or file error).
MAX_COORDINATE_M = 1000.0
#: Largest action id.
MAX_ACTION_ID = 2**31 - 1
#: Tolerance on R^T R = I for a rigid transform.
RIGID_TOLERANCE = 1e-3


def _matrix(data: dict, key: str, shape: tuple[int, int], path: Path) -> np.ndarray | None:
    """``data[key]`` as a finite array of ``shape``, or None when it is absent or null."""
    if data.get(key) is None:
        return None
    return finite_array(data[key], shape, f"{path}: {key}")


def _optional_float(data: dict, key: str, path: Path) -> float | None:
    value = data.get(key)
    if value is None:
        return None
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise FormatError(f"{path}: {key} must be a number, got {value!r}") from None
    if not np.isfinite(out):
        raise FormatError(f"{path}: {key} must be finite, got {value!r}")
    return out


def _positive_float(data: dict, key: str, path: Path, maximum: float | None = None) -> float | None:
    """``data[key]`` as a positive finite number (at most ``maximum``), or None when absent."""
    value = _optional_float(data, key, path)
    if value is not None and (value <= 0 or (maximum is not None and value > maximum)):
        bound = "" if maximum is None else f" and at most {maximum:g}"
        raise FormatError(f"{path}: {key} must be positive{bound}, got {value!r}")
    return value


def _gripper_depth(data: dict, path: Path) -> float | None:
    """``gripper_depth`` (:func:`~cablekit.sequence.check_gripper_depth`), or None when absent."""
    value = _optional_float(data, "gripper_depth", path)
    if value is None:
        return None
    try:
        return check_gripper_depth(value, f"{path}: gripper_depth")
    except InputError as exc:
        raise FormatError(str(exc)) from None


def _camera_matrix(data: dict, path: Path) -> np.ndarray | None:
    """``camera_matrix``: a pinhole matrix with positive focal lengths and last row 0 0 1."""
    K = _matrix(data, "camera_matrix", (3, 3), path)
    if K is None:
        return None
    if not (K[0, 0] > 0 and K[1, 1] > 0) or not np.allclose(K[2], [0.0, 0.0, 1.0]):
        raise FormatError(
            f"{path}: camera_matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with "
            f"fx, fy > 0, got {K.tolist()}"
        )
    return K


def _rigid_transform(data: dict, key: str, path: Path) -> np.ndarray | None:
    """``data[key]`` as a rigid 4x4 transform (rotation, translation in metres), or None."""
    T = _matrix(data, key, (4, 4), path)
    if T is None:
        return None
    R = T[:3, :3]
    rigid = (
        np.allclose(T[3], [0.0, 0.0, 0.0, 1.0])
        and np.abs(R).max() <= 1.0 + RIGID_TOLERANCE  # a rotation's entries (no overflow)
        and np.allclose(R.T @ R, np.eye(3), atol=RIGID_TOLERANCE)
        and np.linalg.det(R) > 0
    )
    if not rigid:
        raise FormatError(
            f"{path}: {key} must be a rigid transform (a rotation matrix, a translation, "
            "last row 0 0 0 1)"
        )
    if np.abs(T[:3, 3]).max() > MAX_COORDINATE_M:
        raise FormatError(
            f"{path}: {key} translation must be within {MAX_COORDINATE_M:g} m, "
            f"got {T[:3, 3].tolist()}"
        )
    return T


def _action_ids(values: list, path: Path) -> np.ndarray:
    """``action_buffer`` as int64: integers >= -1 (null = -1); 0.7, "0" or true are refused."""
    return np.asarray(
        [
            -1 if a is None else json_int(a, f"{path}: action_buffer[{i}]", -1, MAX_ACTION_ID)
            for i, a in enumerate(values)
        ],
        dtype=np.int64,
    )


def _parse_crop(data: dict, path: Path) -> ImageCrop | None:
    if data.get("crop_origin") is None and data.get("crop_size") is None:
        return None
    pairs = []
    for key in ("crop_origin", "crop_size"):
        value = data.get(key)
        if not isinstance(value, list) or len(value) != 2:
            raise FormatError(
                f"{path}: crop_origin and crop_size must both be [x, y] / [w, h] pairs"
            )
        pairs.append([json_int(v, f"{path}: {key}", 0, MAX_IMAGE_SIDE) for v in value])
    (x, y), (w, h) = pairs
    scale = _positive_float(data, "scale_factor", path, MAX_SCALE_FACTOR)
    try:
        return ImageCrop((x, y), (w, h), 1.0 if scale is None else scale)
    except InputError as exc:
        raise FormatError(f"{path}: {exc}") from None


def _gripper_positions(values: list, path: Path) -> np.ndarray:
    out = np.full((len(values), 3), np.nan)
    for i, p in enumerate(values):
        if p is None:
            continue
        if not isinstance(p, list) or any(isinstance(c, bool | str) for c in p):
            raise FormatError(f"{path}: ee_point_buffer[{i}] must be [x, y, z], got {p!r}")
        try:
            out[i] = np.asarray(p, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            raise FormatError(
                f"{path}: ee_point_buffer[{i}] must be [x, y, z], got {p!r}"
            ) from None
        if np.any(np.abs(out[i]) > MAX_COORDINATE_M):
            raise FormatError(
                f"{path}: ee_point_buffer[{i}] must be within {MAX_COORDINATE_M:g} m of the "
                f"robot base, got {p!r}"
            )
    return out


@dataclass
class ActionsFile:
    """The parsed content of ``actions_gripper.json``."""

    actions: np.ndarray
    gripper_positions: np.ndarray
    camera_matrix: np.ndarray | None
    robot_base_to_camera_transform: np.ndarray | None
    gripper_depth: float | None
    focal_length: float | None
    crop: ImageCrop | None
    poor_arm_masks: bool | None


def parse_actions_file(path: Path) -> ActionsFile:
    """Parse and validate an ``actions_gripper.json`` file."""
    data = read_json(path)
    if not isinstance(data, dict):
        raise FormatError(f"{path}: expected a JSON object")
    for key in ("action_buffer", "ee_point_buffer"):
        if key not in data:
            raise FormatError(f"{path}: missing key {key!r}")
        if not isinstance(data[key], list):
            raise FormatError(f"{path}: {key} must be a list")
    actions = _action_ids(data["action_buffer"], path)
    positions = _gripper_positions(data["ee_point_buffer"], path)
    if len(positions) != len(actions):
        raise FormatError(
            f"{path}: action_buffer has {len(actions)} entries but ee_point_buffer has {len(positions)}"
        )
    bad = np.flatnonzero((actions >= 0) & ~np.isfinite(positions).all(axis=1))
    if bad.size:
        raise FormatError(
            f"{path}: ee_point_buffer[{bad[0]}] is missing during action {actions[bad[0]]}"
        )
    poor = data.get("poor_arm_masks")
    return ActionsFile(
        actions=actions,
        gripper_positions=positions,
        camera_matrix=_camera_matrix(data, path),
        robot_base_to_camera_transform=_rigid_transform(
            data, "robot_base_to_camera_transform", path
        ),
        gripper_depth=_gripper_depth(data, path),
        focal_length=_positive_float(data, "focal_length", path),
        crop=_parse_crop(data, path),
        poor_arm_masks=None if poor is None else json_bool(poor, f"{path}: poor_arm_masks"),
    )


def actions_file_dict(
    metadata: SequenceMetadata, actions: np.ndarray, gripper_positions: np.ndarray
) -> dict:
    """The JSON object of ``actions_gripper.json`` for a sequence."""
    out: dict = {
        "action_buffer": [int(a) for a in actions],
        "ee_point_buffer": [[float(c) for c in p] for p in gripper_positions],
    }
    if metadata.camera_matrix is not None:
        out["camera_matrix"] = np.asarray(metadata.camera_matrix).tolist()
    focal = metadata.focal_length_px()
    if focal is not None:
        out["focal_length"] = focal
    if metadata.robot_base_to_camera_transform is not None:
        out["robot_base_to_camera_transform"] = np.asarray(
            metadata.robot_base_to_camera_transform
        ).tolist()
    if metadata.gripper_depth is not None:
        out["gripper_depth"] = float(metadata.gripper_depth)
    if metadata.crop is not None:
        out["crop_origin"] = list(metadata.crop.origin)
        out["crop_size"] = list(metadata.crop.size)
        out["scale_factor"] = float(metadata.crop.scale_factor)
    if metadata.poor_arm_masks is not None:
        out["poor_arm_masks"] = bool(metadata.poor_arm_masks)
    return out
