"""Thresholds of interactive segmentation (MCor paper, Table II and Table III).

One frozen dataclass, :class:`SegmentationConfig`, holds every threshold of
MSeg (Eq. 1), MCor (Eq. 2-4) and the no-gripper ablation. The defaults are
Table II and the ``beta = 0.4`` row of Table III (the parameters the paper used
for Fig. 4 and the multi-grasp experiment); :meth:`SegmentationConfig.from_beta`
picks another row of Table III.

Arm masks (not in the paper): the robot arm moves with the gripper, so the
flow of background pixels it covers in image k correlates with ``d_g``. With
``use_arm_masks`` a sample ``(a, k)`` is excluded at a target pixel ``p`` that
the (dilated) arm mask of image k covers; a pixel covered in the action's
reference image is undefined for that action (see
:mod:`cablekit.interactive.moments`). ``use_arm_masks = None`` ("auto") uses
the masks when the sequence has them and its metadata does not flag
``poor_arm_masks``; ``False``, the dataclass default (DESIGN.md: defaults are
the paper's), is the paper's formulation. The commands (``cablekit segment``,
``cablekit evaluate``) default to "auto".
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from cablekit.errors import InputError

#: The paper's three interactive segmentation methods.
PAPER_METHODS = ("mcor", "mseg", "flowstd")
#: MCor and MSeg gated per pixel by a cable prior (not in the paper).
PRIOR_METHODS = ("mcor_prior", "mseg_prior")
#: Every method (``--method`` of ``cablekit segment``).
METHODS = PAPER_METHODS + PRIOR_METHODS

#: ``cablekit segment``'s fused default falls back to MCor alone when the prior keeps less
#: than this share of MCor's union (:func:`cablekit.detect.prior.prior_keeps_mcor`). On 162
#: simulated sequences (validation and test of seeds 6161, 8282, 9393, 7171, 6606 and 4545)
#: the share was at least 0.19 wherever MCor's union had 50 px or more (median 0.62-0.67), so
#: the fallback never changes a simulated result.
PRIOR_KEPT_MIN = 0.1
#: ... and MCor's union has at least this many pixels (fewer say too little either way).
PRIOR_KEPT_MIN_PIXELS = 50

#: Table III of the MCor paper: ``beta -> (tau_s, c0_min, R2_min)`` optimising F_beta on validation.
TABLE_III: dict[float, tuple[float, float, float]] = {
    1.0: (0.31, 0.17, 0.66),
    0.5: (0.47, 0.20, 0.77),
    0.4: (0.47, 0.18, 0.86),
    0.3: (0.47, 0.36, 0.92),
}


#: ``photometric_max`` of ``cablekit segment`` (RGB difference, 0-255; chosen on the
#: simulated validation split, see the README).
PHOTOMETRIC_MAX: float = 30.0

#: Thresholds of the fused method with a CPU flow (DIS): ``mcor_prior`` gated by the shipped
#: model's cable prior and grown along it (:mod:`cablekit.interactive.grow`: along coherent
#: motion and into the pixels the arm hid, both under the seeds' colour check). Chosen by the
#: exact validation search of the seeds (union, beta 0.4) and growing's reported grid on
#: simulated validation sequences only (``benchmarks/choose_defaults.py``; evidence in the
#: README, "Defaults chosen on validation"). Used by ``cablekit explore --flow dis`` and
#: ``cablekit segment --prior model`` (:meth:`SegmentationConfig.fused`). Last chosen over
#: the 24 validation sequences of seeds 6161, 8282 and 6606, with the prior of
#: :func:`cablekit.detect.prior.model_prior`: validation F_0.4 0.755 (0.662 with the same
#: seeds and no growing, the defaults before). The regional fallback
#: (:mod:`cablekit.interactive.fallback`; ``fallback_kept``, ``fallback_pixels``) was chosen
#: on the 12 validation sequences of simulated seeds 5150 and 0 (unchanged for shares up to
#: 0.45) and 12 drawn validation sequences (``tests/drawn_scenes.py``, seeds 101-112: mean
#: F_0.4 0.532 without it, 0.778 with it; flat for shares 0.25-0.4 and 100-400 px).
FUSED_THRESHOLDS: dict[str, float | None] = {
    "c0_min": 0.15,
    "r2_min": 0.82,
    "prior_min": 0.35,
    "grow_c0_min": 0.02,
    "grow_r2_min": 0.2,
    "grow_crossing": 1.6,
    "grow_occluded": 0.5,
    "grow_colour": 12.0,
    "grow_colour_share": 0.1,
    "fallback_kept": 0.35,
    "fallback_pixels": 200.0,
}

#: MCor's thresholds with DIS flow (arm masks, photometric check), chosen the same way.
DIS_MCOR_THRESHOLDS: dict[str, float] = {"c0_min": 0.155, "r2_min": 0.89}

#: ``cablekit segment``'s default with DIS flow: ``(method, prior)``, chosen among MCor, MCor +
#: model prior and MCor + model prior + growing on validation F_0.4: with the prior of the
#: time (one pass at 640 px; today's is :func:`cablekit.detect.prior.model_prior`), MCor + prior
#: led by 0.05 (0.592 against 0.541 over the 16 validation sequences of seeds 6161 and 8282); growing was
#: not chosen. ``--prior none`` gives plain MCor (:data:`DIS_MCOR_THRESHOLDS`).
SEGMENT_DEFAULT: tuple[str, str] = ("mcor_prior", "model")


#: Upper bounds of :class:`SegmentationConfig` (beyond them the value is a typo, and the
#: arm mask's dilation or float32 flow thresholds would overflow or take minutes): the
#: gripper sub-sampling distance, the arm margin and the flow thresholds in pixels.
MAX_DELTA_G_M = 1.0
MAX_ARM_MARGIN_PX = 100.0
MAX_FLOW_PX = 10000.0
_PX = ("tau_m", "tau_n", "fb_max")


@dataclass(frozen=True)
class SegmentationConfig:
    """Every threshold of MSeg, MCor and the no-gripper ablation.

    Parameters
    ----------
    delta_g : float
        Minimum gripper sample displacement, metres (Table II: 0.001).
    tau_m : float
        MSeg motion threshold on ``|phi_ak - phi_a1|``, pixels (Eq. 1, Table II: 2.0).
    tau_n : float
        MCor noise suppression threshold, pixels (Table II: 0.67); relative flow
        with ``|r| <= tau_n`` is set to 0.
    tau_s : float
        MSeg relative segmentation count threshold, ``0 <= tau_s <= 1`` (Table III).
    c0_min : float
        MCor interactivity threshold on ``|c0|`` (dimensionless: metres of
        flow per metre of gripper motion; Table III).
    r2_min : float
        MCor coefficient-of-determination threshold (Table III).
    std_min : float
        No-gripper ablation: threshold on the standard deviation of the
        projected metric flow ``d_phi``, metres. Not given by the paper; the
        default 0.003 m is ~2 px at 1 m with the CMCor camera (a cable moved
        +-10 px by a triangle wave has a std of ~6 px).
    use_arm_masks : bool or None
        Exclude arm-covered samples (True), never (False, the default: the
        paper's formulation, Eq. 1-4 as written), or None ("auto": when the
        sequence has arm masks and ``poor_arm_masks`` is not True; resolved by
        :meth:`resolve_arm_masks`). Not in the paper.
    arm_margin : float
        Dilation radius of the arm mask, pixels (default 4): flow errors
        spread a few pixels around the arm's edge.
    arm_follow_flow : bool
        Also exclude a sample where the dilated arm mask of image k covers
        ``p + phi_ak(p)`` (the point p is matched to), not only ``p``.
    min_valid_samples : float
        A pixel with excluded samples is undefined (NaN) for an action when
        fewer than ``max(min_valid_samples, min_valid_fraction * N_a)`` of its
        samples are valid (default 3).
    min_valid_fraction : float
        See ``min_valid_samples`` (default 0.25, in [0, 1]).
    photometric_max : float or None
        Photometric consistency check (not in the paper; see
        :mod:`cablekit.interactive.photometric`): a moving sample whose
        flow-matched colour in image k differs from the target's by more than
        this (any RGB channel, 0-255) is excluded at that pixel, like an
        arm-covered one. None (the default: the paper's formulation) turns
        the check off; ``cablekit segment`` uses :data:`PHOTOMETRIC_MAX`.
    fb_max : float or None
        Forward-backward consistency check (not in the paper;
        :mod:`cablekit.interactive.consistency`): a moving sample with
        ``|f(p) + b(p + f(p))| > fb_max`` pixels is excluded at that pixel. It
        needs the backward flow, a second flow per sample. None (default): off.
    prior_min : float
        Cable-prior gate of ``mcor_prior`` / ``mseg_prior``: a pixel can be
        segmented only where the target image's cable probability exceeds it
        (in [0, 1]; default 0.5). Not in the paper.
    prior_soft : bool
        Soft gating: also multiply the score (``|c0|``, ``S_a``) by the
        probability before its threshold (default False: hard gate only).
    grow_c0_min : float or None
        Seed growing of ``mcor_prior`` (:mod:`cablekit.interactive.grow`): the
        lower bound on ``|c0|`` of a grown pixel; None (default): no growing.
    grow_r2_min : float
        Lower bound on ``R^2`` of a grown pixel (default 0.4).
    grow_crossing : float
        Crossing guard: pixels where the prior is wider than this many times
        the seeds' typical half-width are not entered (default 1.6; ``inf``: no guard).
    grow_occluded : float or None
        Growing also enters the pixels an action cannot see (too few valid
        samples, mostly under the arm) where the prior exceeds this; None
        (default): not entered.
    grow_colour : float or None
        Colour check of growing (:mod:`cablekit.interactive.grow`): the seeds
        and every grown pixel must lie within this CIELAB Delta E of the seeds'
        shared colours in the target image; None (default): no check.
    grow_colour_share : float
        Share of the seeds a shared colour needs within ``grow_colour`` (in
        [0, 1]; default 0.05).
    fallback_kept : float or None
        Regional fallback of ``mcor_prior`` (:mod:`cablekit.interactive.fallback`):
        a region of MCor's mask (at ``fallback_c0_min``, ``fallback_r2_min``) of
        which the prior keeps less than this share (in [0, 1]) is kept as MCor
        segments it; None (default): no fallback.
    fallback_pixels : float
        ... when the region has at least this many pixels (default 200).
    fallback_c0_min, fallback_r2_min : float
        MCor's thresholds of the fallback's regions (default
        :data:`DIS_MCOR_THRESHOLDS`, MCor's validated ones with DIS).
    """

    delta_g: float = 0.001
    tau_m: float = 2.0
    tau_n: float = 0.67
    tau_s: float = 0.47
    c0_min: float = 0.18
    r2_min: float = 0.86
    std_min: float = 0.003
    use_arm_masks: bool | None = False
    arm_margin: float = 4.0
    arm_follow_flow: bool = False
    min_valid_samples: float = 3.0
    min_valid_fraction: float = 0.25
    photometric_max: float | None = None
    fb_max: float | None = None
    prior_min: float = 0.5
    prior_soft: bool = False
    grow_c0_min: float | None = None
    grow_r2_min: float = 0.4
    grow_crossing: float = 1.6
    grow_occluded: float | None = None
    grow_colour: float | None = None
    grow_colour_share: float = 0.05
    fallback_kept: float | None = None
    fallback_pixels: float = 200.0
    fallback_c0_min: float = DIS_MCOR_THRESHOLDS["c0_min"]
    fallback_r2_min: float = DIS_MCOR_THRESHOLDS["r2_min"]

    def __post_init__(self) -> None:
        for name in _FLAGS:
            value = getattr(self, name)
            if value is not None and not isinstance(value, bool | np.bool_):
                raise InputError(f"{name}: expected True, False or None, got {value!r}")
        for name in _FLAGS[1:]:
            if getattr(self, name) is None:
                raise InputError(f"{name}: expected True or False, got None")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _FLAGS or (f.name in _OPTIONAL and value is None):
                continue
            infinite_ok = f.name == "grow_crossing" and value == np.inf
            if (
                not isinstance(value, int | float)
                or not (np.isfinite(value) or infinite_ok)
                or value < 0
            ):
                raise InputError(f"{f.name}: expected a finite non-negative number, got {value!r}")
        if not 0 < self.delta_g <= MAX_DELTA_G_M:
            raise InputError(
                f"delta_g: expected a positive number of metres up to {MAX_DELTA_G_M:g}, "
                f"got {self.delta_g}"
            )
        for name in ("r2_min", "grow_r2_min", "fallback_r2_min"):
            if getattr(self, name) > 1:
                raise InputError(f"{name}: expected a value in [0, 1], got {getattr(self, name)}")
        for name, most in (("arm_margin", MAX_ARM_MARGIN_PX), *((n, MAX_FLOW_PX) for n in _PX)):
            value = getattr(self, name)
            if value is not None and value > most:
                raise InputError(f"{name}: expected at most {most:g} pixels, got {value}")
        if self.tau_s > 1:
            raise InputError(f"tau_s: expected a value in [0, 1], got {self.tau_s}")
        for name in ("prior_min", "grow_occluded", "grow_colour_share", "fallback_kept"):
            value = getattr(self, name)
            if value is not None and value > 1:
                raise InputError(f"{name}: expected a value in [0, 1], got {value}")
        if self.min_valid_fraction > 1:
            raise InputError(
                f"min_valid_fraction: expected a value in [0, 1], got {self.min_valid_fraction}"
            )

    @classmethod
    def from_beta(cls, beta: float, **overrides: float | bool | None) -> SegmentationConfig:
        """The Table III row optimising ``F_beta`` (``beta`` in 1.0, 0.5, 0.4, 0.3).

        Parameters
        ----------
        beta : float
            F-score weight of recall; the row's ``tau_s, c0_min, R2_min`` are used.
        **overrides
            Any other field, e.g. ``std_min=0.004``.

        Examples
        --------
        >>> SegmentationConfig.from_beta(0.3).c0_min
        0.36
        """
        for key, (tau_s, c0_min, r2_min) in TABLE_III.items():
            if abs(float(beta) - key) < 1e-9:
                values = {"tau_s": tau_s, "c0_min": c0_min, "r2_min": r2_min}
                values.update(overrides)
                return cls(**values)
        raise InputError(
            f"beta: expected one of the Table III rows {sorted(TABLE_III)}, got {beta}"
        )

    @classmethod
    def dis_mcor(cls, **overrides: float | bool | None) -> SegmentationConfig:
        """MCor's validated config for DIS flow: :data:`DIS_MCOR_THRESHOLDS`, arm masks
        "auto", the photometric check at :data:`PHOTOMETRIC_MAX`, Table II otherwise."""
        return cls._for_dis(DIS_MCOR_THRESHOLDS, overrides)

    @classmethod
    def fused(cls, **overrides: float | bool | None) -> SegmentationConfig:
        """The fused method's config for DIS flow: :data:`FUSED_THRESHOLDS`, arm masks
        "auto", the photometric check at :data:`PHOTOMETRIC_MAX`, Table II otherwise.

        Examples
        --------
        >>> cfg = SegmentationConfig.fused()
        >>> cfg.use_arm_masks is None, cfg.photometric_max, cfg.c0_min == FUSED_THRESHOLDS["c0_min"]
        (True, 30.0, True)
        """
        return cls._for_dis(FUSED_THRESHOLDS, overrides)

    @classmethod
    def _for_dis(cls, thresholds: dict, overrides: dict) -> SegmentationConfig:
        """Table II with ``thresholds``, arm masks "auto", the photometric check at
        :data:`PHOTOMETRIC_MAX` and then ``overrides``."""
        values: dict = {
            "tau_s": TABLE_III[0.4][0],
            "use_arm_masks": None,
            "photometric_max": PHOTOMETRIC_MAX,
            **thresholds,
            **overrides,
        }
        return cls(**values)

    def with_thresholds(self, **changes: float | None) -> SegmentationConfig:
        """A copy with the given fields replaced; ``None`` values are ignored."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def resolve_arm_masks(
        self, has_arm_masks: bool, poor_arm_masks: bool | None = None
    ) -> SegmentationConfig:
        """A copy with ``use_arm_masks`` decided (True or False) for one sequence.

        ``None`` ("auto") becomes True when the sequence has arm masks and
        ``poor_arm_masks`` is not True; an explicit value is kept.

        Raises
        ------
        InputError
            ``use_arm_masks`` is True but the sequence has no arm masks.
        """
        if self.use_arm_masks is None:
            return replace(self, use_arm_masks=bool(has_arm_masks) and poor_arm_masks is not True)
        if self.use_arm_masks and not has_arm_masks:
            raise InputError("use_arm_masks: requested, but the sequence has no arm masks")
        return replace(self, use_arm_masks=bool(self.use_arm_masks))

    def to_dict(self) -> dict[str, float | bool | None]:
        """Every field: floats, and the flags as bool (``use_arm_masks``: None = auto)."""
        out: dict[str, float | bool | None] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = _field_value(f.name, value)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> SegmentationConfig:
        """Inverse of :meth:`to_dict`; unknown keys are ignored, missing ones take defaults.

        A result written before arm masks existed has no ``use_arm_masks``
        key and reads as the default, False (the paper's formulation, which it used).
        """
        names = {f.name for f in fields(cls)}
        values: dict = {}
        for k, v in data.items():
            if k not in names:
                continue
            values[k] = _field_value(k, v)
        return cls(**values)


#: Fields of :class:`SegmentationConfig` that are flags, not numbers.
_FLAGS = ("use_arm_masks", "arm_follow_flow", "prior_soft")
#: Number fields that may be None (off).
_OPTIONAL = (
    "photometric_max", "fb_max", "grow_c0_min", "grow_occluded", "grow_colour", "fallback_kept"
)  # fmt: skip


def _field_value(name: str, value: object) -> float | bool | None:
    """A field's value as stored in JSON: flags as bool, numbers as float, None kept."""
    if value is None:
        return None
    return bool(value) if name in _FLAGS else float(value)  # type: ignore[arg-type]
