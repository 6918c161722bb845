"""The paper's interaction: approach, grasp, two actions, release, retract, target image.

Sec. IV-V of the MCor paper: the robot grasps a cable segment and performs
action 0 along the cable axis projected to the image plane and action 1
perpendicular to it (in the image plane); each action is ``K_p = 3`` periods
of ``g1 -> g1 + Delta -> g1 -> g1 - Delta -> g1`` with ``|Delta| = 0.02 m``
(Table II), recorded at 15 frames/s; then the gripper releases, retracts out
of view and the target image is taken.

:func:`record_interaction` runs the physics and stores the simulation state of
every camera frame in a :class:`Recording` (a few kB per frame); images are
rendered afterwards by replaying the states (:mod:`cablekit.sim.writer`), so
ground truth that needs the target image first can be streamed. The scene is
left in the state after the target image, so another grasp can follow on the
same scene (multi-grasp).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.sim.cables import nearest_vertex
from cablekit.sim.scene import GripperPose, TaskBoardScene


@dataclass(frozen=True)
class InteractionConfig:
    """Timing and amplitude of the interaction (defaults: Table II of the MCor paper).

    Parameters
    ----------
    amplitude : float
        ``|Delta_a|``, metres (0.02).
    periods : int
        ``K_p``, motion periods per action (3).
    frames_per_period : int
        Camera frames per period (60 at 15 fps: 4 s per period, ~400 images per sequence).
    actions : int
        Number of actions (2: along the cable, perpendicular).
    approach_frames, grasp_frames, release_frames, retract_frames : int
        Frames recorded while approaching, closing, opening and retracting.
    approach_distance : float
        The approach starts this far in front of the cable, metres.
    finger_opening : float
        Finger gap while approaching, metres.
    target_settle : float
        Seconds the cables may settle after retracting, before the target image.
    """

    amplitude: float = 0.02
    periods: int = 3
    frames_per_period: int = 60
    actions: int = 2
    approach_frames: int = 15
    grasp_frames: int = 3
    release_frames: int = 3
    retract_frames: int = 20
    approach_distance: float = 0.10
    finger_opening: float = 0.06
    target_settle: float = 1.0

    def __post_init__(self) -> None:
        if self.amplitude <= 0 or self.periods < 1 or self.frames_per_period < 4:
            raise InputError(
                "interaction: expected amplitude > 0, periods >= 1, frames_per_period >= 4"
            )
        if self.actions not in (1, 2):
            raise InputError(f"interaction actions: expected 1 or 2, got {self.actions}")
        if min(self.approach_frames, self.grasp_frames, self.release_frames) < 1:
            raise InputError("interaction: approach, grasp and release need >= 1 frame each")
        if self.retract_frames < 2:
            raise InputError("interaction retract_frames: expected >= 2")

    @property
    def frames_per_action(self) -> int:
        return self.periods * self.frames_per_period + 1

    @property
    def frame_count(self) -> int:
        """Frames of a recording (:func:`plan_interaction`'s, then the target image)."""
        return (
            self.approach_frames
            + self.grasp_frames
            + self.actions * self.frames_per_action
            + self.release_frames
            + self.retract_frames
            + 1
        )


@dataclass(frozen=True)
class Grasp:
    """A grasp on a cable vertex.

    Parameters
    ----------
    cable, vertex : int
        Cable instance id and vertex index.
    position : (3,) float array
        ``g1``, the grasp point in the robot base frame, metres.
    tangent : (3,) float array
        Unit cable axis at the grasp.
    directions : (A, 3) float array
        Unit action directions ``Delta_a / |Delta_a|`` (robot base frame).
    """

    cable: int
    vertex: int
    position: np.ndarray
    tangent: np.ndarray
    directions: np.ndarray


@dataclass
class Recording:
    """What :func:`record_interaction` produced: one simulation state per camera frame.

    Parameters
    ----------
    grasp : Grasp
    states : list of (S,) float arrays
        Full simulation state at each frame (restore with ``scene.set_state``).
    actions : (N,) int array
        Action id per frame, -1 = none (approach, grasp, release, retract, target).
    gripper_positions : (N, 3) float array
        Commanded gripper TCP per frame, robot base frame, metres.
    vertices : list of (N, V_c, 3) float arrays
        Vertex positions of each cable at each frame, metres.
    max_constraint_error : float
        Largest distance between the TCP and the grasped vertex during the actions, metres.
    warnings : dict
        MuJoCo warnings raised during the recording.
    """

    grasp: Grasp
    states: list[np.ndarray]
    actions: np.ndarray
    gripper_positions: np.ndarray
    vertices: list[np.ndarray]
    max_constraint_error: float = 0.0
    warnings: dict[str, int] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def target_index(self) -> int:
        return len(self.actions) - 1


def action_directions(tangent: np.ndarray, camera: Camera, count: int = 2) -> np.ndarray:
    """Action directions (Sec. V, MCor paper): along the cable axis projected onto the
    image plane, then perpendicular to it within the image plane.

    Parameters
    ----------
    tangent : (3,) float array
        Cable axis at the grasp, world frame.
    camera : Camera
        Its optical axis defines the image plane.
    count : int
        1 or 2 directions.

    Returns
    -------
    (count, 3) float array of unit vectors; action 0 points to increasing image
    ``u`` (or ``v`` for a vertical cable), action 1 to increasing ``v``.
    """
    R = camera.world_T_camera[:3, :3]
    forward = R[:, 2]
    t = np.asarray(tangent, float)
    along = t - forward * (t @ forward)
    if np.linalg.norm(along) < 1e-6:
        along = R[:, 0].copy()
    along /= np.linalg.norm(along)
    if along @ R[:, 0] < -1e-9 or (abs(along @ R[:, 0]) <= 1e-9 and along @ R[:, 1] < 0):
        along = -along
    perpendicular = np.cross(forward, along)
    perpendicular /= np.linalg.norm(perpendicular)
    if perpendicular @ R[:, 1] < 0:
        perpendicular = -perpendicular
    return np.stack([along, perpendicular])[:count]


def action_offsets(config: InteractionConfig) -> np.ndarray:
    """Gripper displacement along the action direction per frame of one action, metres.

    ``Delta sin(2 pi k / F)`` for ``k = 0 .. K_p F``: each period goes
    ``g1 -> g1 + Delta -> g1 -> g1 - Delta -> g1`` (Table II: ``K_p = 3``,
    ``|Delta| = 0.02``).
    """
    k = np.arange(config.frames_per_action)
    offsets = config.amplitude * np.sin(2.0 * np.pi * k / config.frames_per_period)
    offsets[np.isclose(offsets, 0.0, atol=1e-12)] = 0.0
    return offsets


def _smooth_path(start: np.ndarray, end: np.ndarray, frames: int) -> np.ndarray:
    """``frames`` positions from ``start`` (exclusive) to ``end`` (inclusive), ease in-out."""
    s = np.arange(1, frames + 1) / frames
    s = 0.5 - 0.5 * np.cos(np.pi * s)
    return start + np.outer(s, end - start)


@dataclass
class _Plan:
    """Per frame: gripper TCP, finger opening, action id, and whether the grasp is on."""

    positions: list[np.ndarray] = field(default_factory=list)
    openings: list[float] = field(default_factory=list)
    actions: list[int] = field(default_factory=list)
    grasping: list[bool] = field(default_factory=list)

    def add(self, positions: np.ndarray, opening, action: int, grasping: bool) -> None:
        openings = np.broadcast_to(np.asarray(opening, float), (len(positions),))
        for p, o in zip(positions, openings, strict=True):
            self.positions.append(np.asarray(p, float))
            self.openings.append(float(o))
            self.actions.append(int(action))
            self.grasping.append(bool(grasping))


def plan_interaction(
    scene: TaskBoardScene, grasp: Grasp, config: InteractionConfig, home: np.ndarray
) -> _Plan:
    """Per-frame gripper targets for the whole interaction (before the target frame)."""
    approach = scene.gripper.approach
    g1 = grasp.position
    pregrasp = g1 - approach * config.approach_distance
    closed = 2.0 * scene.cables[grasp.cable].spec.radius
    plan = _Plan()
    plan.add(
        np.vstack([pregrasp, _smooth_path(pregrasp, g1, config.approach_frames - 1)]),
        config.finger_opening,
        -1,
        False,
    )
    plan.add(
        np.repeat(g1[None], config.grasp_frames, axis=0),
        np.linspace(config.finger_opening, closed, config.grasp_frames),
        -1,
        True,
    )
    offsets = action_offsets(config)
    for a, direction in enumerate(grasp.directions):
        plan.add(g1 + np.outer(offsets, direction), closed, a, True)
    plan.add(
        np.repeat(g1[None], config.release_frames, axis=0),
        np.linspace(closed, config.finger_opening, config.release_frames),
        -1,
        False,
    )
    half = config.retract_frames // 2
    back = _smooth_path(g1, pregrasp, half)
    plan.add(back, config.finger_opening, -1, False)
    plan.add(_smooth_path(pregrasp, home, config.retract_frames - half), 0.0, -1, False)
    return plan


def make_grasp(scene: TaskBoardScene, cable: int, vertex: int, actions: int = 2) -> Grasp:
    """A :class:`Grasp` at the current position of a cable vertex."""
    if not 0 <= cable < len(scene.cables):
        raise InputError(f"grasp cable: expected 0..{len(scene.cables) - 1}, got {cable}")
    binding = scene.cables[cable]
    if not 0 <= vertex < binding.vertex_count or binding.pinned[vertex]:
        raise InputError(
            f"grasp vertex: expected a free vertex of cable {cable} "
            f"(0..{binding.vertex_count - 1}, not pinned), got {vertex}"
        )
    tangent = scene.tangent(cable, vertex)
    position = scene.vertices(cable)[vertex].copy()
    return Grasp(
        cable, vertex, position, tangent, action_directions(tangent, scene.camera, actions)
    )


def grasp_at_point(
    scene: TaskBoardScene, point: np.ndarray, actions: int = 2, max_distance: float = 0.03
) -> Grasp:
    """A :class:`Grasp` at the free cable vertex nearest a 3D point (robot base frame)."""
    cable, vertex, dist = nearest_vertex(scene.data, scene.cables, point)
    if dist > max_distance:
        raise InputError(
            f"grasp point {np.round(point, 3).tolist()}: nearest cable vertex is {dist:.3f} m "
            f"away (more than {max_distance} m)"
        )
    return make_grasp(scene, cable, vertex, actions)


def _run_frame(scene: TaskBoardScene, start: np.ndarray, end: np.ndarray, opening: float) -> float:
    """Step one camera frame, moving the gripper linearly from ``start`` to ``end``.

    Returns the largest TCP-to-grasped-vertex distance seen, metres (0 when not grasping).
    """
    steps = scene.config.steps_per_frame
    pose = scene.gripper
    error = 0.0
    for j in range(1, steps + 1):
        p = start + (end - start) * (j / steps)
        pose_j = GripperPose(p, pose.approach, pose.closing_normal, opening)
        scene.set_gripper(pose_j, arm=j == steps)
        scene.step(1)
        if scene.grasped is not None:
            c, v = scene.grasped
            error = max(error, float(np.linalg.norm(scene.vertices(c)[v] - p)))
    return error


def record_interaction(
    scene: TaskBoardScene, grasp: Grasp, config: InteractionConfig | None = None
) -> Recording:
    """Run the interaction on ``scene`` and record one state per camera frame.

    The gripper is moved (out of view) to the pre-grasp pose, approaches,
    grasps, performs the actions, releases and retracts to a home position out
    of view; the cables settle for ``target_settle`` seconds and the target
    frame is recorded last. ``scene`` is left in that final state.

    Parameters
    ----------
    scene : TaskBoardScene
        A settled scene (see :meth:`TaskBoardScene.settle`).
    grasp : Grasp
        From :func:`make_grasp` or :func:`grasp_at_point`.
    config : InteractionConfig

    Returns
    -------
    Recording
    """
    config = config or InteractionConfig()
    if len(grasp.directions) != config.actions:
        raise InputError(
            f"grasp: has {len(grasp.directions)} action directions, config wants {config.actions}"
        )
    home = scene.home_position()
    approach = scene.gripper.approach
    scene.release()
    scene.set_gripper(
        GripperPose(
            grasp.position - approach * config.approach_distance,
            approach,
            grasp.tangent,
            config.finger_opening,
        )
    )
    plan = plan_interaction(scene, grasp, config, home)
    states, vertices = [], []
    previous = plan.positions[0]
    max_error = 0.0
    for i, target in enumerate(plan.positions):
        if plan.grasping[i] and scene.grasped is None:
            scene.grasp(grasp.cable, grasp.vertex)
        elif not plan.grasping[i] and scene.grasped is not None:
            scene.release()
        error = _run_frame(scene, previous, target, plan.openings[i])
        if plan.actions[i] >= 0:
            max_error = max(max_error, error)
        previous = target
        scene.forward()
        states.append(scene.get_state())
        vertices.append(scene.all_vertices())
    scene.settle(config.target_settle)
    scene.forward()
    states.append(scene.get_state())
    vertices.append(scene.all_vertices())
    positions = np.vstack([*plan.positions, scene.gripper.position])
    actions = np.array([*plan.actions, -1], dtype=np.int64)
    per_cable = [np.stack([v[c] for v in vertices]) for c in range(len(scene.cables))]
    return Recording(grasp, states, actions, positions, per_cable, max_error, scene.warnings())
