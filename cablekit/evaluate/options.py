"""What an evaluation run is asked to do: :class:`EvaluationOptions` (paper 000, Sec. V).

The options of :func:`cablekit.evaluate.run_evaluation` and of ``cablekit
evaluate``: the flow estimator, the depth of Eq. 3, the sample exclusions
(arm masks, photometric check) that key the segmentation cache, the methods and
F-beta weights of the threshold search (Table III), and how much to draw.
"""

from __future__ import annotations

from dataclasses import dataclass

from cablekit.errors import InputError
from cablekit.evaluate.metrics import PAPER_BETAS
from cablekit.evaluate.scores import METHODS
from cablekit.interactive.config import PHOTOMETRIC_MAX

#: Flow estimators the evaluation accepts (those that need no extra option).
FLOW_CHOICES = ("dis", "farneback", "oracle", "tvl1", "deepflow", "rlof")

#: ``arm_masks`` values and the ``SegmentationConfig.use_arm_masks`` they give.
ARM_MASK_VALUES = {"off": False, "on": True, "auto": None}
ARM_MASK_CHOICES = tuple(ARM_MASK_VALUES)
#: Depth of Eq. 3 (``metric_depth_for``).
DEPTH_CHOICES = ("gripper", "pixel")
#: The orders a sequence is segmented in: offline (every flow from the target, paper 000)
#: and online (:mod:`cablekit.interactive.online`: flowed as frames arrive).
ORDERS = ("offline", "online")
#: ``cablekit evaluate --online``'s help.
ONLINE_HELP = (
    "also segment every sequence online (each frame flowed against its action's first image "
    "as it arrives, cablekit segment --online) and give each method's online rows beside the "
    "offline ones: thresholds searched per order, Tables III and IV, the latency after the "
    "target beside Table VI (the offline cache is reused)"
)


def protocol_defaults(paper: bool) -> dict:
    """The defaults of the options that the paper's protocol sets otherwise.

    Parameters
    ----------
    paper : bool
        True: the paper's formulation (no arm masks, no photometric check, no prior).
        False: ``cablekit segment``'s validated defaults.

    Returns
    -------
    dict
        ``arm_masks``, ``photometric_max`` and ``prior``.
    """
    if paper:
        return {"arm_masks": "off", "photometric_max": None, "prior": "none"}
    return {"arm_masks": "auto", "photometric_max": PHOTOMETRIC_MAX, "prior": "model"}


@dataclass(frozen=True)
class EvaluationOptions:
    """Options of :func:`~cablekit.evaluate.run_evaluation`.

    Parameters
    ----------
    flow : str
        Flow estimator name (``"dis"``; ``"oracle"`` reads the simulator's ground truth).
    jobs : int
        Sequences segmented in parallel processes (each also runs its two pipeline threads).
    ray : str or None
        None: local processes. Otherwise the Ray cluster address (``""`` = a local Ray
        instance); see :class:`cablekit.executor.ExecutorConfig`.
    methods : tuple of str
        Methods to evaluate, any of "mseg", "flowstd", "mcor".
    betas : tuple of float
        F-beta weights of the threshold search (Table III).
    depth : str
        Eq. 3 depth: "gripper" (the paper's experiments) or "pixel".
    arm_masks : str
        "auto" (default, as ``cablekit segment``: on for sequences with arm masks
        and without ``poor_arm_masks``), "on" (exclude samples where the dilated
        arm mask covers a pixel; every sequence needs arm masks) or "off" (the
        paper's formulation). Part of the cache key.
    photometric_max : float or None
        Photometric consistency check (``SegmentationConfig.photometric_max``);
        :data:`~cablekit.interactive.config.PHOTOMETRIC_MAX` by default, as
        ``cablekit segment``; None is off, the paper's formulation. Part of the
        cache key.
    fb_max : float or None
        Forward-backward consistency check, pixels (``SegmentationConfig.fb_max``);
        None (default) is off. Part of the cache key.
    prior : str
        Cable prior of each target image (:mod:`cablekit.detect.prior`):
        "none" (default), "model", "truth" (the simulator's cable masks) or a
        folder of ``<sequence>.png|.npy``. With a prior the methods ``mcor_prior``
        and ``mseg_prior`` are added (beside ``mcor`` and ``mseg``). Not part of
        the cache key (the prior gates the stored images).
    prior_soft : bool
        Soft gating of the prior methods (the score multiplied by the probability).
    grow : bool
        Seed growing of ``mcor_prior`` (:mod:`cablekit.interactive.grow`); its bounds
        are searched on validation on a reported grid (:mod:`cablekit.evaluate.grow_search`).
    objective : str
        Threshold-search objective: "mean" (default, the paper's: mean F-beta over
        validation sequences) or "pooled" (F-beta of the summed counts).
    score_mask : bool
        Also score the learned cable mask and the Sato / Frangi ridge baselines on
        every target image against the simulator's instance masks
        (:mod:`cablekit.evaluate.mask_scoring`, ``mask_scores.csv``); needs test
        sequences with ``ground_truth/instance_mask_*.png``. Not part of the cache key.
    table_v : bool
        The Table V analogue (:mod:`cablekit.evaluate.passive`, ``table_v.csv``): the
        cable instance nearest the grasp point in each test target image, from the
        learned cable mask and (on simulated sequences) from the simulator's cable
        masks, beside MCor's rows. On by default; not part of the cache key.
    online : bool
        Also segment every sequence online (:mod:`cablekit.interactive.online`: each
        frame flowed against its action's first image as it arrives, mapped into the
        target frame when the target arrives) and evaluate that order as rows of its
        own beside the offline ones: thresholds searched on validation for each order,
        Tables III and IV with an ``order`` field, the latency after the target beside
        Table VI. The online results are cached in a folder of their own (the offline
        cache is reused). Off by default; refused with the oracle flow.
    panels : int or None
        Fig. 4-style panels to draw (validation then test sequences); None: all.
    progress : bool
        Show a tqdm progress bar and print what is done on stderr.
    command : str
        The command line recorded in the report.
    """

    flow: str = "dis"
    jobs: int = 1
    ray: str | None = None
    methods: tuple[str, ...] = METHODS
    betas: tuple[float, ...] = PAPER_BETAS
    depth: str = "gripper"
    arm_masks: str = "auto"
    photometric_max: float | None = PHOTOMETRIC_MAX
    fb_max: float | None = None
    prior: str = "none"
    prior_soft: bool = False
    grow: bool = False
    objective: str = "mean"
    score_mask: bool = False
    table_v: bool = True
    online: bool = False
    panels: int | None = None
    progress: bool = True
    command: str = ""

    def check(self) -> EvaluationOptions:
        """Raise :class:`~cablekit.errors.InputError` naming the first invalid option."""
        bad = [m for m in self.methods if m not in METHODS]
        if not self.methods or bad:
            got = repr(bad[0]) if bad else "nothing"
            raise InputError(f"--methods: expected a subset of {','.join(METHODS)}, got {got}")
        if not self.betas or any(not b > 0 for b in self.betas):
            raise InputError("--betas: expected positive numbers")
        if self.jobs < 1:
            raise InputError(f"--jobs: expected at least 1, got {self.jobs}")
        if self.photometric_max is not None and not self.photometric_max >= 0:
            raise InputError(
                f"--photometric-max: expected a non-negative number, got {self.photometric_max}"
            )
        if self.fb_max is not None and not self.fb_max >= 0:
            raise InputError(f"--fb-max: expected a non-negative number, got {self.fb_max}")
        if self.arm_masks not in ARM_MASK_VALUES:
            raise InputError(
                f"--arm-masks: expected one of {', '.join(ARM_MASK_CHOICES)}, "
                f"got {self.arm_masks!r}"
            )
        if self.depth not in DEPTH_CHOICES:
            raise InputError(
                f"--depth: expected one of {', '.join(DEPTH_CHOICES)}, got {self.depth!r}"
            )
        from cablekit.detect.prior import check_prior_source
        from cablekit.evaluate.search import OBJECTIVES

        check_prior_source(self.prior)
        if self.grow and self.prior == "none":
            raise InputError("--grow: needs a cable prior (--prior model|truth|DIR)")
        if self.objective not in OBJECTIVES:
            raise InputError(
                f"--objective: expected one of {', '.join(OBJECTIVES)}, got {self.objective!r}"
            )
        if self.online and self.flow == "oracle":
            raise InputError(
                "--online: the oracle flow holds flows from the target image only; "
                "use a computed flow (--flow dis)"
            )
        if self.panels is not None and self.panels < 0:
            raise InputError(f"--panels: expected 0 or more, got {self.panels}")
        return self

    def orders(self) -> tuple[str, ...]:
        """The orders evaluated: ``("offline",)``, with ``online`` also ``"online"``."""
        return ORDERS if self.online else ORDERS[:1]

    def evaluated_methods(self) -> tuple[str, ...]:
        """``methods`` plus, with a prior, ``mseg_prior`` / ``mcor_prior`` for ``mseg`` / ``mcor``."""
        if self.prior == "none":
            return tuple(self.methods)
        extra = tuple(f"{m}_prior" for m in ("mseg", "mcor") if m in self.methods)
        return tuple(self.methods) + extra
