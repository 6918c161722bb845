"""Train CableNet on simulated mask datasets (BCE + Dice), evaluate, export to ONNX.

:func:`train_mask_model` is seeded and reproducible: ``torch.manual_seed``,
a fixed thread count and batches drawn from one ``numpy.random.Generator``.
It reports progress (step, loss, ETA) through a callback, evaluates on the
held-out images, and exports the ONNX model (with its sha256 and the training
record) and a checkpoint (:mod:`cablekit.train.checkpoint`) at every
evaluation, so an interrupted run still leaves a model, and a run resumed from
the checkpoint goes on as if it had never stopped.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablekit.detect.learned.scores import mask_scores, pooled_iou
from cablekit.errors import InputError
from cablekit.sim.masks import MaskDataset
from cablekit.train import keep_freed_memory, require_torch
from cablekit.train.checkpoint import (
    check_same_data,
    checkpoint_path,
    load_checkpoint,
    save_checkpoint,
    training_state,
)
from cablekit.train.config import TrainConfig, config_from_dict, default_steps
from cablekit.train.data import ImageSet, load_split, sample_batch
from cablekit.train.export import MODEL_KIND, export_onnx, file_sha256, write_record
from cablekit.train.resume import load_onnx_weights, set_train_mode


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


def _learning_rate(config: TrainConfig, step: int) -> float:
    warm = max(config.steps // 20, 1)
    if step < warm:
        return config.learning_rate * (step + 1) / warm
    t = (step - warm) / max(config.steps - warm, 1)
    return config.learning_rate * (0.02 + 0.98 * 0.5 * (1 + math.cos(math.pi * t)))


def new_record(torch, config, datasets, train_sets, held_sets, precision, model, init) -> dict:
    """The training record of a new run (its history empty)."""
    from cablekit.train.network import conv_flops

    return {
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
        "init": {"model": str(init), "sha256": file_sha256(init)} if init is not None else None,
        "history": [],
    }


def train_mask_model(
    datasets: list[MaskDataset],
    out: Path,
    config: TrainConfig,
    report: Callable[[Progress], None] | None = None,
    load_progress: Callable[[int], None] | None = None,
    init: Path | None = None,
    resume: Path | None = None,
    minutes: float | None = None,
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
    resume : Path, optional
        A checkpoint of an earlier run on the same datasets: its config, weights,
        optimiser, schedule, generators and record are restored, and ``config`` and
        ``init`` are not used.
    minutes : float, optional
        End this run (evaluated, exported and checkpointed) after about this many
        minutes of steps; ``resume`` goes on from there.
    """
    torch = require_torch()
    from cablekit.train.network import CableNet, NetConfig

    if not datasets:
        raise InputError("--data: expected at least one mask dataset")
    keep_freed_memory()
    state = load_checkpoint(torch, resume) if resume is not None else None
    if state is not None:
        config = config_from_dict(state["record"]["config"])
        init = None
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    rng = np.random.default_rng(config.seed)
    train_sets, held_sets = load_split(datasets, config.holdout, load_progress)
    model = CableNet(NetConfig(tuple(config.widths), tuple(config.extra_blocks)))
    frozen = init is not None if state is None else bool(state["frozen"])
    if init is not None:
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
    record = new_record(torch, config, datasets, train_sets, held_sets, precision, model, init)
    first = 0
    if state is not None:
        check_same_data(state, record["data"], Path(resume))
        model.load_state_dict(state["model"])
        optimiser.load_state_dict(state["optimiser"])
        rng.bit_generator.state = state["numpy_rng"]
        torch.set_rng_state(state["torch_rng"])
        record = state["record"]
        first = int(state["step"])
    earlier = float(record.get("train_seconds", 0.0))
    set_train_mode(torch, model, frozen)
    start = time.monotonic()
    running = record["history"][-1]["loss"] if record["history"] else None
    for step in range(first, config.steps):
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
        run_s = time.monotonic() - start
        elapsed = earlier + run_s
        eta = run_s / (done - first) * (config.steps - done)
        if report is not None and (done % 20 == 0 or done == first + 1):
            report(Progress(done, config.steps, running, elapsed, eta))
        out_of_time = minutes is not None and run_s >= 60.0 * minutes
        if done % config.eval_every == 0 or done == config.steps or out_of_time:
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
            save_checkpoint(
                torch,
                checkpoint_path(out),
                training_state(torch, model, optimiser, done, rng, record, frozen),
            )
            if report is not None:
                report(
                    Progress(done, config.steps, running, elapsed, eta, metrics.get("pooled_iou"))
                )
        if out_of_time:
            break
    return record
