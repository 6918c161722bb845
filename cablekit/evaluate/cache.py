"""The segmentation cache of an evaluation run and its keys (paper 000, Sec. V protocol).

Every annotated sequence is segmented once (MSeg, MCor and the no-gripper
ablation in one pass: their float images do not depend on the thresholds) and
stored as a ``cablekit segment`` result folder under
``OUT/segmentation/<flow>-<depth>[-arm|-armauto][-pcV][-fbE][-online]/<sequence>/``
(``-online``: segmented in the online order, :mod:`cablekit.interactive.online`). A
cached folder is reused only when it was written with the same flow, depth and
accumulation parameters, flow settings and order (:func:`cache_is_current`), and only
when it can be read whole: a truncated or otherwise unreadable entry is segmented again.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

from cablekit.errors import CablekitError, InputError
from cablekit.evaluate.options import ARM_MASK_CHOICES, ARM_MASK_VALUES, EvaluationOptions

if TYPE_CHECKING:
    from cablekit.interactive.config import SegmentationConfig
    from cablekit.interactive.result import SegmentationResult

#: Cache folder suffix of each ``arm_masks`` value.
_ARM_MASK_SUFFIX = {"off": "", "on": "-arm", "auto": "-armauto"}


def cache_dir(
    out_dir: Path,
    flow: str,
    depth: str,
    sequence: str,
    arm_masks: str = "off",
    photometric_max: float | None = None,
    fb_max: float | None = None,
    online: bool = False,
) -> Path:
    """Folder of the cached segmentation result of one sequence:
    ``segmentation/<flow>-<depth>[-arm|-armauto][-pcV][-fbE][-online]/<sequence>``
    (``arm_masks`` off / on / auto; ``V`` the photometric threshold when the check is on;
    ``E`` the forward-backward threshold when that check is on; ``-online`` for the
    online order)."""
    if arm_masks not in _ARM_MASK_SUFFIX:
        raise InputError(
            f"arm masks: expected one of {', '.join(ARM_MASK_CHOICES)}, got {arm_masks!r}"
        )
    name = f"{flow}-{depth}{_ARM_MASK_SUFFIX[arm_masks]}"
    if photometric_max is not None:
        name += f"-pc{photometric_max:g}"
    if fb_max is not None:
        name += f"-fb{fb_max:g}"
    if online:
        name += "-online"
    return Path(out_dir) / "segmentation" / name / sequence


def options_cache_dir(
    out_dir: Path, options: EvaluationOptions, sequence: str, online: bool = False
) -> Path:
    """:func:`cache_dir` of one sequence under the keys of ``options``, in the offline or
    (``online``) the online order."""
    return cache_dir(
        out_dir,
        options.flow,
        options.depth,
        sequence,
        options.arm_masks,
        options.photometric_max,
        options.fb_max,
        online,
    )


def evaluation_config(
    arm_masks: str = "off", photometric_max: float | None = None, fb_max: float | None = None
) -> SegmentationConfig:
    """The accumulation config of the evaluation (Table II; ``use_arm_masks`` of
    ``arm_masks``; the photometric and forward-backward checks off unless given)."""
    from cablekit.interactive.config import SegmentationConfig

    return SegmentationConfig(
        use_arm_masks=ARM_MASK_VALUES[arm_masks], photometric_max=photometric_max, fb_max=fb_max
    )


def _same_parameters(doc: dict, options: EvaluationOptions, online: bool = False) -> bool:
    """Whether a result's ``result.json`` has the flow, depth and accumulation parameters
    of ``options`` (tau_n, tau_m, delta_g, the arm mask choice and, where masks were
    used, their margin and validity limits: the mask thresholds do not matter) and was
    segmented in the order ``online`` asks for (``extra.online.enabled``)."""
    wanted = evaluation_config(options.arm_masks, options.photometric_max, options.fb_max)
    params = doc.get("parameters") or {}
    if not isinstance(params, dict):
        return False
    if params.get("photometric_max") != wanted.photometric_max:
        return False
    if params.get("fb_max") != wanted.fb_max:
        return False
    keys = ["tau_n", "tau_m", "delta_g"]
    used = params.get("use_arm_masks") or False  # results written before arm masks: False
    if wanted.use_arm_masks is not None and bool(used) != wanted.use_arm_masks:
        return False
    if used:
        keys += ["arm_margin", "min_valid_samples", "min_valid_fraction"]
        if bool(params.get("arm_follow_flow")) != wanted.arm_follow_flow:
            return False
    try:
        same = all(
            abs(float(params.get(k, float("nan"))) - float(getattr(wanted, k))) < 1e-12
            for k in keys
        )
    except (TypeError, ValueError):
        return False
    extra = doc.get("extra") if isinstance(doc.get("extra"), dict) else {}
    settings = extra.get("flow_settings") or {}
    order = extra.get("online") if isinstance(extra.get("online"), dict) else {}
    return (
        same
        and bool(order.get("enabled")) == online
        and doc.get("flow") == options.flow
        and doc.get("depth_mode") == options.depth
        and settings == flow_settings(options.flow)
    )


def cache_is_current(path: Path, options: EvaluationOptions, online: bool = False) -> bool:
    """Whether ``path`` holds a finished, readable result of the same flow, depth and
    accumulation parameters as ``options``, segmented in the order ``online`` asks for
    (see :func:`_same_parameters`).

    Every file of the entry is read (``result.json`` and each ``action_AA.npz``):
    an entry with a truncated or corrupt file is not current, so it is segmented
    again instead of failing the evaluation.
    """
    from cablekit.interactive.result_folder import read_result_json, read_segmentation_result

    if not (Path(path) / "result.json").is_file():
        return False
    try:
        if not _same_parameters(read_result_json(path), options, online):
            return False
        read_segmentation_result(path)
    except (CablekitError, OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error):
        return False
    return True


def flow_settings(flow: str) -> dict:
    """The settings of the evaluation's ``flow`` estimator that change its output: the
    :class:`~cablekit.flow.opencv.DISConfig` defaults for ``"dis"`` (the preset default
    changed once, from ULTRAFAST to ``auto``), empty for the other flows."""
    if flow != "dis":
        return {}
    import dataclasses

    from cablekit.flow.opencv import DISConfig

    return dataclasses.asdict(DISConfig())


def write_cached_result(path: Path, result: SegmentationResult) -> None:
    """Write a segmentation result folder (the ``cablekit segment`` format, MCor masks),
    with the flow's settings (:func:`flow_settings`) under ``extra`` and, for a result
    segmented online, its :class:`~cablekit.interactive.online.OnlineTimings` under
    ``extra.online`` (with ``enabled``, as ``cablekit segment --online`` writes it)."""
    from cablekit.interactive.result_folder import write_segmentation_result

    extra: dict = {"flow_settings": flow_settings(result.flow)}
    if result.online is not None:
        extra["online"] = {"enabled": True, **result.online}
    write_segmentation_result(path, result, "mcor", extra=extra)
