"""The names of the flow estimators and DIS presets, importable without OpenCV.

Command-line parsers take their choices from here, so that ``--help`` and
argument errors need neither OpenCV nor the estimators.
"""

#: Names :func:`cablekit.flow.make_flow_estimator` accepts, the default first.
FLOW_METHODS = ("dis", "farneback", "tvl1", "deepflow", "rlof", "raft", "oracle")
#: DIS preset names, fastest first (:data:`cablekit.flow.opencv.DIS_PRESETS`).
DIS_PRESET_NAMES = ("ultrafast", "fast", "medium")
