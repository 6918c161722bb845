"""Settings of ``cablekit train mask``: importable without PyTorch, OpenCV or the
simulator (the command's ``--help`` shows their defaults)."""

from __future__ import annotations

from dataclasses import dataclass, field

from cablekit.errors import InputError
from cablekit.limits import check_threads


@dataclass(frozen=True)
class AugmentConfig:
    """Crop size (px), zoom range, share of crops centred on a cable pixel, colour jitter."""

    crop: int = 192
    scale: tuple[float, float] = (0.5, 1.6)
    cable_centred_probability: float = 0.5
    brightness: float = 0.25
    contrast: float = 0.3
    saturation: float = 0.4
    channel_shuffle_probability: float = 0.3
    grey_probability: float = 0.05


#: Upper bounds of the settings (beyond them a step would not fit in memory, or the
#: value is a typo): crops per step, crop side, channel width, extra blocks, loss weight.
MAX_BATCH, MAX_CROP, MAX_WIDTH, MAX_EXTRA_BLOCKS, MAX_LOSS_WEIGHT = 256, 1024, 512, 8, 100.0

#: ``TrainConfig.precision`` values ("auto": bfloat16 where the CPU has bfloat16 units).
PRECISIONS = ("auto", "float32", "bfloat16")


@dataclass(frozen=True)
class TrainConfig:
    """Training settings.

    Parameters
    ----------
    steps : int or None
        Optimiser steps; ``None`` (default): :func:`default_steps` for the precision used,
        40000 in bfloat16 (the shipped recipe, 48.4 min on two cores with AMX) and 36000 in
        float32 (49.7 min on an AVX2-only CPU and the same quality; the 40000 float32 steps
        took 64.4 min there).
    batch : int
        Crops per step.
    learning_rate : float
        Peak AdamW learning rate (one-cycle schedule: warm-up, cosine decay).
    weight_decay : float
    dice_weight : float
        Loss = BCE + ``dice_weight`` * soft Dice loss.
    boundary_weight : float
        Extra BCE weight of the pixels within 1 px of a mask boundary (0: plain BCE); the
        prior's boundary decides MCor's precision (issue 12).
    holdout : float
        Fraction of each dataset held out for evaluation (its last images).
    seed : int
    threads : int
        PyTorch CPU threads (2: the shipped recipe). On an idle two-core machine 2 threads
        ran 7.4-11.6 steps/s against about 6 for 1 thread; with the other
        core busy, 1 thread was faster. The same seed and thread count give the
        same model.
    eval_every : int
        Steps between evaluations (and exports). They do not change the weights, only
        the time (about 15 s each for 292 held-out images).
    precision : str
        ``"bfloat16"``: the forward pass under CPU autocast in bfloat16 (weights, gradients
        and the optimiser stay float32, and the exported model is float32); 2.3-2.4x faster
        per step than ``"float32"`` on CPUs with AMX or AVX-512 BF16, and 9x
        slower on an AVX2-only CPU (1.78 s against 0.19 s). ``"auto"`` (default)
        picks bfloat16 only where oneDNN reports bfloat16 support (:func:`resolve_precision`);
        the record holds the choice. Both run with channels-last tensors.
    widths : tuple
        CableNet channel widths.
    extra_blocks : tuple
        CableNet's extra encoder blocks at 1/4 ... 1/32 (:class:`NetConfig`).
    augment : AugmentConfig
    """

    steps: int | None = None
    batch: int = 8
    learning_rate: float = 4e-3
    weight_decay: float = 1e-4
    dice_weight: float = 1.0
    boundary_weight: float = 0.0
    holdout: float = 0.05
    seed: int = 0
    threads: int = 2
    eval_every: int = 4000
    precision: str = "auto"
    widths: tuple[int, int, int, int, int] = (16, 24, 40, 64, 96)
    extra_blocks: tuple[int, int, int, int] = (0, 0, 0, 0)
    augment: AugmentConfig = field(default_factory=AugmentConfig)

    def __post_init__(self) -> None:
        for name in ("steps", "batch", "threads", "eval_every"):
            if getattr(self, name) is not None and getattr(self, name) < 1:
                raise InputError(
                    f"--{name.replace('_', '-')}: expected >= 1, got {getattr(self, name)}"
                )
        if self.threads is not None:
            check_threads(self.threads)
        if self.precision not in PRECISIONS:
            raise InputError(
                f"--precision: expected one of {', '.join(PRECISIONS)}, got {self.precision!r}"
            )
        if not 0 <= self.boundary_weight <= MAX_LOSS_WEIGHT:
            raise InputError(
                f"--boundary-weight: expected 0..{MAX_LOSS_WEIGHT:g}, got {self.boundary_weight}"
            )
        if not 0 < self.learning_rate <= 1:
            raise InputError(f"--lr: expected a learning rate in (0, 1], got {self.learning_rate}")
        if not 0 <= self.holdout < 1:
            raise InputError(f"--holdout: expected a fraction in [0, 1), got {self.holdout}")
        if not 0 <= self.seed < 2**32:
            raise InputError(f"--seed: expected 0..{2**32 - 1}, got {self.seed}")
        if self.batch > MAX_BATCH:
            raise InputError(f"--batch: expected at most {MAX_BATCH} crops, got {self.batch}")
        if max(self.widths) > MAX_WIDTH:
            raise InputError(f"--widths: expected channel widths of at most {MAX_WIDTH}")
        if max(self.extra_blocks) > MAX_EXTRA_BLOCKS:
            raise InputError(f"--extra-blocks: expected at most {MAX_EXTRA_BLOCKS} per scale")
        if not 32 <= self.augment.crop <= MAX_CROP or self.augment.crop % 32:
            raise InputError(
                f"--crop: expected a multiple of 32 up to {MAX_CROP}, got {self.augment.crop}"
            )


def default_steps(precision: str) -> int:
    """Steps that reach the shipped model's quality within the hour on two cores: 40000 in
    ``"bfloat16"`` (AMX or AVX-512 BF16 units), 36000 in ``"float32"`` (AVX2 only)."""
    return 40000 if precision == "bfloat16" else 36000


def config_from_dict(values: dict) -> TrainConfig:
    """A :class:`TrainConfig` from its ``dataclasses.asdict`` form (a training record's)."""
    augment = AugmentConfig(
        **{k: tuple(v) if isinstance(v, list) else v for k, v in values["augment"].items()}
    )
    rest = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items() if k != "augment"}
    return TrainConfig(**rest, augment=augment)
