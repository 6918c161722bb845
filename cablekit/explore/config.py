"""Configuration of a closed-loop exploration run (MCor paper, Sec. III-C and V-B).

:class:`ExploreConfig` (cables, grasps, image size, flow, the interaction, MCor
thresholds of Table III at beta 0.4, Algorithm 1's sampler, reachability),
Algorithm 1's pixel thresholds scaled to the image width
(:func:`scaled_sampler_config`) and the scene drawn for each explored cable
(:func:`cable_scene_config`).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from cablekit.errors import InputError
from cablekit.explore.cable_view import ProposalCheckConfig
from cablekit.explore.names import EXPLORE_FLOWS, EXPLORE_METHODS, EXPLORE_PRIORS, EXPLORE_SAMPLERS
from cablekit.explore.reachability import ReachabilityConfig
from cablekit.grasp import GraspSamplerConfig
from cablekit.interactive import SegmentationConfig
from cablekit.sim.interaction import InteractionConfig
from cablekit.sim.scene import SceneConfig
from cablekit.sim.textures import BACKGROUNDS
from cablekit.sim.writer import GroundTruthConfig


def default_method(flow: str) -> str:
    """The loop's method for a flow: the fused ``mcor_prior`` with DIS, MCor with the oracle."""
    return "mcor_prior" if flow == "dis" else "mcor"


def default_segmentation(method: str) -> SegmentationConfig:
    """The thresholds of a method: Table III at beta 0.4 (MCor, the paper's formulation) or
    the validated fused defaults (:meth:`SegmentationConfig.fused`)."""
    if method == "mcor_prior":
        return SegmentationConfig.fused()
    return SegmentationConfig.from_beta(0.4)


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
        ``"dis"`` (default: OpenCV DIS on the board crop scaled 1.5x, as the
        paper cropped and scaled its flow input) or ``"oracle"`` (ground-truth flow).
    method : str or None
        ``"mcor"`` or ``"mcor_prior"`` (:data:`EXPLORE_METHODS`); None: by the flow
        (:func:`default_method`: the fused method with DIS, MCor with the oracle).
        Resolved on construction, so records and reports hold the method used.
    prior : str
        Cable prior of ``mcor_prior`` and of the checked sampler: ``"model"`` (the shipped
        learned model, what a user gets; default) or ``"truth"`` (the simulator's cable masks).
    cable_counts : tuple of int
        Cables per scene, drawn uniformly.
    interaction : InteractionConfig
        Shorter than the paper's 60 frames per period by default (20: the
        0.001 m delta_g sub-sampling keeps every frame at this rate).
    segmentation : SegmentationConfig or None
        Thresholds; None: those of the method (:func:`default_segmentation`: Table III at
        beta 0.4 for MCor, the validated fused defaults for ``mcor_prior``).
    sampler : GraspSamplerConfig or None
        None: the defaults scaled to the image width (:func:`scaled_sampler_config`).
    proposal_sampler : str
        ``"checked"`` (default): Algorithm 1's proposals checked against the target image and
        moved onto the explored cable or dropped (:mod:`cablekit.explore.proposals`);
        ``"paper"``: Algorithm 1 as published (:data:`EXPLORE_SAMPLERS`).
    proposal_check : ProposalCheckConfig
        The checked sampler's thresholds.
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
    flow: str = "dis"
    method: str | None = None
    prior: str = "model"
    cable_counts: tuple[int, ...] = (2, 3, 4)
    interaction: InteractionConfig = field(
        default_factory=lambda: InteractionConfig(frames_per_period=20)
    )
    segmentation: SegmentationConfig | None = None
    sampler: GraspSamplerConfig | None = None
    proposal_sampler: str = "checked"
    proposal_check: ProposalCheckConfig = field(default_factory=ProposalCheckConfig)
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
        if self.method is None:
            object.__setattr__(self, "method", default_method(self.flow))
        if self.method not in EXPLORE_METHODS:
            raise InputError(
                f"method: expected one of {', '.join(EXPLORE_METHODS)}, got {self.method!r}"
            )
        if self.prior not in EXPLORE_PRIORS:
            raise InputError(
                f"prior: expected one of {', '.join(EXPLORE_PRIORS)}, got {self.prior!r}"
            )
        if self.proposal_sampler not in EXPLORE_SAMPLERS:
            raise InputError(
                f"sampler: expected one of {', '.join(EXPLORE_SAMPLERS)}, "
                f"got {self.proposal_sampler!r}"
            )
        if self.segmentation is None:
            object.__setattr__(self, "segmentation", default_segmentation(self.method))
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
        """What a cable's result depends on (a resumed run reuses a cable only when it matches).

        With the paper's sampler it is what it was before the checked sampler existed (no
        sampler keys), so such explorations resume and read as ``"paper"``.
        """
        d = asdict(self)
        d.pop("cables")
        if self.proposal_sampler == "paper":
            d.pop("proposal_sampler")
            d.pop("proposal_check")
            if self.method != "mcor_prior":
                d.pop("prior")  # only the fused method and the checked sampler read a prior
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
