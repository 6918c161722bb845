"""The closed loop of multi-grasp exploration in simulation (Sec. III-C and V-B of the MCor paper).

The robot explores one cable at a time on a fresh task-board scene:

1. grasp the initial segment (the simulator's ``grasped_cable_00000000.png``
   stands in for the person who drew it; its 3D pose comes from
   :func:`~cablekit.grasp.segment_pose` on the depth image);
2. run both actions, write the grasp as its own CMCor sequence (with
   annotation and ground truth), segment it with the configured method: MCor
   (Table III, beta 0.4; the default with the oracle flow) or, the default with
   DIS, the fused ``mcor_prior`` (the shipped model's cable prior of the target
   image, seed growing, arm masks and the photometric check, thresholds chosen
   on validation: :meth:`~cablekit.interactive.SegmentationConfig.fused`);
3. add each action's mask as a unit vote to the cable's vote image;
4. ask :class:`~cablekit.grasp.GraspSampler` (Algorithm 1) for proposals over
   the vote image and the previous grasps until one is reachable (the arm's
   workspace and a collision-free straight approach,
   :mod:`cablekit.explore.reachability`); unreachable proposals are recorded and
   blacklisted (:mod:`cablekit.explore.propose`). With
   the checked sampler (``proposal_sampler="checked"``, the default) every
   proposal is first checked against the target image's cable prior, instances
   and colour, and moved onto the explored cable or dropped
   (:mod:`cablekit.explore.proposals`);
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

The proposal step: :mod:`cablekit.explore.propose`; reachability:
:mod:`cablekit.explore.reachability`; records: :mod:`cablekit.explore.records`.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from cablekit.detect.prior import cable_prior
from cablekit.errors import InputError
from cablekit.explore.config import ExploreConfig, cable_scene_config
from cablekit.explore.names import EXPLORE_SPLIT
from cablekit.explore.propose import CableState, GraspTarget, plan_grasp, propose_reachable
from cablekit.explore.records import (
    CableExploration,
    CablePaths,
    GraspRecord,
    action_mask_file,
    remove_cable_outputs,
    write_cable_record,
)
from cablekit.flow import sequence_flow_estimator
from cablekit.grasp import SegmentPose, segment_pose
from cablekit.interactive import PRIOR_METHODS, SessionOptions, segment_sequence
from cablekit.io import read_sequence, write_mask
from cablekit.sim.ground_truth import grasped_segment_mask
from cablekit.sim.interaction import Grasp, record_interaction
from cablekit.sim.scene import GripperPose, SceneConfig, TaskBoardScene, build_scene
from cablekit.sim.scene_layout import PlacementError
from cablekit.sim.writer import write_recording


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


def execute_grasp(
    scene: TaskBoardScene, grasp: Grasp, paths: CablePaths, sequence: str, config: ExploreConfig
) -> tuple[list[np.ndarray], GraspTarget]:
    """Record one grasp, write it as a CMCor sequence, segment it with ``config.method``.

    MCor (``"mcor"``) or the fused method (``"mcor_prior"``: MCor gated by the target
    image's cable prior ``config.prior``, computed once, and grown along it). The checked
    sampler reuses that prior (with MCor it is computed here, once).

    Returns
    -------
    masks : list of (H, W) bool arrays, one mask per action (also written
        to the cable's exploration folder).
    target : GraspTarget, the target image, its depth as written and its prior.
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
    rgb = seq.target_frame().rgb
    prior = None
    if config.method in PRIOR_METHODS or config.proposal_sampler == "checked":
        prior = cable_prior(config.prior, rgb, directory, sequence)
    if config.method in PRIOR_METHODS:
        result.prior = prior
        result.prior_source = config.prior
    masks = result.masks(config.method, config.segmentation)
    paths.folder.mkdir(parents=True, exist_ok=True)
    for a, m in enumerate(masks):
        write_mask(paths.folder / action_mask_file(sequence, a), m)
    grasped = seq.grasped_segment
    if grasped is not None and seq[0].arm_mask is not None:
        grasped = grasped & ~seq[0].arm_mask
    return masks, GraspTarget(rgb, seq.target_frame().depth, prior, seq[0].rgb, grasped)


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
        try:
            scene = build_scene(scene_cfg, rng)
        except PlacementError:  # a crowded draw: the next one (same rng, reproducible)
            continue
        scene.settle()
        for target in rng.permutation(len(scene.cables)).tolist():
            first = initial_grasp(scene, int(target), config, rng)
            if first is not None:
                return scene_cfg, scene, int(target), first
        scene.close()
    raise InputError(
        f"cable {index}: no placeable scene with a reachable initial grasp in {attempts} draws "
        f"(image {config.width}x{config.height} may be too small for segment poses)"
    )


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
    paths = CablePaths(Path(root), f"cable{index:03d}")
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
        state = CableState(record, paths, np.zeros(shape, np.uint16), np.zeros(shape, bool))
        for step in range(config.max_grasps):
            sequence = f"{paths.name}_g{step}"
            masks, target = execute_grasp(scene, grasp, paths, sequence, config)
            record.grasps.append(_grasp_record(scene, sequence, source, grasp, pose))
            for m in masks:
                state.votes += m
            state.segmentation = np.logical_or.reduce(masks)
            if progress is not None:
                progress(f"{sequence}: {int(np.count_nonzero(state.votes))} px voted")
            if step == config.max_grasps - 1:
                record.stop_reason = "grasp limit"
                break
            chosen, why = propose_reachable(scene, state, target, config, rng, step + 1)
            if chosen is None:
                record.stop_reason = why
                break
            grasp, pose = chosen
            source = "proposal"
        write_cable_record(paths.record, record)
        return record
    finally:
        scene.close()
