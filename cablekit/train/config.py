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
        if not self.boundary_weight >= 0:
            raise InputError(f"--boundary-weight: expected >= 0, got {self.boundary_weight}")


def default_steps(precision: str) -> int:
    """Steps that reach the shipped model's quality within the hour on two cores: 40000 in
    ``"bfloat16"`` (AMX or AVX-512 BF16 units), 36000 in ``"float32"`` (AVX2 only)."""
    return 40000 if precision == "bfloat16" else 36000
