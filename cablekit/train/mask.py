"""Train CableNet on simulated mask datasets (BCE + Dice), evaluate, export to ONNX.

:func:`train_mask_model` is seeded and reproducible: ``torch.manual_seed``,
a fixed thread count and batches drawn from one ``numpy.random.Generator``.
It reports progress (step, loss, ETA) through a callback, evaluates on the
held-out images, and exports the ONNX model (with its sha256 and the training
record) at every evaluation, so an interrupted run still leaves a model.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cablekit.detect.learned.scores import mask_scores, pooled_iou
from cablekit.errors import InputError
from cablekit.sim.masks import MaskDataset
from cablekit.train import keep_freed_memory, require_torch
from cablekit.train.data import AugmentConfig, ImageSet, load_split, sample_batch
from cablekit.train.export import MODEL_KIND, export_onnx, file_sha256, write_record
from cablekit.train.resume import load_onnx_weights, set_train_mode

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
        if self.precision not in PRECISIONS:
            raise InputError(
                f"--precision: expected one of {', '.join(PRECISIONS)}, got {self.precision!r}"
            )
        if not self.boundary_weight >= 0:
            raise InputError(f"--boundary-weight: expected >= 0, got {self.boundary_weight}")


@dataclass
class Progress:
    """What the progress callback receives."""

    step: int
    steps: int
    loss: float
    elapsed_s: float
    eta_s: float
    holdout_iou: float | None = None


def boundary_band(torch, target):
    """``(B, 1, H, W)`` 0/1 float: pixels within 1 px of a mask boundary (3x3 morphological
    gradient of ``target``)."""
    pool = torch.nn.functional.max_pool2d
    return pool(target, 3, 1, 1) + pool(-target, 3, 1, 1)


def bce_dice_loss(torch, logits, target, dice_weight: float, boundary_weight: float = 0.0):
    """Binary cross-entropy on logits, each pixel within 1 px of a boundary weighted
    ``1 + boundary_weight``, plus ``dice_weight`` x (1 - soft Dice) over the batch."""
    weight = 1.0 + boundary_weight * boundary_band(torch, target) if boundary_weight else None
    bce = torch.nn.functional.binary_cross_entropy_with_logits(logits, target, weight=weight)
    p = torch.sigmoid(logits)
    inter = (p * target).sum()
    dice = 1.0 - (2.0 * inter + 1.0) / (p.sum() + target.sum() + 1.0)
    return bce + dice_weight * dice


def _pad_to_stride(images: np.ndarray, stride: int = 32) -> np.ndarray:
    """Reflect-pad ``(B, 3, H, W)`` on the bottom/right to multiples of ``stride``."""
    h, w = images.shape[2:]
    ph, pw = (-h) % stride, (-w) % stride
    return (
        np.pad(images, ((0, 0), (0, 0), (0, ph), (0, pw)), mode="reflect") if ph or pw else images
    )


def evaluate(torch, model, sets: list[ImageSet], threshold: float = 0.5) -> dict:
    """Pooled and mean IoU, and mean boundary distance, on whole held-out images."""
    scores = []
    model.eval()
    with torch.no_grad():
        for s in sets:
            for i in range(len(s)):
                x = s.images[i].astype(np.float32).transpose(2, 0, 1)[None] / 255.0
                h, w = x.shape[2:]
                prob = model(torch.from_numpy(_pad_to_stride(x)))[0, 0, :h, :w].numpy()
                scores.append(mask_scores(prob > threshold, s.masks[i]))
    model.train()
    if not scores:
        return {}
    dist = [s.boundary_distance_px for s in scores if math.isfinite(s.boundary_distance_px)]
    return {
        "images": len(scores),
        "pooled_iou": pooled_iou(scores),
        "mean_iou": float(np.mean([s.iou for s in scores])),
        "mean_boundary_distance_px": float(np.mean(dist)) if dist else float("nan"),
    }


def resolve_precision(torch, precision: str) -> str:
    """``"auto"`` -> ``"bfloat16"`` where oneDNN has native bfloat16 kernels (AMX or
    AVX-512 BF16), else ``"float32"``; other values unchanged."""
    if precision != "auto":
        return precision
    try:
        native = bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        native = False
    return "bfloat16" if native else "float32"


def default_steps(precision: str) -> int:
    """Steps that reach the shipped model's quality within the hour on two cores: 40000 in
    ``"bfloat16"`` (AMX or AVX-512 BF16 units), 36000 in ``"float32"`` (AVX2 only)."""
    return 40000 if precision == "bfloat16" else 36000


def _learning_rate(config: TrainConfig, step: int) -> float:
    warm = max(config.steps // 20, 1)
    if step < warm:
        return config.learning_rate * (step + 1) / warm
    t = (step - warm) / max(config.steps - warm, 1)
    return config.learning_rate * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * t)))


def train_mask_model(
    datasets: list[MaskDataset],
    out: Path,
    config: TrainConfig,
    report: Callable[[Progress], None] | None = None,
    load_progress: Callable[[int], None] | None = None,
    init: Path | None = None,
) -> dict:
    """Train, evaluate and export; returns the training record (also written beside ``out``).

    Parameters
    ----------
    datasets : list of MaskDataset
    out : Path
        The ONNX file to write; ``<out>.json`` gets the record, ``<out>.sha256`` the hash.
    config : TrainConfig
    report : callable, optional
        Called with a :class:`Progress` every few steps and after each evaluation.
    load_progress : callable, optional
        Called with 1 per image loaded.
    init : Path, optional
        An exported ONNX model of the same widths to continue from (its batch
        norms, folded into the convolutions, stay frozen).
    """
    torch = require_torch()
    from cablekit.train.network import CableNet, NetConfig, conv_flops

    if not datasets:
        raise InputError("--data: expected at least one mask dataset")
    keep_freed_memory()
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    train_sets, held_sets = load_split(datasets, config.holdout, load_progress)
    model = CableNet(NetConfig(tuple(config.widths), tuple(config.extra_blocks)))
    frozen = init is not None
    if frozen:
        load_onnx_weights(torch, model, Path(init))
    precision = resolve_precision(torch, config.precision)
    if config.steps is None:
        config = dataclasses.replace(config, steps=default_steps(precision))
    fast = precision == "bfloat16"
    # channels-last in both precisions: real float32 steps 15-18 % faster on AVX2
    model = model.to(memory_format=torch.channels_last)
    optimiser = torch.optim.AdamW(
        model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
    )
    record = {
        "kind": MODEL_KIND,
        "config": dataclasses.asdict(config),
        "data": [
            {
                "path": str(d.root),
                "seed": d.seed,
                "count": d.count,
                "size": [d.width, d.height],
                "scenes": d.scenes,
            }
            for d in datasets
        ],
        "train_images": sum(len(s) for s in train_sets),
        "holdout_images": sum(len(s) for s in held_sets),
        "precision": precision,
        "gflop_640x480": conv_flops(model, 480, 640) / 1e9,
        "torch": torch.__version__,
        "init": {"model": str(init), "sha256": file_sha256(init)} if frozen else None,
        "history": [],
    }
    set_train_mode(torch, model, frozen)
    start = time.monotonic()
    running = None
    for step in range(config.steps):
        for group in optimiser.param_groups:
            group["lr"] = _learning_rate(config, step)
        images, masks = sample_batch(train_sets, config.batch, rng, config.augment)
        x = torch.from_numpy(images)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=fast):
            logits = model.logits(x.to(memory_format=torch.channels_last))
        loss = bce_dice_loss(
            torch,
            logits.float(),
            torch.from_numpy(masks),
            config.dice_weight,
            config.boundary_weight,
        )
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        value = float(loss.detach())
        running = value if running is None else 0.95 * running + 0.05 * value
        done = step + 1
        elapsed = time.monotonic() - start
        eta = elapsed / done * (config.steps - done)
        if report is not None and (done % 20 == 0 or done == 1):
            report(Progress(done, config.steps, running, elapsed, eta))
        if done % config.eval_every == 0 or done == config.steps:
            metrics = evaluate(torch, model, held_sets)
            set_train_mode(torch, model, frozen)
            record["history"].append(
                {"step": done, "loss": running, "elapsed_s": elapsed, **metrics}
            )
            record["steps_done"] = done
            record["train_seconds"] = elapsed
            record["holdout"] = metrics
            export_onnx(torch, model, out)
            write_record(out, record)
            if report is not None:
                report(
                    Progress(done, config.steps, running, elapsed, eta, metrics.get("pooled_iou"))
                )
    return record
