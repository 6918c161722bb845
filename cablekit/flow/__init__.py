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

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from cablekit.errors import InputError
from cablekit.flow.base import (
    FlowEstimator,
    endpoint_error,
    opencv_threads,
    resize_flow,
    warp_by_flow,
)
from cablekit.flow.crop import CroppedFlow
from cablekit.flow.opencv import (
    AUTO_FAST_MAX_PIXELS,
    CONTRIB_METHODS,
    DIS_PRESETS,
    ContribFlow,
    DISConfig,
    DISFlow,
    FarnebackConfig,
    FarnebackFlow,
    dis_preset_for,
)
from cablekit.flow.oracle import OracleFlow, ground_truth_flow_path
from cablekit.flow.raft import RAFTConfig, RAFTFlow
from cablekit.flow.visualize import flow_to_rgb
from cablekit.sequence import ImageCrop

#: Names :func:`make_flow_estimator` accepts, the default first.
FLOW_METHODS = ("dis", "farneback", "tvl1", "deepflow", "rlof", "raft", "oracle")


def _config(cls: type, method: str, options: dict[str, Any]) -> Any:
    """Build a config dataclass from keyword options, naming any unknown one."""
    _only(method, options, tuple(f.name for f in dataclasses.fields(cls)))
    try:
        return cls(**options)
    except TypeError as exc:  # a required option is missing
        raise InputError(f"flow {method}: {exc}") from None


def _only(method: str, options: dict[str, Any], allowed: tuple[str, ...]) -> None:
    """Reject options outside ``allowed``, naming the unknown ones and the expected ones."""
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        expected = ", ".join(allowed) if allowed else "none"
        raise InputError(f"flow {method}: unknown option {', '.join(unknown)}; expected {expected}")


def make_flow_estimator(name: str = "dis", **options: Any) -> FlowEstimator:
    """Build a flow estimator by name.

    Parameters
    ----------
    name : str
        One of :data:`FLOW_METHODS`.
    **options
        ``dis``: the fields of :class:`DISConfig` (``preset``, ``finest_scale``,
        ``upscale``, ``threads``); ``farneback``: those of
        :class:`FarnebackConfig`; ``tvl1``, ``deepflow``, ``rlof``: ``threads``;
        ``raft``: those of :class:`RAFTConfig` (``weights`` is required);
        ``oracle``: ``sequence_dir`` (required).

    Returns
    -------
    FlowEstimator

    Raises
    ------
    InputError
        Unknown name or option, bad value, missing RAFT weights file.
    MissingDependencyError
        The ``contrib`` or ``raft`` extra is needed and not installed.
    """
    if name == "dis":
        return DISFlow(_config(DISConfig, name, options))
    if name == "farneback":
        return FarnebackFlow(_config(FarnebackConfig, name, options))
    if name in CONTRIB_METHODS:
        _only(name, options, ("threads",))
        return ContribFlow(name, options.get("threads"))
    if name == "raft":
        if options.get("weights") is None:
            raise InputError(
                "--flow raft: needs --weights PATH (weights= in Python), a torchvision RAFT "
                "state-dict file"
            )
        return RAFTFlow(_config(RAFTConfig, name, options))
    if name == "oracle":
        _only(name, options, ("sequence_dir",))
        if options.get("sequence_dir") is None:
            raise InputError("flow oracle: needs sequence_dir=PATH, a simulated sequence folder")
        return OracleFlow(options["sequence_dir"])
    raise InputError(f"flow: expected one of {', '.join(FLOW_METHODS)}, got {name!r}")


def sequence_flow_estimator(
    name: str,
    sequence_dir: Path,
    crop: ImageCrop | None = None,
    **options: Any,
) -> FlowEstimator:
    """The flow estimator for one sequence: the oracle reads that sequence's ground truth,
    the others run on its crop (``crop_origin``, ``crop_size``, ``scale_factor``) when given.

    Parameters
    ----------
    name : str
        One of :data:`FLOW_METHODS`.
    sequence_dir : Path
        The sequence folder (only the oracle uses it).
    crop : ImageCrop or None
        The sequence's flow crop; None runs on the whole image.
    **options
        As for :func:`make_flow_estimator`.
    """
    if name == "oracle":
        return make_flow_estimator(name, sequence_dir=sequence_dir, **options)
    estimator = make_flow_estimator(name, **options)
    return CroppedFlow(estimator, crop) if crop is not None else estimator


__all__ = [
    "AUTO_FAST_MAX_PIXELS",
    "CONTRIB_METHODS",
    "DIS_PRESETS",
    "FLOW_METHODS",
    "ContribFlow",
    "CroppedFlow",
    "DISConfig",
    "DISFlow",
    "FarnebackConfig",
    "FarnebackFlow",
    "FlowEstimator",
    "OracleFlow",
    "RAFTConfig",
    "RAFTFlow",
    "dis_preset_for",
    "endpoint_error",
    "flow_to_rgb",
    "ground_truth_flow_path",
    "make_flow_estimator",
    "opencv_threads",
    "resize_flow",
    "sequence_flow_estimator",
    "warp_by_flow",
]
