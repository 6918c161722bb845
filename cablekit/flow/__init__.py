"""Dense optical flow estimators behind one protocol.

Every estimator is a :class:`FlowEstimator`: ``estimator(target, image, index=None)``
returns the ``(H, W, 2)`` float32 flow ``(du, dv)`` in pixels expressed in the
target frame, ``I_image(p + flow(p)) ~ I_target(p)``; ``valid_mask(h, w)``
says which pixels it estimates.

=============  ===========================================================  =========
name           method                                                       needs
=============  ===========================================================  =========
``dis``        OpenCV DIS, grayscale, preset by size, finest scale 0        (default)
``farneback``  OpenCV Farneback
``tvl1``       OpenCV-contrib dual TV-L1                                    ``contrib``
``deepflow``   OpenCV-contrib DeepFlow                                      ``contrib``
``rlof``       OpenCV-contrib dense RLOF                                    ``contrib``
``raft``       torchvision RAFT from a local weights file (offline or GPU)  ``raft``
``oracle``     ground-truth ``.flo`` files of a simulated sequence
=============  ===========================================================  =========

Examples
--------
>>> import numpy as np
>>> from cablekit.flow import make_flow_estimator
>>> rng = np.random.default_rng(0)
>>> target = rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
>>> flow = make_flow_estimator("dis")(target, target)
>>> flow.shape, flow.dtype
((48, 64, 2), dtype('float32'))
"""

from cablekit.lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(
    __name__,
    {
        "base": (
            "FlowEstimator",
            "endpoint_error",
            "opencv_threads",
            "resize_flow",
            "warp_by_flow",
        ),
        "crop": ("CroppedFlow",),
        "factory": ("make_flow_estimator", "sequence_flow_estimator"),
        "names": ("FLOW_METHODS",),
        "opencv": (
            "AUTO_FAST_MAX_PIXELS",
            "CONTRIB_METHODS",
            "DIS_PRESETS",
            "ContribFlow",
            "DISConfig",
            "DISFlow",
            "FarnebackConfig",
            "FarnebackFlow",
            "dis_preset_for",
        ),
        "oracle": ("OracleFlow", "ground_truth_flow_path"),
        "raft": ("RAFTConfig", "RAFTFlow"),
        "visualize": ("flow_to_rgb",),
    },
)
