"""Closed-loop multi-grasp exploration in simulation (MCor paper, Sec. III-C and V-B).

One job per module:

- :mod:`~cablekit.explore.config`: :class:`ExploreConfig`, the scene of each cable;
- :mod:`~cablekit.explore.reachability`: the arm's workspace and a collision-free approach;
- :mod:`~cablekit.explore.loop`: grasp, act, segment with MCor, propose (Algorithm 1), repeat;
- :mod:`~cablekit.explore.runner`: many cables, resumable, through the executor (:func:`explore`);
- :mod:`~cablekit.explore.records`: what is recorded per cable, and its JSON;
- :mod:`~cablekit.explore.votes`: the votes read back, aligned between grasps;
- :mod:`~cablekit.explore.report`: Tables VII, VIII, Fig. 5, Fig. 6 analogues
  (:func:`write_exploration_report`, scored with :mod:`cablekit.evaluate.multigrasp`).
"""

from cablekit.explore.config import (
    EXPLORATION_DIR,
    EXPLORE_FLOWS,
    EXPLORE_SPLIT,
    ExploreConfig,
    cable_scene_config,
    scaled_sampler_config,
)
from cablekit.explore.loop import explore_cable, plan_grasp
from cablekit.explore.reachability import (
    Reachability,
    ReachabilityConfig,
    check_reachability,
    static_collision,
)
from cablekit.explore.records import (
    CableExploration,
    GraspRecord,
    ProposalRecord,
    load_cable_record,
    load_exploration,
)
from cablekit.explore.report import ReportConfig, multigrasp_picture, write_exploration_report
from cablekit.explore.runner import explore
from cablekit.explore.votes import aligned_vote_images, load_multigrasp_cable

__all__ = [
    "EXPLORATION_DIR",
    "EXPLORE_FLOWS",
    "EXPLORE_SPLIT",
    "CableExploration",
    "ExploreConfig",
    "GraspRecord",
    "ProposalRecord",
    "Reachability",
    "ReachabilityConfig",
    "ReportConfig",
    "aligned_vote_images",
    "cable_scene_config",
    "check_reachability",
    "explore",
    "explore_cable",
    "load_cable_record",
    "load_exploration",
    "load_multigrasp_cable",
    "multigrasp_picture",
    "plan_grasp",
    "scaled_sampler_config",
    "static_collision",
    "write_exploration_report",
]
