"""Sequence and frame data model, action splitting and delta_g sub-sampling.

A recorded interaction is a :class:`Sequence`: per image an RGB frame, optional
depth and arm mask, the gripper position (robot base frame, metres) and the
action id (-1 = no action: approach, release, target). The last image is the
target image. Frames are loaded lazily through a loader function, so a long
sequence never has to sit in memory.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from cablekit.camera import Camera, invert_transform, principal_axis, transform_points
from cablekit.errors import InputError


@dataclass
class Frame:
    """One image of a sequence.

    Parameters
    ----------
    index : int
        Position in the sequence (the number in ``rgb_DDDDDDDD.png``).
    rgb : (H, W, 3) uint8 array
        Colour image, RGB order.
    depth : (H, W) float32 array or None
        Metric depth in metres; 0 or NaN where missing.
    arm_mask : (H, W) bool array or None
        True on the robot arm.
    gripper_position : (3,) float array
        Gripper position in the robot base frame, metres.
    action : int
        Action id, -1 when the robot is not performing an action.
    """

    index: int
    rgb: np.ndarray
    depth: np.ndarray | None = None
    arm_mask: np.ndarray | None = None
    gripper_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    action: int = -1


#: Largest flow-input ``scale_factor`` (the paper used 1.5); more would exhaust memory.
MAX_SCALE_FACTOR = 8.0
#: Largest image side or crop coordinate, pixels.
MAX_IMAGE_SIDE = 65535


@dataclass(frozen=True)
class ImageCrop:
    """The crop and scale applied to images before optical flow (CMCor ``crop_*`` keys).

    Parameters
    ----------
    origin : (x, y)
        Top-left corner of the crop in pixels.
    size : (w, h)
        Crop size in pixels.
    scale_factor : float
        The crop is resized by this factor before flow (the paper used 1.5).
    """

    origin: tuple[int, int]
    size: tuple[int, int]
    scale_factor: float = 1.0

    def __post_init__(self) -> None:
        if self.size[0] <= 0 or self.size[1] <= 0 or min(self.origin) < 0:
            raise InputError(f"crop: expected non-negative origin and positive size, got {self}")
        if max(*self.origin, *self.size) > MAX_IMAGE_SIDE:
            raise InputError(f"crop: expected coordinates of at most {MAX_IMAGE_SIDE}, got {self}")
        if not (np.isfinite(self.scale_factor) and 0 < self.scale_factor <= MAX_SCALE_FACTOR):
            raise InputError(
                f"crop scale_factor: expected a positive number of at most {MAX_SCALE_FACTOR:g}, "
                f"got {self.scale_factor}"
            )

    def slices(self) -> tuple[slice, slice]:
        """``(rows, cols)`` slices selecting the crop from a full image."""
        x, y = self.origin
        w, h = self.size
        return slice(y, y + h), slice(x, x + w)


@dataclass
class SequenceMetadata:
    """What ``actions_gripper.json`` says besides the per-image lists.

    Parameters
    ----------
    image_size : (width, height)
        Size of every image of the sequence, pixels.
    camera_matrix : (3, 3) array or None
        Colour camera intrinsics.
    robot_base_to_camera_transform : (4, 4) array or None
        Maps robot-base coordinates to camera coordinates (``camera_T_base``).
    gripper_depth : float or None
        Gripper depth in the camera frame, metres, when given directly.
    focal_length : float or None
        Focal length in pixels, when given directly.
    crop : ImageCrop or None
        Crop and scale of the flow input.
    poor_arm_masks : bool or None
        The recording's arm masks are unreliable.
    """

    image_size: tuple[int, int]
    camera_matrix: np.ndarray | None = None
    robot_base_to_camera_transform: np.ndarray | None = None
    gripper_depth: float | None = None
    focal_length: float | None = None
    crop: ImageCrop | None = None
    poor_arm_masks: bool | None = None

    def camera(self) -> Camera | None:
        """The colour camera, posed in the robot base frame when the transform is known."""
        if self.camera_matrix is None:
            return None
        pose = (
            np.eye(4)
            if self.robot_base_to_camera_transform is None
            else invert_transform(self.robot_base_to_camera_transform)
        )
        return Camera(
            self.camera_matrix, self.image_size[0], self.image_size[1], world_T_camera=pose
        )

    def focal_length_px(self) -> float | None:
        """``f`` of Eq. 3 (MCor paper): ``focal_length`` or the mean of ``fx, fy``."""
        if self.focal_length is not None:
            return float(self.focal_length)
        if self.camera_matrix is not None:
            return 0.5 * float(self.camera_matrix[0, 0] + self.camera_matrix[1, 1])
        return None


FrameLoader = Callable[[int], Frame]


@dataclass
class Sequence:
    """A recorded (or simulated) interaction, frames loaded on demand.

    Parameters
    ----------
    name : str
        Sequence name (its folder name on disk).
    actions : (N,) int array
        Action id per image, -1 = no action.
    gripper_positions : (N, 3) float array
        Gripper position per image, robot base frame, metres.
    metadata : SequenceMetadata
    load_frame : callable ``(index) -> Frame``
        Loads one frame; called lazily by indexing and iteration.
    grasped_segment : (H, W) bool array or None
        Mask of the initially grasped cable segment in the first image.
    """

    name: str
    actions: np.ndarray
    gripper_positions: np.ndarray
    metadata: SequenceMetadata
    load_frame: FrameLoader
    grasped_segment: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.actions = np.asarray(self.actions, dtype=np.int64).reshape(-1)
        self.gripper_positions = np.asarray(self.gripper_positions, dtype=np.float64)
        n = len(self.actions)
        if n == 0:
            raise InputError(f"sequence {self.name}: has no images")
        if self.gripper_positions.shape != (n, 3):
            raise InputError(
                f"sequence {self.name}: expected ({n}, 3) gripper positions, "
                f"got {self.gripper_positions.shape}"
            )

    def __len__(self) -> int:
        return len(self.actions)

    def __getitem__(self, index: int) -> Frame:
        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(f"sequence {self.name}: frame {index} out of range 0..{len(self) - 1}")
        return self.load_frame(index)

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self.load_frame(i)

    @property
    def target_index(self) -> int:
        """Index of the target image: the last one (the arm is out of view there)."""
        return len(self) - 1

    def target_frame(self) -> Frame:
        return self.load_frame(self.target_index)

    @property
    def camera(self) -> Camera | None:
        return self.metadata.camera()

    def action_ids(self) -> list[int]:
        """Action ids present, in order of first appearance (ignoring -1)."""
        seen: list[int] = []
        for a in self.actions.tolist():
            if a >= 0 and a not in seen:
                seen.append(a)
        return seen

    def action_indices(self, action: int) -> np.ndarray:
        """Image indices of one action, ascending."""
        return np.flatnonzero(self.actions == action)

    def gripper_depth(self) -> float | None:
        """Gripper depth in the camera frame, metres (see :func:`gripper_depth_in_camera`)."""
        return gripper_depth_in_camera(self.metadata, self.actions, self.gripper_positions)


#: Largest plausible gripper depth in the camera frame, metres.
MAX_GRIPPER_DEPTH_M = 100.0


def check_gripper_depth(value: float, where: str) -> float:
    """``value`` as a gripper depth in metres: finite, positive, at most :data:`MAX_GRIPPER_DEPTH_M`.

    The one range check of every gripper depth (``--gripper-depth``, ``gripper_depth``
    in ``actions_gripper.json``).

    Raises
    ------
    InputError
        Naming ``where``.
    """
    z = float(value)
    if not (math.isfinite(z) and 0.0 < z <= MAX_GRIPPER_DEPTH_M):
        raise InputError(
            f"{where}: expected a positive depth of at most {MAX_GRIPPER_DEPTH_M:g} m "
            f"(in front of the camera), got {value!r}"
        )
    return z


def gripper_depth_in_camera(
    metadata: SequenceMetadata, actions: np.ndarray, gripper_positions: np.ndarray
) -> float | None:
    """Gripper depth Z in the camera frame, the ``Z`` the paper's experiments used in Eq. 3.

    ``gripper_depth`` when given; otherwise the z of the first action sample
    transformed by ``robot_base_to_camera_transform``; None when neither is known.
    """
    if metadata.gripper_depth is not None:
        return float(metadata.gripper_depth)
    if metadata.robot_base_to_camera_transform is None:
        return None
    active = np.flatnonzero(np.asarray(actions) >= 0)
    if active.size == 0:
        return None
    p = transform_points(metadata.robot_base_to_camera_transform, gripper_positions[active[0]])
    z = float(p[0, 2])
    if not 0.0 < z <= MAX_GRIPPER_DEPTH_M:
        raise InputError(
            f"robot_base_to_camera_transform: puts the gripper at depth {z:.3f} m in the camera "
            f"frame (expected 0..{MAX_GRIPPER_DEPTH_M:g} m in front of it); check the transform "
            "or give the gripper depth explicitly"
        )
    return z


# --- actions --------------------------------------------------------------------------------


@dataclass(frozen=True)
class ActionSamples:
    """The kept samples of one action after delta_g sub-sampling.

    Parameters
    ----------
    action : int
        Action id.
    indices : (N_a,) int array
        Image indices kept, the first is the action's reference image (k = 1).
    direction : (3,) float array
        Unit action direction ``Delta_a / |Delta_a|`` in the robot base frame.
    gripper_displacement : (N_a,) float array
        ``d_g`` of Eq. 2 (MCor paper) per kept sample, metres; 0 for the first.
    """

    action: int
    indices: np.ndarray
    direction: np.ndarray
    gripper_displacement: np.ndarray

    def __len__(self) -> int:
        return len(self.indices)


def action_direction(positions: np.ndarray) -> np.ndarray:
    """First principal axis of an action's gripper positions, unit (3,).

    The sign is chosen so that the first swing is positive: of the
    displacements from the first position, the earliest one of largest
    magnitude is positive. Zero motion gives the x axis.
    """
    pts = np.asarray(positions, dtype=np.float64)
    centred = pts - pts.mean(axis=0)
    if len(pts) < 2 or not np.any(centred):
        return np.array([1.0, 0.0, 0.0])
    axis = principal_axis(pts)
    along = (pts - pts[0]) @ axis
    if along[np.argmax(np.abs(along))] < 0:
        axis = -axis
    return axis


def gripper_displacement(positions: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """Eq. 2 (MCor paper): ``d_g,k = (g_k - g_1) . Delta / |Delta|``, metres, (N,)."""
    pts = np.asarray(positions, dtype=np.float64)
    unit = np.asarray(direction, dtype=np.float64)
    norm = np.linalg.norm(unit)
    if norm == 0 or not np.isfinite(norm):
        raise InputError(
            f"action direction: expected a non-zero finite vector, got {unit.tolist()}"
        )
    return (pts - pts[0]) @ (unit / norm)


def subsample_by_displacement(displacement: np.ndarray, min_step: float = 0.001) -> np.ndarray:
    """Positions kept by delta_g sub-sampling (Sec. III, MCor paper).

    Sample 0 is always kept; a later sample is kept only when the gripper moved
    at least ``min_step`` metres along the action direction since the last
    kept one.

    Parameters
    ----------
    displacement : (N,) float array
        Gripper displacement along the action direction, metres.
    min_step : float
        ``delta_g`` in metres (Table II: 0.001).

    Returns
    -------
    (M,) int array of kept positions into ``displacement``.
    """
    if not (np.isfinite(min_step) and min_step > 0):
        raise InputError(f"delta_g: expected a positive number of metres, got {min_step}")
    d = np.asarray(displacement, dtype=np.float64).reshape(-1)
    if d.size == 0:
        return np.zeros(0, dtype=np.int64)
    kept = [0]
    last = d[0]
    for i in range(1, d.size):
        if abs(d[i] - last) >= min_step:
            kept.append(i)
            last = d[i]
    return np.asarray(kept, dtype=np.int64)


def split_actions(
    sequence: Sequence,
    min_step: float = 0.001,
    directions: dict[int, np.ndarray] | None = None,
) -> list[ActionSamples]:
    """Split a sequence by action and sub-sample each action by ``delta_g``.

    Parameters
    ----------
    sequence : Sequence
    min_step : float
        ``delta_g`` in metres (Table II: 0.001).
    directions : dict or None
        Known ``Delta_a`` per action id; otherwise the first principal axis of
        the action's gripper positions is used.

    Returns
    -------
    list of ActionSamples, in order of the actions' first appearance.
    """
    out = []
    for a in sequence.action_ids():
        idx = sequence.action_indices(a)
        pos = sequence.gripper_positions[idx]
        direction = (
            np.asarray(directions[a], dtype=np.float64)
            if directions is not None and a in directions
            else action_direction(pos)
        )
        direction = direction / np.linalg.norm(direction)
        d = gripper_displacement(pos, direction)
        keep = subsample_by_displacement(d, min_step)
        out.append(ActionSamples(a, idx[keep], direction, d[keep]))
    return out


#: Fewest kept samples an action needs for a correlation (a line fit through 2 points is exact).
MIN_ACTION_SAMPLES = 3


def unusable_actions(sequence: Sequence, plan: list[ActionSamples]) -> list[str]:
    """One line per problem that makes an action's mask empty or meaningless.

    The target (last) image inside an action (it is then compared with itself),
    an action with fewer than :data:`MIN_ACTION_SAMPLES` kept samples, and an
    action whose gripper did not move; an empty list when every action is usable.

    Parameters
    ----------
    sequence : Sequence
    plan : list of ActionSamples
        :func:`split_actions` of the sequence.
    """
    problems = []
    target_action = int(sequence.actions[sequence.target_index])
    if target_action >= 0:
        problems.append(
            f"the target image {sequence.target_index} belongs to action {target_action} "
            "(expected action -1: the target is compared with every action image)"
        )
    for samples in plan:
        positions = sequence.gripper_positions[sequence.action_indices(samples.action)]
        moved = float(np.abs(positions - positions[0]).max()) if len(positions) else 0.0
        if len(positions) > 1 and moved == 0.0:
            problems.append(
                f"action {samples.action}: the gripper does not move; its mask is empty"
            )
        elif len(samples) < MIN_ACTION_SAMPLES:
            problems.append(
                f"action {samples.action}: only {len(samples)} sample(s) kept after delta_g "
                f"sub-sampling (at least {MIN_ACTION_SAMPLES} needed); its mask is empty"
            )
    return problems


def in_memory_sequence(
    name: str,
    frames: list[Frame],
    metadata: SequenceMetadata | None = None,
    grasped_segment: np.ndarray | None = None,
) -> Sequence:
    """A :class:`Sequence` over frames already in memory (tests, simulation, streaming)."""
    if not frames:
        raise InputError(f"sequence {name}: has no frames")
    h, w = frames[0].rgb.shape[:2]
    meta = metadata if metadata is not None else SequenceMetadata(image_size=(w, h))
    return Sequence(
        name,
        np.array([f.action for f in frames]),
        np.array([f.gripper_position for f in frames], dtype=np.float64).reshape(len(frames), 3),
        meta,
        lambda i: frames[i],
        grasped_segment,
    )
