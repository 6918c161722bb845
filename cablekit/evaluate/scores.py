"""The per-action float images an evaluation thresholds, and the masks they give.

A :class:`SequenceScores` holds, for one sequence, what the segmentation
stored per action a (Sec. III of paper 000): the MCor coefficient c_{a,0} and
coefficient of determination R_a^2 (Eq. 4), the MSeg count S_a and sample
count N_a (Eq. 1), and the standard deviation of the metric flow displacement
d_phi (the no-gripper ablation), together with the ground truth of the target
image. The masks below are the paper's definitions:

- MSeg:    M_a = [S_a > tau_s N_a]
- MCor:    M_a = [|c_{a,0}| > c0_min] and [R_a^2 > R2_min]
- no-gripper ablation: M_a = [std(d_phi) > std_min]
- with a cable prior P of the target image (not in the paper): ``mcor_prior``
  and ``mseg_prior`` are MCor and MSeg where also P > prior_min (with soft
  gating the score is multiplied by P first).

NaN (undefined) never passes a threshold. Comparisons run in the dtype of
the stored image (a float32 image is compared with float32 thresholds), the
same as ``image > threshold`` with a Python float in NumPy 2, so the fast
threshold search (:mod:`cablekit.evaluate.search`) and these masks agree pixel
for pixel. The thresholding itself is :mod:`cablekit.interactive.result`'s
(:func:`~cablekit.interactive.result.mcor_masks` etc.), the one implementation
shared with ``cablekit segment``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.fallback import fallback_from
from cablekit.interactive.grow import growth_from
from cablekit.interactive.result import (
    PRIOR_METHODS,
    flowstd_masks,
    mcor_masks,
    mcor_prior_masks,
    mseg_masks,
    mseg_prior_masks,
)

#: The paper's methods (``--methods`` of the evaluation; the claims are checked on them).
METHODS = ("mseg", "flowstd", "mcor")
#: Every method in table order: the paper's, then those gated by a cable prior.
ALL_METHODS = (*METHODS, "mseg_prior", "mcor_prior")
#: Table labels of the methods (Table IV of paper 000).
METHOD_LABELS = {
    "mseg": "MSeg",
    "flowstd": "No gripper ablation",
    "mcor": "MCor",
    "mseg_prior": "MSeg + prior",
    "mcor_prior": "MCor + prior",
}
#: Names of each method's thresholds, in the order of :func:`method_masks` arguments.
METHOD_THRESHOLDS = {
    "mseg": ("tau_s",),
    "flowstd": ("std_min",),
    "mcor": ("c0_min", "r2_min"),
    "mseg_prior": ("tau_s", "prior_min"),
    "mcor_prior": ("c0_min", "r2_min", "prior_min"),
}


@dataclass(frozen=True)
class SequenceScores:
    """Per-action float images of one sequence and its ground truth.

    Attributes
    ----------
    name : str
        Sequence name.
    ground_truth : (H, W) bool
        Annotation of the grasped cable in the target image.
    c0 : (A, H, W) float
        MCor slope c_{a,0} of Eq. 4 (metres of flow per metre of gripper motion; NaN where undefined).
    r2 : (A, H, W) float
        Coefficient of determination R_a^2 of the Eq. 4 fit (NaN where undefined).
    mseg_count : (A, H, W) float or int
        S_a of Eq. 1: number of samples with |r| > tau_m.
    n_samples : (A,) int
        N_a, the number of samples of each action after delta_g sub-sampling.
    flow_std : (A, H, W) float
        Standard deviation of d_phi (no-gripper ablation; NaN where undefined).
    prior : (H, W) float32 or None
        Cable probability of the target image in [0, 1] (the prior methods need it).
    prior_soft : bool
        Soft gating of the prior methods (the score multiplied by the probability).
    target_image : (H, W, 3) uint8 or None
        The RGB target image (growing's colour check needs it).
    """

    name: str
    ground_truth: np.ndarray
    c0: np.ndarray
    r2: np.ndarray
    mseg_count: np.ndarray
    n_samples: np.ndarray
    flow_std: np.ndarray
    prior: np.ndarray | None = None
    prior_soft: bool = False
    target_image: np.ndarray | None = None

    def __post_init__(self) -> None:
        gt = np.asarray(self.ground_truth)
        if self.prior is not None and np.shape(self.prior) != gt.shape:
            raise InputError(
                f"{self.name}: prior must be {gt.shape[0]}x{gt.shape[1]}, got {np.shape(self.prior)}"
            )
        if gt.ndim != 2:
            raise InputError(f"{self.name}: ground_truth must be HxW, got shape {gt.shape}")
        for field in ("c0", "r2", "mseg_count", "flow_std"):
            arr = getattr(self, field)
            if arr.ndim != 3 or arr.shape[1:] != gt.shape:
                raise InputError(
                    f"{self.name}: {field} must be (A, {gt.shape[0]}, {gt.shape[1]}), got {arr.shape}"
                )
        if np.asarray(self.n_samples).shape != (self.c0.shape[0],):
            raise InputError(
                f"{self.name}: n_samples must have one entry per action ({self.c0.shape[0]})"
            )

    @property
    def n_actions(self) -> int:
        return int(self.c0.shape[0])

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.ground_truth.shape)


def mseg_action_masks(scores: SequenceScores, tau_s: float) -> np.ndarray:
    """MSeg masks M_a = [S_a > tau_s N_a] (Eq. 1), shape (A, H, W) bool."""
    return mseg_masks(scores.mseg_count, scores.n_samples, tau_s)


def mcor_action_masks(scores: SequenceScores, c0_min: float, r2_min: float) -> np.ndarray:
    """MCor masks M_a = [|c_{a,0}| > c0_min] and [R_a^2 > R2_min] (Sec. III-B), (A, H, W) bool."""
    return mcor_masks(scores.c0, scores.r2, c0_min, r2_min)


def flowstd_action_masks(scores: SequenceScores, std_min: float) -> np.ndarray:
    """No-gripper ablation masks M_a = [std(d_phi) > std_min], (A, H, W) bool."""
    return flowstd_masks(scores.flow_std, std_min)


def method_masks(scores: SequenceScores, method: str, thresholds: dict[str, float]) -> np.ndarray:
    """Per-action masks (A, H, W) bool of ``method`` at the named ``thresholds``.

    ``mcor_prior`` is grown along the prior when ``thresholds`` names growing
    (:func:`~cablekit.interactive.grow.growth_from`), and falls back to MCor region by
    region when they name ``fallback_kept`` (:func:`~cablekit.interactive.fallback.fallback_from`,
    as the fixed defaults do).
    """
    if method in PRIOR_METHODS:
        if scores.prior is None:
            raise InputError(f"{scores.name}: method {method} needs a cable prior")
        if method == "mcor_prior":
            t3 = (thresholds["c0_min"], thresholds["r2_min"], thresholds["prior_min"])
            return mcor_prior_masks(
                scores.c0,
                scores.r2,
                scores.prior,
                t3,
                scores.prior_soft,
                growth_from(thresholds),
                scores.target_image,
                fallback_from(thresholds),
            )
        t2 = (thresholds["tau_s"], thresholds["prior_min"])
        return mseg_prior_masks(
            scores.mseg_count, scores.n_samples, scores.prior, t2, scores.prior_soft
        )
    if method == "mseg":
        return mseg_action_masks(scores, thresholds["tau_s"])
    if method == "mcor":
        return mcor_action_masks(scores, thresholds["c0_min"], thresholds["r2_min"])
    if method == "flowstd":
        return flowstd_action_masks(scores, thresholds["std_min"])
    raise InputError(f"method: expected one of {ALL_METHODS}, got {method!r}")


def scores_from_result(
    result: object,
    ground_truth: np.ndarray,
    prior: np.ndarray | None = None,
    prior_soft: bool = False,
    target_image: np.ndarray | None = None,
) -> SequenceScores:
    """:class:`SequenceScores` of a :class:`cablekit.interactive.SegmentationResult`.

    Parameters
    ----------
    result : SegmentationResult
        Its ``actions`` (ActionResult: ``c0``, ``r2``, ``mseg_count``,
        ``flow_std``, ``n_samples``) in the target frame.
    ground_truth : (H, W) bool
        The annotation of the target image.
    prior : (H, W) float32, optional
        Cable prior of the target image (default: the result's own, if any).
    prior_soft : bool
        Soft gating of the prior methods.
    target_image : (H, W, 3) uint8, optional
        The RGB target image (default: the result's own, if any).

    Raises
    ------
    InputError
        The result has no action or its images differ in size from the ground truth.
    """
    actions = list(result.actions)  # type: ignore[attr-defined]
    name = str(getattr(result, "sequence", ""))
    if not actions:
        raise InputError(f"{name}: the segmentation result has no action")
    gt = np.asarray(ground_truth, dtype=bool)
    if actions[0].c0.shape != gt.shape:
        raise InputError(
            f"{name}: segmentation images are {actions[0].c0.shape[::-1]} (w, h) but the "
            f"annotation is {gt.shape[::-1]}"
        )
    return SequenceScores(
        name=name,
        ground_truth=gt,
        c0=np.stack([a.c0 for a in actions]),
        r2=np.stack([a.r2 for a in actions]),
        mseg_count=np.stack([a.mseg_count for a in actions]),
        n_samples=np.array([int(a.n_samples) for a in actions]),
        flow_std=np.stack([a.flow_std for a in actions]),
        prior=prior if prior is not None else getattr(result, "prior", None),
        prior_soft=bool(prior_soft),
        target_image=(
            target_image if target_image is not None else getattr(result, "target_image", None)
        ),
    )
