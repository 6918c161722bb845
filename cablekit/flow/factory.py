"""Building a flow estimator by name (:func:`make_flow_estimator`), and on a
sequence's crop (:func:`sequence_flow_estimator`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from cablekit.errors import InputError
from cablekit.flow.base import FlowEstimator
from cablekit.flow.crop import CroppedFlow
from cablekit.flow.names import FLOW_METHODS
from cablekit.flow.opencv import (
    CONTRIB_METHODS,
    ContribFlow,
    DISConfig,
    DISFlow,
    FarnebackConfig,
    FarnebackFlow,
)
from cablekit.flow.oracle import OracleFlow
from cablekit.flow.raft import RAFTConfig, RAFTFlow
from cablekit.sequence import ImageCrop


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
