"""Whether the simulated arm can execute a grasp (MCor paper, Sec. III-C and IV-V).

The paper's robot checked its proposals with MoveIt2 and an octomap; this
module stands in for that check in simulation: :func:`check_reachability`
tests the arm's workspace and a collision-free straight approach.

Reachability model (the paper used MoveIt2 with an octomap, Sec. IV-V):

* workspace: the wrist (``wrist_offset`` behind the tool centre point along
  the approach axis, as :meth:`~cablekit.sim.scene.TaskBoardScene.set_gripper`
  places it) must lie between ``min_reach`` and ``max_reach`` of the shoulder
  at every pose of the interaction (pre-grasp, grasp, both action extremes),
  and the TCP between ``min_height`` and ``max_height``;
* approach: the gripper moves straight along the approach axis (the board
  normal) from the pre-grasp pose to the grasp. Its swept volume (a box as
  wide as the open fingers, as deep as the hand, from behind the hand at the
  pre-grasp pose to the finger tips at the grasp) must be free of every other
  cable (and of the grasped cable away from the grasp), tested as distance
  queries against points sampled on the cables' centre lines inflated by
  their radii; and of the board, connectors, posts and frame, tested with
  MuJoCo ray casts (``mj_ray``) along the approach axis from a grid over the
  gripper's cross-section (flex cables are not hit by ``mj_ray`` in MuJoCo
  4.0.1, hence the distance queries for them).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cablekit.sim.interaction import Grasp, InteractionConfig
from cablekit.sim.scene import SHOULDER, STATIC_GROUP, TaskBoardScene, gripper_axes


@dataclass(frozen=True)
class ReachabilityConfig:
    """The simulated arm's workspace and gripper volume (metres).

    Parameters
    ----------
    max_reach, min_reach : float
        Allowed distance from the shoulder to the wrist (the arm's links are
        0.6 + 0.6 m; 1.1 m leaves a margin and makes the far corners of the
        board unreachable, like a real arm's workspace).
    min_height, max_height : float
        Allowed height (z) of the tool centre point.
    wrist_offset : float
        Wrist behind the TCP along the approach axis.
    half_width : float
        Half the gripper's width across the open fingers (fingers 6 cm apart,
        1.8 cm thick).
    half_depth : float
        Half the hand's extent along the cable axis.
    tip : float
        Finger tips beyond the TCP along the approach axis.
    back : float
        Back of the hand behind the TCP along the approach axis.
    clearance : float
        Extra distance required from every obstacle.
    own_cable_exclusion : float
        Arc length of the grasped cable on each side of the grasp that the
        fingers may touch (it is what they close on).
    rays : (int, int)
        Ray grid over the gripper's cross-section (across, along the cable).
    sample_spacing : float
        Spacing of the points sampled on cable centre lines.
    """

    max_reach: float = 1.1
    min_reach: float = 0.3
    min_height: float = 0.3
    max_height: float = 1.2
    wrist_offset: float = 0.12
    half_width: float = 0.048
    half_depth: float = 0.022
    tip: float = 0.012
    back: float = 0.102
    clearance: float = 0.002
    own_cable_exclusion: float = 0.05
    rays: tuple[int, int] = (5, 3)
    sample_spacing: float = 0.003


@dataclass(frozen=True)
class Reachability:
    """Outcome of :func:`check_reachability`: whether the grasp can be executed, and why not."""

    reachable: bool
    reason: str = "reachable"


def workspace_reason(
    tcp_positions: np.ndarray, approach: np.ndarray, config: ReachabilityConfig
) -> str | None:
    """Why some TCP pose lies outside the arm's workspace, or None when all are inside.

    Parameters
    ----------
    tcp_positions : (N, 3) float array
        Tool centre points the interaction visits, robot base frame, metres.
    approach : (3,) float array
        Unit approach axis (the wrist is ``wrist_offset`` behind the TCP along it).
    config : ReachabilityConfig
    """
    p = np.asarray(tcp_positions, dtype=np.float64).reshape(-1, 3)
    wrist = p - np.asarray(approach, dtype=np.float64) * config.wrist_offset
    reach = np.linalg.norm(wrist - SHOULDER, axis=1)
    if np.any(reach > config.max_reach):
        return f"out of reach ({reach.max():.3f} m > {config.max_reach} m)"
    if np.any(reach < config.min_reach):
        return f"too close to the base ({reach.min():.3f} m)"
    if np.any(p[:, 2] < config.min_height):
        return f"too low (z {p[:, 2].min():.3f} m)"
    if np.any(p[:, 2] > config.max_height):
        return f"too high (z {p[:, 2].max():.3f} m)"
    return None


def in_swept_box(
    points: np.ndarray,
    grasp_position: np.ndarray,
    axes: np.ndarray,
    travel: float,
    config: ReachabilityConfig,
    inflate: float = 0.0,
) -> np.ndarray:
    """Which points lie in the volume the gripper sweeps on its straight approach, (N,) bool.

    The box spans ``+-half_width`` across, ``+-half_depth`` along the cable and
    from ``travel + back`` behind the grasp TCP to ``tip`` beyond it along the
    approach axis, grown by ``inflate + clearance`` on every side.

    Parameters
    ----------
    points : (N, 3) float array, metres.
    grasp_position : (3,) float array
        TCP at the grasp.
    axes : (3, 3) float array
        :func:`~cablekit.sim.scene.gripper_axes`.
    travel : float
        Approach distance from the pre-grasp pose.
    config : ReachabilityConfig
    inflate : float
        Radius of the obstacle the points sample (a cable's radius).
    """
    rel = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - grasp_position) @ axes
    g = inflate + config.clearance
    return (
        (np.abs(rel[:, 0]) <= config.half_width + g)
        & (np.abs(rel[:, 1]) <= config.half_depth + g)
        & (rel[:, 2] >= -(travel + config.back) - g)
        & (rel[:, 2] <= config.tip + g)
    )


def centerline_points(
    vertices: np.ndarray, spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points every ~``spacing`` metres along a polyline and their arc length.

    Parameters
    ----------
    vertices : (V, 3) float array
        The polyline, metres.
    spacing : float
        Wanted distance between points, metres.

    Returns
    -------
    points : (M, 3) float array
    arc : (M,) float array, metres from the first vertex.
    vertex_arc : (V,) float array, arc length of every vertex, metres.
    """
    v = np.asarray(vertices, dtype=np.float64)
    seg = np.linalg.norm(np.diff(v, axis=0), axis=1)
    arc_v = np.concatenate([[0.0], np.cumsum(seg)])
    n = max(2, int(np.ceil(arc_v[-1] / max(spacing, 1e-6))) + 1)
    arc = np.linspace(0.0, arc_v[-1], n)
    pts = np.column_stack([np.interp(arc, arc_v, v[:, k]) for k in range(3)])
    return pts, arc, arc_v


def cable_collision(
    scene: TaskBoardScene, grasp: Grasp, axes: np.ndarray, travel: float, config: ReachabilityConfig
) -> int | None:
    """Index of a cable in the gripper's swept volume, or None when the approach is free.

    The grasped cable counts too, except within ``own_cable_exclusion`` of the
    grasp along it (a loop of the same cable in front of the grasp blocks it).
    """
    for binding in scene.cables:
        verts = scene.vertices(binding.index)
        pts, arc, vertex_arc = centerline_points(verts, config.sample_spacing)
        if binding.index == grasp.cable:
            at = float(vertex_arc[grasp.vertex])
            keep = np.abs(arc - at) > config.own_cable_exclusion
            pts = pts[keep]
        if len(pts) and np.any(
            in_swept_box(pts, grasp.position, axes, travel, config, binding.spec.radius)
        ):
            return binding.index
    return None


def static_collision(
    scene: TaskBoardScene, grasp: Grasp, axes: np.ndarray, travel: float, config: ReachabilityConfig
) -> str | None:
    """Name of a static geom (board, connector, post, frame) on the approach, or None.

    Rays along the approach axis start from a grid over the gripper's
    cross-section behind the hand at the pre-grasp pose (``mj_ray``); a hit
    nearer than the finger tips at the grasp is a collision. Only the static
    scene's render group (:data:`~cablekit.sim.scene.STATIC_GROUP`) is cast
    against, so the arm and gripper are not hit.
    """
    model, data = scene.model, scene.data
    length = travel + config.back + config.tip + config.clearance
    start = grasp.position - axes[:, 2] * (travel + config.back)
    groups = np.zeros(mujoco.mjNGROUP, np.uint8)
    groups[STATIC_GROUP] = 1
    nx, ny = config.rays
    geom = np.zeros(1, np.int32)
    direction = np.ascontiguousarray(axes[:, 2])
    for a in np.linspace(-config.half_width, config.half_width, max(nx, 1)):
        for b in np.linspace(-config.half_depth, config.half_depth, max(ny, 1)):
            origin = start + axes[:, 0] * a + axes[:, 1] * b
            d = mujoco.mj_ray(model, data, origin, direction, groups, 1, -1, geom)
            if 0 <= d <= length:
                name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(geom[0]))
                return name or f"geom {int(geom[0])}"
    return None


def interaction_positions(
    grasp: Grasp, approach: np.ndarray, config: InteractionConfig
) -> np.ndarray:
    """TCP positions the interaction visits: pre-grasp, grasp and both action extremes, (K, 3)."""
    g1 = np.asarray(grasp.position, dtype=np.float64)
    extremes = [g1 + s * config.amplitude * d for d in grasp.directions for s in (1.0, -1.0)]
    return np.vstack([g1 - approach * config.approach_distance, g1, *extremes])


def check_reachability(
    scene: TaskBoardScene,
    grasp: Grasp,
    config: ReachabilityConfig | None = None,
    interaction: InteractionConfig | None = None,
) -> Reachability:
    """Whether the simulated arm can execute a grasp: workspace and collision-free approach.

    Parameters
    ----------
    scene : TaskBoardScene
        In its current state; the approach axis is the scene gripper's
        (the board normal).
    grasp : Grasp
        From :func:`~cablekit.sim.interaction.grasp_at_point`.
    config : ReachabilityConfig, optional
    interaction : InteractionConfig, optional
        Approach distance and action amplitude.

    Returns
    -------
    Reachability
    """
    config = config or ReachabilityConfig()
    interaction = interaction or InteractionConfig()
    approach = np.asarray(scene.gripper.approach, dtype=np.float64)
    approach = approach / np.linalg.norm(approach)
    why = workspace_reason(interaction_positions(grasp, approach, interaction), approach, config)
    if why is not None:
        return Reachability(False, why)
    axes = gripper_axes(approach, grasp.tangent)
    travel = interaction.approach_distance
    cable = cable_collision(scene, grasp, axes, travel, config)
    if cable is not None:
        what = "the grasped cable" if cable == grasp.cable else f"cable {cable}"
        return Reachability(False, f"approach collides with {what}")
    geom = static_collision(scene, grasp, axes, travel, config)
    if geom is not None:
        return Reachability(False, f"approach collides with {geom}")
    return Reachability(True)
