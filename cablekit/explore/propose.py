"""The proposal step of the exploration loop (Sec. III-C and V-B of the MCor paper).

After each grasp, :func:`propose_reachable` asks Algorithm 1
(:class:`~cablekit.grasp.GraspSampler`) for proposals over the cable's vote image until
one is reachable (:func:`plan_grasp`: the free cable vertex nearest the proposal's pose
centre, then :func:`~cablekit.explore.reachability.check_reachability`). With the checked
sampler (``proposal_sampler="checked"``, the default) each proposal is first kept, moved
onto the explored cable or dropped (:func:`proposal_checker`,
:mod:`cablekit.explore.proposals`) in the latest grasp's target image
(:class:`GraspTarget`). Every tried proposal is recorded with its Table VII category.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.explore.cable_view import segment_palette, target_view
from cablekit.explore.config import ExploreConfig
from cablekit.explore.proposals import ProposalChecker
from cablekit.explore.reachability import Reachability, check_reachability
from cablekit.explore.records import CableExploration, CablePaths, ProposalRecord
from cablekit.grasp import GraspSampler, SegmentPose, categorize_proposal
from cablekit.io import write_mask
from cablekit.sim.interaction import Grasp, grasp_at_point
from cablekit.sim.scene import TaskBoardScene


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


def instance_labels_now(scene: TaskBoardScene) -> np.ndarray:
    """Ground-truth labels of the current state, 0 = background, cable ``i`` -> ``i + 1``."""
    images = scene.render()
    return (images.cable_ids + 1).astype(np.int32)


@dataclass(frozen=True)
class GraspTarget:
    """The target image of an executed grasp, as the next proposal step sees it.

    Attributes
    ----------
    rgb : (H, W, 3) uint8
        The target image as written.
    depth : (H, W) float32
        Its depth, metres (0 = missing).
    prior : (H, W) float32 or None
        Its cable prior ``config.prior`` (the segmentation's with ``mcor_prior``); None when
        neither the method nor the sampler reads one.
    first_rgb : (H, W, 3) uint8 or None
        The grasp's first image.
    grasped : (H, W) bool or None
        The grasped segment in it (``grasped_cable_00000000.png``), less the arm; the first
        grasp's is the drawn one.
    """

    rgb: np.ndarray
    depth: np.ndarray
    prior: np.ndarray | None
    first_rgb: np.ndarray | None = None
    grasped: np.ndarray | None = None


@dataclass
class CableState:
    """What the loop carries from grasp to grasp on one cable.

    ``votes`` (H, W) uint16 counts the MCor masks per pixel; ``blacklist`` (H, W) bool
    marks the segments of unreachable proposals; ``segmentation`` (H, W) bool is the latest
    grasp's union of masks (in its target image, where the next proposals are made);
    ``palette`` (n, 3) the explored cable's colours (from the first grasp's drawn segment).
    """

    record: CableExploration
    paths: CablePaths
    votes: np.ndarray
    blacklist: np.ndarray
    segmentation: np.ndarray | None = None
    palette: np.ndarray | None = None


def proposal_checker(
    camera: Camera,
    state: CableState,
    target: GraspTarget,
    config: ExploreConfig,
    rng: np.random.Generator,
) -> ProposalChecker | None:
    """The checked sampler's judge of this step's proposals (``camera``: the target
    image's); None with the paper's sampler, whose proposals go to the robot unchanged."""
    if config.proposal_sampler != "checked" or target.prior is None:
        return None
    check = config.proposal_check
    if state.palette is None:  # the first grasp's drawn segment, else its segmentation
        if target.grasped is not None and target.grasped.any():
            state.palette = segment_palette(target.first_rgb, target.grasped, check)
        else:
            on = state.segmentation & (target.prior >= check.prior_min)
            state.palette = segment_palette(target.rgb, on, check)
    view = target_view(target.rgb, target.prior, state.segmentation, state.palette, check)
    return ProposalChecker(
        view,
        target.depth,
        camera,
        np.array([g.aim for g in state.record.grasps]),
        config.sampler_config(),
        config.proposal_check,
        rng,
        state.blacklist.copy(),
    )


def propose_reachable(
    scene: TaskBoardScene,
    state: CableState,
    target: GraspTarget,
    config: ExploreConfig,
    rng: np.random.Generator,
    step: int,
) -> tuple[tuple[Grasp, SegmentPose] | None, str]:
    """Ask Algorithm 1 for proposals until one is reachable; record every proposal.

    With the checked sampler each proposal is first kept, moved onto the explored cable or
    dropped (:class:`~cablekit.explore.proposals.ProposalChecker`); a dropped one is
    recorded in ``record.dropped`` and never tried. Each tried proposal is categorised
    against the ground truth of the current (target) state (Table VII) and its segment
    saved; an unreachable one is blacklisted for the rest of the cable's exploration.

    Returns
    -------
    ((grasp, pose) or None, why nothing was chosen: "no proposal left" or "proposal limit")
    """
    record, paths = state.record, state.paths
    labels = instance_labels_now(scene)
    previous = np.array([g.aim for g in record.grasps])
    sampler = GraspSampler(
        state.votes,
        target.depth,
        scene.camera,
        previous,
        config.sampler_config(),
        rng,
        state.blacklist,
    )
    checker = proposal_checker(scene.camera, state, target, config, rng)
    tried = 0
    while tried < config.max_proposals:
        proposal = sampler.next_proposal()
        if proposal is None:
            return None, "no proposal left"
        check, moved_from = "", None
        if checker is not None:
            checked = checker.check(proposal)
            if checked.proposal is None:
                pixel = [int(proposal.pixel[0]), int(proposal.pixel[1])]
                record.dropped.append({"step": step, "pixel": pixel, "outcome": checked.outcome})
                continue
            if checked.proposal is not proposal:
                moved_from = [int(proposal.pixel[0]), int(proposal.pixel[1])]
            proposal, check = checked.proposal, checked.outcome
        tried += 1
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
                check=check,
                moved_from=moved_from,
            )
        )
        if reach.reachable and planned is not None:
            return (planned, proposal.pose), ""
        state.blacklist |= segment
    return None, "proposal limit"
