"""Closed-loop multi-grasp exploration in simulation (Sec. III-C and V-B of the MCor paper).

The robot explores one cable at a time on a fresh task-board scene:

1. grasp the initial segment (the simulator's ``grasped_cable_00000000.png``
   stands in for the person who drew it; its 3D pose comes from
   :func:`~cablekit.grasp.segment_pose` on the depth image);
2. run both actions, write the grasp as its own CMCor sequence (with
   annotation and ground truth), segment it with MCor (Table III, beta 0.4);
3. add each action's mask as a unit vote to the cable's vote image;
4. ask :class:`~cablekit.grasp.GraspSampler` (Algorithm 1) for proposals over
   the vote image and the previous grasps until one is reachable
   (:func:`check_reachability`: the arm's workspace and a collision-free
   straight approach); unreachable proposals are recorded and blacklisted;
5. execute it and repeat, up to ``max_grasps`` grasps or until no proposal is left.

Each cable's sequences form one group of ``multigrasp_sequences.json``, as in
the real dataset. Everything the multi-grasp analysis needs is written beside
the dataset under ``exploration/`` (one JSON per cable, written last, and the
per-action MCor masks), so a run can be resumed cable by cable and analysed
again without simulating (:func:`load_exploration`).

Differences from the paper's experiment: the first grasp is chosen at random
in the middle half of the cable instead of by a person, and its segment is
taken from an image rendered with the arm parked out of view (the scene of
frame 0 without the gripper, which in simulation already waits at the
pre-grasp pose in frame 0); a proposal is executed at the free cable vertex
nearest its pose centre, so a proposal on another cable grasps that cable,
and one with no cable within ``grasp_snap`` counts as unreachable.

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

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import mujoco
import numpy as np

from cablekit.camera import Camera
from cablekit.errors import FormatError, InputError
from cablekit.flow import sequence_flow_estimator
from cablekit.flow.oracle import GROUND_TRUTH_DIR
from cablekit.grasp import (
    CableSplineConfig,
    GraspSampler,
    GraspSamplerConfig,
    SegmentPose,
    categorize_proposal,
    segment_pose,
)
from cablekit.interactive import SegmentationConfig, SessionOptions, segment_sequence
from cablekit.io import (
    ANNOTATIONS_DIR,
    BUFFERS_DIR,
    MULTIGRASP_FILE,
    atomic_path,
    read_annotation,
    read_mask,
    read_sequence,
    write_csv,
    write_image_rgb,
    write_mask,
    write_multigrasp,
)
from cablekit.sequence import Sequence
from cablekit.sim.ground_truth import grasped_segment_mask
from cablekit.sim.interaction import Grasp, InteractionConfig, grasp_at_point, record_interaction
from cablekit.sim.scene import (
    SHOULDER,
    STATIC_GROUP,
    GripperPose,
    SceneConfig,
    TaskBoardScene,
    build_scene,
    gripper_axes,
)
from cablekit.sim.textures import BACKGROUNDS
from cablekit.sim.writer import CENTERLINES_FILE, GroundTruthConfig, write_recording

#: Folder (beside ``motion_correlation_buffers``) holding the exploration records.
EXPLORATION_DIR = "exploration"
#: Split the explored sequences are annotated in.
EXPLORE_SPLIT = "test"
#: Flow estimators the loop can run MCor with.
EXPLORE_FLOWS = ("dis", "oracle")


# --- reachability ---------------------------------------------------------------------------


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


def plan_grasp(
    scene: TaskBoardScene,
    pose: SegmentPose,
    config: ExploreConfig,
) -> tuple[Grasp | None, Reachability]:
    """The executable grasp nearest a proposed pose, and whether it is reachable.

    The gripper goes to the free cable vertex nearest the pose centre (the
    fingers close on whatever cable is there, right or wrong); no vertex within
    ``config.grasp_snap`` means there is nothing to grasp.
    """
    try:
        grasp = grasp_at_point(
            scene, pose.center, config.interaction.actions, max_distance=config.grasp_snap
        )
    except InputError:
        return None, Reachability(False, "no cable at the proposed grasp")
    return grasp, check_reachability(scene, grasp, config.reach, config.interaction)


# --- configuration ------------------------------------------------------------------------------


def scaled_sampler_config(width: int, base: GraspSamplerConfig | None = None) -> GraspSamplerConfig:
    """Algorithm 1's pixel thresholds scaled from 1280 px wide images to ``width``.

    The window scales with the width, areas and the minimum number of depth
    points with its square; metric thresholds (``D_min``, 0.04 m) stay.
    """
    base = base or GraspSamplerConfig()
    s = float(width) / 1280.0
    pose = replace(base.pose, min_points=max(10, round(base.pose.min_points * s * s)))
    return replace(
        base,
        window_px=max(10, round(base.window_px * s)),
        min_area_px=max(8, round(base.min_area_px * s * s)),
        max_area_px=max(40, round(base.max_area_px * s * s)),
        retry_spacing_px=max(1, round(base.retry_spacing_px * s)),
        pose=pose,
    )


@dataclass(frozen=True)
class ExploreConfig:
    """A closed-loop exploration run.

    Parameters
    ----------
    cables : int
        Cables explored, each on its own random scene (Table VIII: 16).
    max_grasps : int
        Grasps per cable, the first one included (the paper's Fig. 6: 5).
    seed : int
        Cable ``i`` uses ``numpy.random.default_rng([seed, i])``.
    width, height : int
        Image size.
    flow : str
        ``"oracle"`` (ground-truth flow) or ``"dis"`` (OpenCV DIS on the board
        crop scaled 1.5x, as the paper cropped and scaled its flow input).
    cable_counts : tuple of int
        Cables per scene, drawn uniformly.
    interaction : InteractionConfig
        Shorter than the paper's 60 frames per period by default (20: the
        0.001 m delta_g sub-sampling keeps every frame at this rate).
    segmentation : SegmentationConfig
        MCor thresholds (Table III, beta 0.4).
    sampler : GraspSamplerConfig or None
        None: the defaults scaled to the image width (:func:`scaled_sampler_config`).
    reach : ReachabilityConfig
    ground_truth : GroundTruthConfig or None
        None: every flow file with the oracle, every 10th with DIS.
    max_proposals : int
        Proposals asked for per grasp before giving up on the cable.
    grasp_snap : float
        A proposal is executed at the nearest free cable vertex within this
        many metres of its pose centre.
    initial_tries : int
        Random initial grasps tried until one is reachable.
    """

    cables: int = 16
    max_grasps: int = 5
    seed: int = 0
    width: int = 640
    height: int = 360
    flow: str = "oracle"
    cable_counts: tuple[int, ...] = (2, 3, 4)
    interaction: InteractionConfig = field(
        default_factory=lambda: InteractionConfig(frames_per_period=20)
    )
    segmentation: SegmentationConfig = field(
        default_factory=lambda: SegmentationConfig.from_beta(0.4)
    )
    sampler: GraspSamplerConfig | None = None
    reach: ReachabilityConfig = field(default_factory=ReachabilityConfig)
    ground_truth: GroundTruthConfig | None = None
    max_proposals: int = 30
    grasp_snap: float = 0.03
    initial_tries: int = 20

    def __post_init__(self) -> None:
        if self.cables < 1:
            raise InputError(f"cables: expected at least 1, got {self.cables}")
        if self.max_grasps < 1:
            raise InputError(f"grasps: expected at least 1, got {self.max_grasps}")
        if self.flow not in EXPLORE_FLOWS:
            raise InputError(f"flow: expected one of {', '.join(EXPLORE_FLOWS)}, got {self.flow!r}")
        if not self.cable_counts or min(self.cable_counts) < 1 or max(self.cable_counts) > 6:
            raise InputError(f"cable_counts: expected values in 1..6, got {self.cable_counts}")
        if self.max_proposals < 1:
            raise InputError(f"max_proposals: expected at least 1, got {self.max_proposals}")

    def sampler_config(self) -> GraspSamplerConfig:
        return self.sampler if self.sampler is not None else scaled_sampler_config(self.width)

    def ground_truth_config(self) -> GroundTruthConfig:
        if self.ground_truth is not None:
            return self.ground_truth
        return GroundTruthConfig(flow_every=1 if self.flow == "oracle" else 10)

    def fingerprint(self) -> dict:
        """What a cable's result depends on (a resumed run reuses a cable only when it matches)."""
        d = asdict(self)
        d.pop("cables")
        return json.loads(json.dumps(d, default=str))


def cable_scene_config(config: ExploreConfig, index: int, rng: np.random.Generator) -> SceneConfig:
    """Scene of the ``index``-th explored cable: hoses on the board for even, ropes on the frame
    for odd indices, backgrounds in turn, a random number of cables."""
    return SceneConfig(
        width=config.width,
        height=config.height,
        background=BACKGROUNDS[(index // 2) % len(BACKGROUNDS)],
        mount="board" if index % 2 == 0 else "frame",
        cable_count=int(rng.choice(config.cable_counts)),
    )


# --- records ------------------------------------------------------------------------------------


@dataclass
class GraspRecord:
    """One executed grasp (one CMCor sequence).

    Attributes
    ----------
    sequence : str
        Sequence name.
    source : str
        ``"initial"`` (the drawn segment) or ``"proposal"``.
    cable, vertex : int
        Ground truth: the cable and vertex the fingers closed on.
    position : list of 3 floats
        TCP at the grasp, robot base frame, metres.
    aim : list of 3 floats
        The segment pose centre the robot aimed at (its "previous grasp" point).
    pixel : list of 2 floats
        ``(u, v)`` of ``aim`` in the image.
    """

    sequence: str
    source: str
    cable: int
    vertex: int
    position: list[float]
    aim: list[float]
    pixel: list[float]


@dataclass
class ProposalRecord:
    """One grasp proposal of Algorithm 1 and what became of it (Table VII).

    Attributes
    ----------
    step : int
        Number of grasps executed before it was proposed.
    pixel : list of 2 ints
        ``(u, v)`` of the sampled pixel.
    bbox : list of 4 ints
        ``(x, y, w, h)`` of the segment.
    vote_level : int
    center, axis : list of 3 floats
        Its pose (robot base frame).
    reachable : bool
    reason : str
        Why it is not reachable ("reachable" otherwise).
    category : str
        :class:`~cablekit.grasp.ProposalCategory` value from ground truth.
    executed : bool
    mask_file : str
        The segment mask (cropped to ``bbox``), relative to the cable's folder.
    """

    step: int
    pixel: list[int]
    bbox: list[int]
    vote_level: int
    center: list[float]
    axis: list[float]
    reachable: bool
    reason: str
    category: str
    executed: bool
    mask_file: str


@dataclass
class CableExploration:
    """Everything recorded while exploring one cable.

    Attributes
    ----------
    name : str
        Group name (sequences are ``<name>_g<k>``).
    index : int
        Cable number in the run.
    kind : str
        ``"hose"`` or ``"rope"``.
    target_cable : int
        Instance id of the explored cable in its scene.
    scene : dict
        Background, mount, number of cables.
    grasps : list of GraspRecord
    proposals : list of ProposalRecord
    stop_reason : str
        Why exploration ended.
    config : dict
        :meth:`ExploreConfig.fingerprint`.
    """

    name: str
    index: int
    kind: str
    target_cable: int
    scene: dict
    grasps: list[GraspRecord] = field(default_factory=list)
    proposals: list[ProposalRecord] = field(default_factory=list)
    stop_reason: str = ""
    config: dict = field(default_factory=dict)

    @property
    def sequences(self) -> list[str]:
        return [g.sequence for g in self.grasps]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> CableExploration:
        d = dict(data)
        d.pop("true_endpoints", None)  # written by earlier versions, recomputed by the report
        d["grasps"] = [GraspRecord(**g) for g in d.get("grasps", [])]
        d["proposals"] = [ProposalRecord(**p) for p in d.get("proposals", [])]
        return cls(**d)


def action_mask_file(sequence: str, action: int) -> str:
    """File name of one action's MCor mask inside a cable's exploration folder."""
    return f"{sequence}_mcor_action{action}.png"


# --- the loop -----------------------------------------------------------------------------------


def park_arm(scene: TaskBoardScene) -> None:
    """Move the gripper to a home position out of view (nothing grasped)."""
    scene.release()
    scene.set_gripper(GripperPose(scene.home_position()))
    mujoco.mj_forward(scene.model, scene.data)


def initial_grasp(
    scene: TaskBoardScene,
    target: int,
    config: ExploreConfig,
    rng: np.random.Generator,
) -> tuple[Grasp, SegmentPose] | None:
    """The first grasp: a drawn segment of the target cable, its pose, and the grasp at it.

    A random free vertex in the middle half of the cable is taken as the
    person's choice; the segment is the cable's visible pixels within
    ``segment_radius`` of it (what the simulator writes as
    ``grasped_cable_00000000.png``); its pose (:func:`segment_pose` on the
    depth image) is where the robot grasps. Tried until reachable.
    """
    park_arm(scene)
    images = scene.render()
    binding = scene.cables[target]
    n = binding.vertex_count
    free = [v for v in range(n // 4, n - n // 4) if not binding.pinned[v]]
    radius = config.ground_truth_config().segment_radius
    pose_cfg = config.sampler_config().pose
    for vertex in rng.permutation(free)[: config.initial_tries].tolist():
        point = scene.vertices(target)[vertex]
        mask = grasped_segment_mask(images, scene.camera, target, point, radius)
        pose = segment_pose(mask, images.depth, scene.camera, rng, pose_cfg)
        if pose is None:
            continue
        grasp, reach = plan_grasp(scene, pose, config)
        if grasp is not None and grasp.cable == target and reach.reachable:
            return grasp, pose
    return None


def _instance_labels(scene: TaskBoardScene) -> np.ndarray:
    """Ground-truth labels of the current state, 0 = background, cable ``i`` -> ``i + 1``."""
    images = scene.render()
    return (images.cable_ids + 1).astype(np.int32)


@dataclass
class _Paths:
    root: Path
    name: str

    @property
    def buffers(self) -> Path:
        return self.root / BUFFERS_DIR

    @property
    def folder(self) -> Path:
        return self.root / EXPLORATION_DIR / self.name

    @property
    def record(self) -> Path:
        return self.root / EXPLORATION_DIR / f"{self.name}.json"


def execute_grasp(
    scene: TaskBoardScene, grasp: Grasp, paths: _Paths, sequence: str, config: ExploreConfig
) -> tuple[list[np.ndarray], np.ndarray]:
    """Record one grasp, write it as a CMCor sequence, segment it with MCor.

    Returns
    -------
    masks : list of (H, W) bool arrays, one MCor mask per action (also written
        to the cable's exploration folder).
    depth : (H, W) float32 array, the target image's depth as written (metres).
    """
    recording = record_interaction(scene, grasp, config.interaction)
    directory = paths.buffers / sequence
    write_recording(
        directory,
        scene,
        recording,
        config.ground_truth_config(),
        annotation=(paths.root, EXPLORE_SPLIT),
    )
    seq = read_sequence(directory)
    flow = sequence_flow_estimator(config.flow, directory, seq.metadata.crop)
    result = segment_sequence(seq, flow, config.segmentation, options=SessionOptions())
    masks = result.masks("mcor", config.segmentation)
    paths.folder.mkdir(parents=True, exist_ok=True)
    for a, m in enumerate(masks):
        write_mask(paths.folder / action_mask_file(sequence, a), m)
    depth = seq.target_frame().depth
    return masks, depth


def _grasp_record(
    scene: TaskBoardScene, sequence: str, source: str, grasp: Grasp, pose
) -> GraspRecord:
    uv, _ = scene.camera.project(np.asarray(pose.center)[None])
    return GraspRecord(
        sequence=sequence,
        source=source,
        cable=int(grasp.cable),
        vertex=int(grasp.vertex),
        position=[float(x) for x in grasp.position],
        aim=[float(x) for x in pose.center],
        pixel=[float(x) for x in uv[0]],
    )


def _scene_with_initial_grasp(
    config: ExploreConfig, index: int, rng: np.random.Generator, attempts: int = 5
) -> tuple[SceneConfig, TaskBoardScene, int, tuple[Grasp, SegmentPose]]:
    """A settled scene, the explored cable and its reachable initial grasp.

    The cable is drawn at random; when none of its tried segments is reachable
    the scene's other cables are tried, then a new scene is drawn (same ``rng``,
    so the result stays reproducible).
    """
    for _ in range(attempts):
        scene_cfg = cable_scene_config(config, index, rng)
        scene = build_scene(scene_cfg, rng)
        scene.settle()
        for target in rng.permutation(len(scene.cables)).tolist():
            first = initial_grasp(scene, int(target), config, rng)
            if first is not None:
                return scene_cfg, scene, int(target), first
        scene.close()
    raise InputError(
        f"cable {index}: no reachable initial grasp in {attempts} scenes "
        f"(image {config.width}x{config.height} may be too small for segment poses)"
    )


@dataclass
class _CableState:
    """What the loop carries from grasp to grasp on one cable.

    ``votes`` (H, W) uint16 counts the MCor masks per pixel; ``blacklist`` (H, W) bool
    marks the segments of unreachable proposals.
    """

    record: CableExploration
    paths: _Paths
    votes: np.ndarray
    blacklist: np.ndarray


def propose_reachable(
    scene: TaskBoardScene,
    state: _CableState,
    depth: np.ndarray,
    config: ExploreConfig,
    rng: np.random.Generator,
    step: int,
) -> tuple[tuple[Grasp, SegmentPose] | None, str]:
    """Ask Algorithm 1 for proposals until one is reachable; record every proposal.

    Each proposal is categorised against the ground truth of the current
    (target) state (Table VII) and its segment saved; an unreachable one is
    blacklisted for the rest of the cable's exploration.

    Returns
    -------
    ((grasp, pose) or None, why nothing was chosen: "no proposal left" or "proposal limit")
    """
    record, paths = state.record, state.paths
    labels = _instance_labels(scene)
    previous = np.array([g.aim for g in record.grasps])
    sampler = GraspSampler(
        state.votes, depth, scene.camera, previous, config.sampler_config(), rng, state.blacklist
    )
    for _ in range(config.max_proposals):
        proposal = sampler.next_proposal()
        if proposal is None:
            return None, "no proposal left"
        segment = proposal.full_mask(state.votes.shape)
        planned, reach = plan_grasp(scene, proposal.pose, config)
        category = categorize_proposal(segment, reach.reachable, labels, record.target_cable + 1)
        mask_file = f"proposal_{len(record.proposals):03d}.png"
        write_mask(paths.folder / mask_file, proposal.mask)
        record.proposals.append(
            ProposalRecord(
                step=step,
                pixel=[int(proposal.pixel[0]), int(proposal.pixel[1])],
                bbox=[int(x) for x in proposal.bbox],
                vote_level=int(proposal.vote_level),
                center=[float(x) for x in proposal.pose.center],
                axis=[float(x) for x in proposal.pose.axis],
                reachable=bool(reach.reachable),
                reason=reach.reason,
                category=category.value,
                executed=bool(reach.reachable),
                mask_file=mask_file,
            )
        )
        if reach.reachable and planned is not None:
            return (planned, proposal.pose), ""
        state.blacklist |= segment
    return None, "proposal limit"


def remove_cable_outputs(paths: _Paths) -> None:
    """Delete what an earlier run wrote for a cable (its record, masks, sequences, annotations)."""
    import shutil

    paths.record.unlink(missing_ok=True)
    shutil.rmtree(paths.folder, ignore_errors=True)
    for folder in (paths.buffers, paths.root / ANNOTATIONS_DIR / EXPLORE_SPLIT):
        if folder.is_dir():
            for d in folder.glob(f"{paths.name}_g*"):
                shutil.rmtree(d, ignore_errors=True)


def explore_cable(
    root: Path,
    index: int,
    config: ExploreConfig,
    progress: Callable[[str], None] | None = None,
) -> CableExploration:
    """Explore one cable on its own scene (the closed loop of the module docstring).

    Parameters
    ----------
    root : Path
        Dataset root (``motion_correlation_buffers/`` etc. are created there).
    index : int
        Cable number; fixes its scene and random choices with ``config.seed``.
    config : ExploreConfig
    progress : callable, optional
        Called with a short message after each grasp.

    Returns
    -------
    CableExploration (also written to ``exploration/<name>.json``, last).
    """
    rng = np.random.default_rng([config.seed, index])
    paths = _Paths(Path(root), f"cable{index:03d}")
    remove_cable_outputs(paths)
    scene_cfg, scene, target, first = _scene_with_initial_grasp(config, index, rng)
    try:
        record = CableExploration(
            name=paths.name,
            index=index,
            kind="hose" if scene_cfg.mount == "board" else "rope",
            target_cable=target,
            scene={
                "background": scene_cfg.background,
                "mount": scene_cfg.mount,
                "cable_count": scene_cfg.cable_count,
            },
            config=config.fingerprint(),
        )
        grasp, pose = first
        source = "initial"
        shape = (config.height, config.width)
        state = _CableState(record, paths, np.zeros(shape, np.uint16), np.zeros(shape, bool))
        for step in range(config.max_grasps):
            sequence = f"{paths.name}_g{step}"
            masks, depth = execute_grasp(scene, grasp, paths, sequence, config)
            record.grasps.append(_grasp_record(scene, sequence, source, grasp, pose))
            for m in masks:
                state.votes += m
            if progress is not None:
                progress(f"{sequence}: {int(np.count_nonzero(state.votes))} px voted")
            if step == config.max_grasps - 1:
                record.stop_reason = "grasp limit"
                break
            chosen, why = propose_reachable(scene, state, depth, config, rng, step + 1)
            if chosen is None:
                record.stop_reason = why
                break
            grasp, pose = chosen
            source = "proposal"
        with atomic_path(paths.record) as tmp:
            tmp.write_text(json.dumps(record.to_dict(), indent=1))
        return record
    finally:
        scene.close()


def load_cable_record(path: Path) -> CableExploration:
    """Read one ``exploration/<name>.json``."""
    try:
        return CableExploration.from_dict(json.loads(Path(path).read_text()))
    except (OSError, json.JSONDecodeError, TypeError, KeyError) as exc:
        raise FormatError(f"{path}: not an exploration record ({exc})") from None


def explore(
    root: Path,
    config: ExploreConfig,
    progress: Callable[[int, str], None] | None = None,
    resume: bool = True,
) -> list[CableExploration]:
    """Explore ``config.cables`` cables into a dataset folder; write ``multigrasp_sequences.json``.

    Parameters
    ----------
    root : Path
        Output dataset root.
    config : ExploreConfig
    progress : callable, optional
        ``progress(cables_done, message)``.
    resume : bool
        Reuse cables whose record exists with the same configuration.

    Returns
    -------
    list of CableExploration, in cable order.
    """
    root = Path(root)
    (root / EXPLORATION_DIR).mkdir(parents=True, exist_ok=True)
    fingerprint = config.fingerprint()
    records = []
    for i in range(config.cables):
        path = _Paths(root, f"cable{i:03d}").record
        record = None
        if resume and path.is_file():
            old = load_cable_record(path)
            if old.config == fingerprint:
                record = old
        if record is None:
            record = explore_cable(
                root,
                i,
                config,
                None if progress is None else (lambda msg, i=i: progress(i, msg)),
            )
        records.append(record)
        write_multigrasp(root / MULTIGRASP_FILE, [r.sequences for r in records])
        if progress is not None:
            progress(i + 1, f"{record.name}: {len(record.grasps)} grasps, {record.stop_reason}")
    return records


def load_exploration(root: Path) -> list[CableExploration]:
    """The cable records of a finished (or partial) exploration folder, in cable order."""
    folder = Path(root) / EXPLORATION_DIR
    if not folder.is_dir():
        raise FormatError(f"{root}: no {EXPLORATION_DIR}/ folder (not an exploration output)")
    return [load_cable_record(p) for p in sorted(folder.glob("cable*.json"))]


# --- the multi-grasp report -----------------------------------------------------------------


@dataclass(frozen=True)
class ReportConfig:
    """How :func:`write_exploration_report` scores and draws an exploration.

    Parameters
    ----------
    beta : float
        F-beta weight (the paper's multi-grasp results: 0.4).
    curve_threshold : int
        Action threshold of the Fig. 5 curve (2).
    min_spline_grasps : int
        Cables with at least this many grasps get the endpoint check (3).
    endpoint_tolerance : float
        A spline end matches a true endpoint within this many metres (converted
        to pixels at the endpoint's depth).
    spline : CableSplineConfig
    register : bool
        Also score the vote images with every earlier grasp's masks registered
        into the latest target image (OpenCV DIS flow between the two target
        images, MEDIUM preset at 2x): the cables, ropes especially, settle a
        pixel or two differently after every grasp, so plain votes of earlier
        grasps land beside the cable of the latest image.
    """

    beta: float = 0.4
    curve_threshold: int = 2
    min_spline_grasps: int = 3
    endpoint_tolerance: float = 0.05
    spline: CableSplineConfig = field(default_factory=CableSplineConfig)
    register: bool = True


def _record_sequences(root: Path, record: CableExploration) -> list[Sequence]:
    """The sequences of a cable's grasps, in order."""
    return [read_sequence(Path(root) / BUFFERS_DIR / s) for s in record.sequences]


def _true_ends(
    root: Path, record: CableExploration, camera: Camera, tolerance: float
) -> tuple[np.ndarray, float]:
    """The explored cable's end vertices in the last target image and the tolerance in pixels.

    Parameters
    ----------
    root : Path
        Dataset root.
    record : CableExploration
    camera : Camera
        The last sequence's camera.
    tolerance : float
        Endpoint tolerance, metres.

    Returns
    -------
    ends : (2, 2) float array, ``(u, v)`` pixels.
    tolerance_px : float, ``tolerance`` at the ends' mean depth, pixels.
    """
    path = Path(root) / BUFFERS_DIR / record.sequences[-1] / GROUND_TRUTH_DIR / CENTERLINES_FILE
    try:
        data = json.loads(path.read_text())
        verts = np.asarray(data["cables"][record.target_cable]["target"], dtype=np.float64)
    except (OSError, json.JSONDecodeError, KeyError, IndexError) as exc:
        raise FormatError(f"{path}: cannot read the cable's centre line ({exc})") from None
    uv, z = camera.project(verts[[0, -1]])
    return uv, float(camera.focal_length * tolerance / max(float(np.mean(z)), 1e-6))


def load_multigrasp_cable(
    root: Path,
    record: CableExploration,
    config: ReportConfig | None = None,
    camera: Camera | None = None,
):
    """A :class:`~cablekit.evaluate.multigrasp.MultiGraspCable` from an exploration's files.

    ``camera`` is the last sequence's camera (read from that sequence when None).
    """
    from cablekit.evaluate.multigrasp import MultiGraspCable

    config = config or ReportConfig()
    if camera is None:
        camera = _record_sequences(root, record)[-1].camera
    folder = Path(root) / EXPLORATION_DIR / record.name
    masks, truths = [], []
    for seq in record.sequences:
        files = sorted(folder.glob(f"{seq}_mcor_action*.png"))
        if not files:
            raise FormatError(f"{folder}: no MCor masks of {seq}")
        masks.append([read_mask(f) for f in files])
        annotation = read_annotation(Path(root), seq)
        if annotation is None:
            raise FormatError(f"{root}: sequence {seq} has no annotation")
        truths.append(annotation.mask)
    ends, tol = _true_ends(root, record, camera, config.endpoint_tolerance)
    return MultiGraspCable(
        record.name,
        record.kind,
        masks,
        truths,
        [p.category for p in record.proposals],
        ends,
        tol,
    )


def aligned_vote_images(
    targets: list[np.ndarray], action_masks: list[list[np.ndarray]], flow
) -> list[np.ndarray]:
    """Vote image after each grasp with the earlier grasps' masks registered into its target.

    Parameters
    ----------
    targets : list of (H, W, 3) uint8 arrays
        Target image of every grasp, in order.
    action_masks : list of lists of (H, W) bool arrays
        MCor masks of every action of every grasp, each in its grasp's target frame.
    flow : FlowEstimator
        ``flow(target, image)`` from one target image to an earlier one.

    Returns
    -------
    list of (H, W) uint16 arrays, one per grasp.
    """
    from cablekit.evaluate.multigrasp import warp_mask

    out = []
    for g, target in enumerate(targets):
        votes = np.zeros(target.shape[:2], np.uint16)
        for k in range(g + 1):
            f = None if k == g else flow(target, targets[k])
            for m in action_masks[k]:
                votes += m if f is None else warp_mask(m, f)
        out.append(votes)
    return out


def _target_images(sequences: list[Sequence], every: bool) -> list[np.ndarray]:
    """Target RGB images, (H, W, 3) uint8, of every sequence or only of the first and last."""
    chosen = sequences if every else [sequences[0], sequences[-1]]
    return [s.target_frame().rgb for s in chosen]


def _proposal_objects(root: Path, record: CableExploration) -> list:
    from cablekit.grasp import GraspProposal

    folder = Path(root) / EXPLORATION_DIR / record.name
    out = []
    for p in record.proposals:
        pose = SegmentPose(np.asarray(p.center), np.asarray(p.axis), 0)
        out.append(
            GraspProposal(
                (p.pixel[0], p.pixel[1]),
                tuple(p.bbox),
                read_mask(folder / p.mask_file),
                pose,
                p.vote_level,
                float("nan"),
                float("nan"),
                float("nan"),
            )
        )
    return out


def multigrasp_picture(
    root: Path,
    record: CableExploration,
    cable,
    check,
    first_target: np.ndarray,
    last_target: np.ndarray,
) -> np.ndarray:
    """Fig. 6-like picture: votes after the first grasp | after all grasps, with the
    proposals (yellow, numbered), grasps (white +), the >= 2-vote spline (red) and the
    true endpoints (magenta circles).

    ``first_target`` and ``last_target`` are the (H, W, 3) uint8 target images of the
    first and last grasp. Returns (H, 2 W, 3) uint8 RGB.
    """
    import cv2

    from cablekit.grasp import draw_multigrasp

    pixels = np.array([g.pixel for g in record.grasps])
    left = draw_multigrasp(first_target, cable.votes(1), pixels[:1])
    right = draw_multigrasp(
        last_target,
        cable.votes(),
        pixels,
        _proposal_objects(root, record),
        None if check is None else check.spline,
    )
    if cable.true_endpoints is not None:
        for u, v in np.asarray(cable.true_endpoints):
            cv2.circle(right, (round(u), round(v)), 7, (255, 0, 255), 2)
    label = f"{cable.n_grasps} grasp{'s' if cable.n_grasps != 1 else ''}"
    for img, text in ((left, "1 grasp"), (right, label)):
        cv2.putText(img, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 255), 2)
    return np.hstack([left, right])


def _metrics_dict(m) -> dict:
    return {k: round(float(v), 4) for k, v in m.as_dict().items()}


def write_exploration_report(
    root: Path, report_dir: Path, config: ReportConfig | None = None
) -> dict:
    """Score an exploration folder and write its report section.

    Writes ``multigrasp.md`` (Tables VII and VIII analogues, the Fig. 5 data,
    the spline endpoint count, with the paper's values), ``table_vii.csv``,
    ``table_viii.csv``, ``fig5_grasps.csv``, ``fig5_grasps.png``,
    ``fig6_<cable>.png`` per cable and ``multigrasp.json`` (the summary).

    Returns
    -------
    dict, the summary also written to ``multigrasp.json``.
    """
    from cablekit.evaluate import multigrasp as mg

    config = config or ReportConfig()
    root, report_dir = Path(root), Path(report_dir)
    records = [r for r in load_exploration(root) if r.grasps]
    if not records:
        raise FormatError(f"{root}: no explored cable with a grasp")
    sequences = [_record_sequences(root, r) for r in records]
    cables = [
        load_multigrasp_cable(root, r, config, seqs[-1].camera)
        for r, seqs in zip(records, sequences, strict=True)
    ]
    targets = [_target_images(seqs, config.register) for seqs in sequences]
    report_dir.mkdir(parents=True, exist_ok=True)
    counts = mg.table_vii(cables)
    rows = mg.table_viii(cables, config.beta)
    curve = mg.grasp_curve(cables, config.curve_threshold, config.beta)
    rows_reg, curve_reg = [], []
    if config.register:
        from cablekit.flow import make_flow_estimator

        flow = make_flow_estimator("dis", preset="medium", upscale=2.0)
        registered = [
            replace(c, aligned_votes=aligned_vote_images(t, c.action_masks, flow))
            for c, t in zip(cables, targets, strict=True)
        ]
        rows_reg = mg.table_viii(registered, config.beta)
        curve_reg = mg.grasp_curve(registered, config.curve_threshold, config.beta)
        write_csv(report_dir / "table_viii_registered.csv", mg.table_viii_csv_rows(rows_reg))
        write_csv(report_dir / "fig5_grasps_registered.csv", mg.grasp_curve_csv_rows(curve_reg))
    checks = {c.name: c for c in mg.spline_checks(cables, config.min_spline_grasps, config.spline)}
    pictures = []
    for record, cable, images in zip(records, cables, targets, strict=True):
        name = f"fig6_{record.name}.png"
        picture = multigrasp_picture(
            root, record, cable, checks.get(record.name), images[0], images[-1]
        )
        write_image_rgb(report_dir / name, picture)
        pictures.append(name)
    fig = mg.grasp_curve_figure(curve, config.curve_threshold)
    with atomic_path(report_dir / "fig5_grasps.png") as tmp:
        fig.savefig(tmp, format="png")
    write_csv(report_dir / "table_vii.csv", mg.table_vii_csv_rows(counts))
    write_csv(report_dir / "table_viii.csv", mg.table_viii_csv_rows(rows))
    write_csv(report_dir / "fig5_grasps.csv", mg.grasp_curve_csv_rows(curve))
    reasons: dict[str, int] = {}
    for r in records:
        for p in r.proposals:
            if not p.reachable:
                key = p.reason.split(" (")[0]
                reasons[key] = reasons.get(key, 0) + 1
    first_all = {(r.grasps, r.threshold): r.metrics for r in rows}
    summary = {
        "cables": len(cables),
        "hoses": sum(c.kind == "hose" for c in cables),
        "ropes": sum(c.kind == "rope" for c in cables),
        "grasps": sum(c.n_grasps for c in cables),
        "grasps_per_cable": [c.n_grasps for c in cables],
        "stop_reasons": [r.stop_reason for r in records],
        "unreachable_reasons": reasons,
        "table_vii": {k: asdict(v) for k, v in counts.items()},
        "table_viii": [
            {"grasps": r.grasps, "threshold": r.threshold, **_metrics_dict(r.metrics)} for r in rows
        ],
        "fig5": [
            {"grasps": p.grasps, "n_reached": p.n_reached, **_metrics_dict(p.carried)}
            for p in curve
        ],
        "spline": {
            "matched": sum(c.matched for c in checks.values()),
            "matched_at_twice_tolerance": sum(
                bool(c.end_error_px <= 2.0 * c.tolerance_px) for c in checks.values()
            ),
            "tolerance_m": config.endpoint_tolerance,
            "checked": len(checks),
            "cables": {n: bool(c.matched) for n, c in checks.items()},
        },
        "table_viii_registered": [
            {"grasps": r.grasps, "threshold": r.threshold, **_metrics_dict(r.metrics)}
            for r in rows_reg
        ],
        "fig5_registered": [
            {"grasps": p.grasps, "n_reached": p.n_reached, **_metrics_dict(p.carried)}
            for p in curve_reg
        ],
        "recall_rises": bool(curve[-1].carried.recall > curve[0].carried.recall),
        "precision_holds": bool(curve[-1].carried.precision >= curve[0].carried.precision - 0.05),
        "all_vs_first_f_beta": [
            round(first_all[("first", 1)].f_beta, 4),
            round(first_all[("all", 2)].f_beta, 4),
        ],
        "pictures": pictures,
        "config": records[0].config,
    }
    text = [
        "## Closed-loop multi-grasp exploration (simulation)",
        "",
        f"{summary['cables']} cables ({summary['hoses']} hoses, {summary['ropes']} ropes), "
        f"{summary['grasps']} grasps; MCor with `{records[0].config.get('flow')}` flow at "
        f"{records[0].config.get('width')}x{records[0].config.get('height')}. "
        "Paper values (MCor paper, Tables VII, VIII) in parentheses.",
        "",
        "### Grasp proposals (Table VII)",
        "",
        mg.table_vii_markdown(counts),
        "",
        "Unreachable proposals by reason: "
        + (", ".join(f"{k}: {v}" for k, v in sorted(reasons.items())) or "none")
        + ".",
        "",
        "### Segmentation from multiple grasps (Table VIII)",
        "",
        mg.table_viii_markdown(rows),
        "",
        f"### Mean performance against the number of grasps (Fig. 5, action thr. "
        f"{config.curve_threshold})",
        "",
        mg.grasp_curve_markdown(curve),
        "",
        "![Fig. 5 analogue](fig5_grasps.png)",
        "",
        f"Recall rises with more grasps: **{'yes' if summary['recall_rises'] else 'no'}**; "
        f"precision holds (within 0.05): **{'yes' if summary['precision_holds'] else 'no'}**.",
        "",
        *(
            [
                "### The same with votes registered into the latest target image",
                "",
                "Every earlier grasp's masks warped into grasp g's target image with OpenCV DIS "
                "flow between the two target images (not in the paper, which adds the votes "
                "as they are).",
                "",
                mg.table_viii_markdown(rows_reg),
                "",
                mg.grasp_curve_markdown(curve_reg),
                "",
            ]
            if rows_reg
            else []
        ),
        "Table VIII precision counts an empty prediction as 0 (cablekit's rule): a cable "
        "explored with a single grasp has no pixel with 3 or 4 votes, which lowers the "
        "precision of the @ 3 and @ 4 rows.",
        "",
        "### Cable spline and endpoints (Fig. 6)",
        "",
        mg.spline_markdown(list(checks.values())),
        "",
        "Pictures (left: votes after the first grasp; right: after all grasps, proposals in "
        "yellow, grasps as white +, the spline in red, true endpoints as magenta circles):",
        "",
        *[f"- [{p}]({p})" for p in pictures],
        "",
    ]
    with atomic_path(report_dir / "multigrasp.md") as tmp:
        tmp.write_text("\n".join(text))
    with atomic_path(report_dir / "multigrasp.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=1))
    return summary


__all__ = [
    "EXPLORATION_DIR",
    "EXPLORE_FLOWS",
    "CableExploration",
    "ExploreConfig",
    "GraspRecord",
    "ProposalRecord",
    "Reachability",
    "ReachabilityConfig",
    "ReportConfig",
    "aligned_vote_images",
    "check_reachability",
    "explore",
    "explore_cable",
    "load_exploration",
    "load_multigrasp_cable",
    "multigrasp_picture",
    "plan_grasp",
    "scaled_sampler_config",
    "write_exploration_report",
]
