"""The exploration's folder names and option choices, importable without the simulator
(``cablekit explore --help`` needs only these)."""

#: Folder (beside ``motion_correlation_buffers``) holding the exploration records.
EXPLORATION_DIR = "exploration"
#: The kind of the output folder an exploration claims (:mod:`cablekit.io.outputs`).
EXPLORATION_KIND = "exploration"
#: Split the explored sequences are annotated in.
EXPLORE_SPLIT = "test"
#: Flow estimators the loop can run MCor with.
EXPLORE_FLOWS = ("dis", "oracle")
#: Methods the loop segments each grasp with: MCor (Table III, beta 0.4) or the fused method
#: (``mcor_prior`` with a cable prior and seed growing, ``SegmentationConfig.fused``).
EXPLORE_METHODS = ("mcor", "mcor_prior")
#: Cable priors of the fused method in the loop (:mod:`cablekit.detect.prior`).
EXPLORE_PRIORS = ("model", "truth")
#: Grasp proposers: Algorithm 1 with every proposal checked against the target image's cable
#: prior, instances and colour (:mod:`cablekit.explore.proposals`; default), or Algorithm 1
#: as published (``"paper"``, Table VII as the paper made it).
EXPLORE_SAMPLERS = ("checked", "paper")
