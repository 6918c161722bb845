"""Segment a CMCor sequence folder exactly as ``cablekit segment`` does.

:func:`segment_folder` is the command's whole job as a library call: it reads
the sequence, runs the optical flow on the sequence's crop (the paper's region
of interest, scaled by its factor), takes the combination chosen on validation
when nothing else is asked, computes the cable prior of the target image, falls
back to MCor where the prior does not see the cable, and returns everything the
result folder holds. :func:`write_folder_segmentation` writes that folder. The
command parses its options into :class:`SegmentOptions` and prints; so the same
options give the same pixels from Python and from the shell.

The defaults (:class:`SegmentOptions` with no argument): with DIS flow and
neither ``method`` nor ``prior`` nor ``beta``, the run uses
:data:`~cablekit.interactive.config.SEGMENT_DEFAULT` with its validated
thresholds (:meth:`~cablekit.interactive.SegmentationConfig.dis_mcor` /
:meth:`~cablekit.interactive.SegmentationConfig.fused`); any other flow, or a
``beta``, uses that row of Table III. Where the model's prior keeps almost
nothing of what MCor segments (the model does not see this cable), the default
gives MCor's result and records the fallback (:func:`fall_back_to_mcor`); where it
misses only some regions of it, the fused method keeps those regions as MCor segments
them (:mod:`cablekit.interactive.fallback`) and the run records how many pixels
(:func:`regional_fallback_record`).

Examples
--------
>>> from cablekit.segment import SegmentOptions, segment_folder   # doctest: +SKIP
>>> run = segment_folder("seq", SegmentOptions())                  # doctest: +SKIP
>>> [int(m.sum()) for m in run.masks]                              # doctest: +SKIP
[671, 1035]
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.config import (
    DIS_MCOR_THRESHOLDS,
    PHOTOMETRIC_MAX,
    PRIOR_METHODS,
    SEGMENT_DEFAULT,
    SegmentationConfig,
)

if TYPE_CHECKING:
    from cablekit.interactive import SegmentationResult
    from cablekit.sequence import Sequence

#: ``arm_masks`` values and the ``use_arm_masks`` they give (None = auto).
ARM_MASK_VALUES = {"auto": None, "on": True, "off": False}

#: ``grow_occluded`` / ``grow_colour`` left at the validated value.
VALIDATED = "validated"

#: ``pipeline(sequence, flow, config, metric, progress) -> SegmentationResult`` (segment_folder).
Pipeline = Callable[..., "SegmentationResult"]


@dataclass(frozen=True)
class SegmentOptions:
    """What ``cablekit segment`` is asked to do; field names are its options' names.

    Parameters
    ----------
    method : str or None
        ``mcor``, ``mseg``, ``flowstd``, ``mcor_prior`` or ``mseg_prior``; None: by
        the combination (module docstring).
    prior : str or None
        ``model``, ``truth``, ``none`` or a ``.png`` / ``.npy`` probability file;
        None: by the combination.
    prior_min : float or None
        Prior gate (default: the validated one with DIS, else 0.5).
    prior_soft : bool
        Also multiply ``|c0|`` (MSeg: the count) by the probability.
    flow : str
        Flow estimator name (:func:`cablekit.flow.make_flow_estimator`).
    crop : bool
        Run the flow on the sequence's crop and scale factor (``--no-crop``: False).
    flow_settings : dict
        Keyword options of the estimator (``preset``, ``finest_scale``, ``threads``, ...).
    beta : float or None
        Table III row; None: the validated thresholds with DIS, else 0.4.
    c0_min, r2_min, tau_s, std_min, tau_n, tau_m, delta_g : float or None
        Explicit thresholds (None: the row's / the defaults).
    depth : str
        Z of Eq. 3: ``gripper`` or ``pixel``.
    gripper_depth : float or None
        Override of the sequence's gripper depth, metres.
    arm_masks : str
        ``auto``, ``on`` or ``off`` (the paper's formulation).
    arm_margin : float or None
        Dilation of the arm masks, pixels.
    photometric_max : float or None
        Photometric check bound (0-255); None is off.
    grow : bool or None
        Seed growing of the prior methods; None: on with a prior and DIS flow.
    grow_bounds : (float, float) or None
        ``(C0, R2)`` bounds of growing; implies ``grow``.
    grow_occluded, grow_colour : float, None or ``"validated"``
        Growing into arm-hidden pixels / its colour check; None is off.
    fb_max : float or None
        Forward-backward check bound, pixels; None is off.
    sequential : bool
        Flow and correlation in one thread.
    online : bool
        Flow each kept frame as it arrives against its action's first kept image
        and map into the target frame once the target arrives
        (:mod:`cablekit.interactive.online`).
    """

    method: str | None = None
    prior: str | None = None
    prior_min: float | None = None
    prior_soft: bool = False
    flow: str = "dis"
    crop: bool = True
    flow_settings: dict[str, Any] = field(default_factory=dict)
    beta: float | None = None
    c0_min: float | None = None
    r2_min: float | None = None
    tau_s: float | None = None
    std_min: float | None = None
    tau_n: float | None = None
    tau_m: float | None = None
    delta_g: float | None = None
    depth: str = "gripper"
    gripper_depth: float | None = None
    arm_masks: str = "auto"
    arm_margin: float | None = None
    photometric_max: float | None = PHOTOMETRIC_MAX
    grow: bool | None = None
    grow_bounds: tuple[float, float] | None = None
    grow_occluded: float | str | None = VALIDATED
    grow_colour: float | str | None = VALIDATED
    fb_max: float | None = None
    sequential: bool = False
    online: bool = False


@dataclass
class FolderSegmentation:
    """What :func:`segment_folder` found: the result and how it was reached.

    Attributes
    ----------
    sequence_dir : Path
    sequence : Sequence
    result : SegmentationResult
        Float images of every method; ``result.prior`` holds the prior, if any.
    method : str
        The method whose masks and votes are drawn.
    prior_source : str
    thresholds : str
        ``"validated-dis"`` or ``"table-iii"``.
    fallback : dict or None
        The MCor fallback record (:func:`fall_back_to_mcor`).
    flow_crop : dict or None
        The region the flow ran on (:func:`flow_crop_record`).
    masks : list of (H, W) bool
        ``method``'s mask per action.
    votes : (H, W) int
        Per-pixel vote count over the actions.
    options : SegmentOptions
    regional_fallback : dict or None
        What the fused method's regional fallback kept (:func:`regional_fallback_record`).
    """

    sequence_dir: Path
    sequence: Sequence
    result: SegmentationResult
    method: str
    prior_source: str
    thresholds: str
    fallback: dict | None
    flow_crop: dict | None
    masks: list[np.ndarray]
    votes: np.ndarray
    options: SegmentOptions
    regional_fallback: dict | None = None


def takes_segment_default(options: SegmentOptions) -> bool:
    """DIS flow and neither ``method`` nor ``prior``: the run takes ``SEGMENT_DEFAULT``."""
    return options.flow == "dis" and (options.method, options.prior) == (None, None)


def default_combination(options: SegmentOptions) -> tuple[str, str, str]:
    """``(method, prior source, thresholds)`` of a run: what the options name, else the defaults.

    With DIS flow and neither ``method`` nor ``prior`` the combination chosen on
    validation (:data:`~cablekit.interactive.config.SEGMENT_DEFAULT`); ``thresholds`` is
    ``"validated-dis"`` (no ``beta`` with DIS) or ``"table-iii"`` (the ``beta`` row, 0.4 by
    default).
    """
    method, prior = options.method, options.prior
    if takes_segment_default(options):
        method, prior = SEGMENT_DEFAULT
    prior = prior if prior is not None else "none"
    method = method or ("mcor" if prior == "none" else "mcor_prior")
    thresholds = "validated-dis" if options.flow == "dis" and options.beta is None else "table-iii"
    return method, prior, thresholds


def grow_values(options: SegmentOptions) -> dict:
    """The growing fields of :class:`SegmentationConfig` that the options set."""
    values: dict = {}
    if options.grow is False and options.grow_bounds is not None:
        raise InputError("--grow-bounds: not allowed with --no-grow")
    if options.grow_bounds is not None:
        values.update(grow_c0_min=options.grow_bounds[0], grow_r2_min=options.grow_bounds[1])
    elif options.grow:  # the validated bounds, also where the thresholds are Table III's
        fused = SegmentationConfig.fused()
        values.update(grow_c0_min=fused.grow_c0_min, grow_r2_min=fused.grow_r2_min)
    for name in ("grow_occluded", "grow_colour"):
        value = getattr(options, name)
        if value != VALIDATED:
            values[name] = value
    if options.grow is False:
        values.update(grow_c0_min=None, grow_occluded=None)
    return values


def segmentation_config(options: SegmentOptions) -> SegmentationConfig:
    """The thresholds: the validated ones or the ``beta`` row of Table III, then any explicit one."""
    if options.arm_masks not in ARM_MASK_VALUES:
        raise InputError(f"--arm-masks: expected auto, on or off, got {options.arm_masks!r}")
    values = dict(
        use_arm_masks=ARM_MASK_VALUES[options.arm_masks],
        photometric_max=options.photometric_max,
        prior_soft=options.prior_soft,
        fb_max=options.fb_max,
        **grow_values(options),
    )
    method, _, thresholds = default_combination(options)
    if thresholds == "table-iii":
        base = SegmentationConfig.from_beta(0.4 if options.beta is None else options.beta, **values)
    elif method in PRIOR_METHODS:
        base = SegmentationConfig.fused(**values)
    else:
        base = SegmentationConfig.dis_mcor(**values)
    names = ("arm_margin", "c0_min", "r2_min", "tau_s", "std_min", "tau_n", "tau_m", "delta_g")
    return base.with_thresholds(
        prior_min=options.prior_min, **{n: getattr(options, n) for n in names}
    )


def flow_crop_record(estimator) -> dict | None:
    """The region the flow ran on, for ``result.json``: the crop and its scale factor
    (the paper's ROI: the task board scaled 1.5x), or None for the whole image."""
    crop = getattr(estimator, "crop", None)
    if crop is None:
        return None
    return {
        "origin": [int(v) for v in crop.origin],
        "size": [int(v) for v in crop.size],
        "scale_factor": float(crop.scale_factor),
    }


def fall_back_to_mcor(options: SegmentOptions, result: SegmentationResult) -> dict | None:
    """The validated default's fallback: with no ``method``, ``prior`` or ``beta`` and DIS
    flow, a model prior that keeps too little of MCor's union
    (:func:`~cablekit.detect.prior.prior_keeps_mcor`) gives way to MCor with its validated
    thresholds (explicit ``c0_min`` / ``r2_min`` still apply): ``result.config`` is switched
    and the record for ``result.json`` returned; else None."""
    from cablekit.detect.prior import PRIOR_KEPT_MIN, prior_keeps_mcor

    if not takes_segment_default(options) or options.beta is not None:
        return None
    mcor = result.config.with_thresholds(
        **{k: v for k, v in DIS_MCOR_THRESHOLDS.items() if getattr(options, k, None) is None}
    )
    keeps, pixels, share = prior_keeps_mcor(result, mcor)
    if keeps:
        return None
    result.config = mcor
    return {
        "method": "mcor",
        "mcor_pixels": pixels,
        "prior_kept_share": round(share, 4),
        "below": PRIOR_KEPT_MIN,
    }


def regional_fallback_record(result: SegmentationResult, method: str) -> dict | None:
    """The regional fallback of ``mcor_prior`` (:mod:`cablekit.interactive.fallback`), for
    ``result.json``: its share and size bounds and the pixels of MCor's mask it kept per
    action; None for another method, no prior or no fallback in ``result.config``."""
    from cablekit.interactive.fallback import fallback_masks
    from cablekit.interactive.result import fallback_bounds

    if method != "mcor_prior" or result.prior is None or not result.actions:
        return None
    bounds = fallback_bounds(result.config)
    if bounds is None:
        return None
    c0, r2 = (np.stack([getattr(a, k) for a in result.actions]) for k in ("c0", "r2"))
    kept = fallback_masks(c0, r2, result.prior, bounds)
    return {
        "kept_below": bounds.kept_max,
        "min_pixels": bounds.min_pixels,
        "pixels": [int(m.sum()) for m in kept],
    }


def segment_folder(
    sequence_dir: str | Path,
    options: SegmentOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
    warn: Callable[[str], None] | None = None,
    pipeline: Pipeline | None = None,
) -> FolderSegmentation:
    """Segment the sequence in ``sequence_dir`` as ``cablekit segment`` does.

    Parameters
    ----------
    sequence_dir : str or Path
        A CMCor sequence folder.
    options : SegmentOptions, optional
        The command's options (default: its defaults).
    progress : callable, optional
        Called with the number of frames done so far and their total.
    warn : callable, optional
        Called with each warning line (unusable actions); default :func:`warnings.warn`.
    pipeline : callable, optional
        ``pipeline(sequence, flow, config, metric, progress) -> SegmentationResult`` runs the
        frames through the stages (``cablekit replay`` gives them at their recorded times);
        default :func:`~cablekit.interactive.segment_sequence`, online with ``options.online``.

    Returns
    -------
    FolderSegmentation

    Raises
    ------
    CablekitError
        Unreadable sequence, unknown prior, a prior method without a prior, bad options.
    """
    from cablekit.detect.prior import cable_prior, check_prior_source
    from cablekit.flow import sequence_flow_estimator
    from cablekit.interactive import metric_depth_for, vote_image
    from cablekit.io import read_sequence
    from cablekit.sequence import split_actions, unusable_actions

    options = options or SegmentOptions()
    warn = warn or (lambda line: warnings.warn(line, stacklevel=3))
    sequence_dir = Path(sequence_dir)
    config = segmentation_config(options)
    method, prior_source, thresholds = default_combination(options)
    prior_source = check_prior_source(prior_source)
    if method in PRIOR_METHODS and prior_source == "none":
        raise InputError(f"--method {method}: needs --prior model|truth|FILE")
    sequence = read_sequence(sequence_dir)
    metric = metric_depth_for(sequence, options.depth, gripper_depth=options.gripper_depth)
    crop = sequence.metadata.crop if options.crop else None
    estimator = sequence_flow_estimator(options.flow, sequence_dir, crop, **options.flow_settings)
    plan = split_actions(sequence, config.delta_g)
    for line in unusable_actions(sequence, plan):
        warn(line)
    total = sum(len(s) for s in plan)
    report = None if progress is None else (lambda done: progress(done, total))
    result = _run_pipeline(sequence, estimator, config, metric, report, options, pipeline)
    t0 = time.perf_counter()
    result.prior = cable_prior(
        prior_source, sequence.target_frame().rgb, sequence_dir, sequence.name
    )
    if result.online is not None:  # the prior of the target image also follows it
        result.online["prior_s"] = time.perf_counter() - t0
    result.prior_source = prior_source
    fallback = fall_back_to_mcor(options, result)
    method = "mcor" if fallback is not None else method
    masks = result.masks(method)
    width, height = result.image_size
    return FolderSegmentation(
        sequence_dir=sequence_dir,
        sequence=sequence,
        result=result,
        method=method,
        prior_source=prior_source,
        thresholds=thresholds,
        fallback=fallback,
        flow_crop=flow_crop_record(estimator),
        masks=masks,
        votes=vote_image(masks, (height, width)),
        options=options,
        regional_fallback=regional_fallback_record(result, method),
    )


def _run_pipeline(sequence, estimator, config, metric, progress, options, pipeline=None):
    """:func:`segment_sequence` (or ``pipeline``) with the interpreter's switch interval
    shortened.

    The two stages hand the GIL back and forth; a short switch interval keeps the flow
    thread from waiting up to 5 ms behind the correlation thread (process-wide, restored).
    """
    from cablekit.interactive import SessionOptions, segment_sequence

    previous = sys.getswitchinterval()
    sys.setswitchinterval(min(previous, 0.0005))
    try:
        if pipeline is not None:
            return pipeline(sequence, estimator, config, metric, progress)
        return segment_sequence(
            sequence,
            estimator,
            config,
            metric,
            progress=progress,
            options=SessionOptions(threaded=not options.sequential),
            online=options.online,
        )
    finally:
        sys.setswitchinterval(previous)


def write_folder_segmentation(
    out: str | Path, run: FolderSegmentation, sections: dict | None = None
) -> Path:
    """Write ``run`` as a result folder (:mod:`cablekit.interactive.result_folder`).

    The folder holds the float images of every method, ``run.method``'s masks and
    votes, the vote overlay on the target image and ``result.json`` (with how the
    run was reached under ``extra``, and ``sections`` as top-level blocks, such as
    ``replay``). A folder that is not an earlier result is refused.
    """
    from cablekit.detect.prior import model_prior_settings
    from cablekit.interactive.display import vote_overlay_picture
    from cablekit.interactive.result_folder import check_result_directory, write_segmentation_result

    out = Path(out)
    check_result_directory(out)
    sequence, result = run.sequence, run.result
    overlay = vote_overlay_picture(
        sequence.target_frame().rgb,
        run.votes,
        sequence.grasped_segment,
        len(result.actions),
        run.method,
        sequence.name,
    )
    extra = {
        "sequence_dir": str(run.sequence_dir),
        "beta": run.options.beta,
        "arm_masks": run.options.arm_masks,
        "flow_crop": run.flow_crop,
        "combination": {
            "method": run.method,
            "prior": run.prior_source,
            "thresholds": run.thresholds,
            "fallback": run.fallback,
        },
        "regional_fallback": run.regional_fallback,
        "prior_model": model_prior_settings() if run.prior_source == "model" else None,
        "online": {"enabled": run.options.online, **(result.online or {})},
    }
    return write_segmentation_result(
        out, result, run.method, overlay=overlay, extra=extra, sections=sections
    )
