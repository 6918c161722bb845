"""Closed-loop multi-grasp exploration in simulation (MCor paper, Sec. III-C and V-B).

One job per module:

- :mod:`~cablekit.explore.config`: :class:`ExploreConfig`, the scene of each cable;
- :mod:`~cablekit.explore.reachability`: the arm's workspace and a collision-free approach;
- :mod:`~cablekit.explore.loop`: grasp, act, segment with MCor, propose (Algorithm 1), repeat;
- :mod:`~cablekit.explore.propose`: the proposal step, until a proposal is reachable;
- :mod:`~cablekit.explore.proposals`: proposals checked against the target image (the default),
  seen through :mod:`~cablekit.explore.cable_view`;
- :mod:`~cablekit.explore.runner`: many cables, resumable, through the executor (:func:`explore`);
- :mod:`~cablekit.explore.records`: what is recorded per cable, and its JSON;
- :mod:`~cablekit.explore.votes`: the votes read back, aligned between grasps;
- :mod:`~cablekit.explore.report`: Tables VII, VIII, Fig. 5, Fig. 6 analogues
  (:func:`write_exploration_report`, scored with :mod:`cablekit.evaluate.multigrasp`).
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "config": (
            "ExploreConfig",
            "cable_scene_config",
            "scaled_sampler_config",
        ),
        "names": (
            "EXPLORATION_DIR",
            "EXPLORATION_KIND",
            "EXPLORE_FLOWS",
            "EXPLORE_METHODS",
            "EXPLORE_PRIORS",
            "EXPLORE_SAMPLERS",
            "EXPLORE_SPLIT",
        ),
        "cable_view": (
            "CHECK_REASONS",
            "ProposalCheckConfig",
            "TargetView",
            "target_view",
        ),
        "proposals": (
            "CHECK_OUTCOMES",
            "ProposalChecker",
            "check_counts",
        ),
        "loop": ("explore_cable",),
        "propose": (
            "plan_grasp",
            "propose_reachable",
        ),
        "reachability": (
            "Reachability",
            "ReachabilityConfig",
            "check_reachability",
            "static_collision",
        ),
        "records": (
            "CableExploration",
            "GraspRecord",
            "ProposalRecord",
            "load_cable_record",
            "load_exploration",
        ),
        "report": (
            "ReportConfig",
            "multigrasp_picture",
            "write_exploration_report",
        ),
        "runner": ("explore",),
        "votes": (
            "aligned_vote_images",
            "load_multigrasp_cable",
        ),
    },
)
