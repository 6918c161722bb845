"""Validation search of the seed-growing bounds (not in paper 000).

Growing (:mod:`cablekit.interactive.grow`) is not a per-pixel threshold, so
the exact histogram search does not apply. Given the seeds' thresholds chosen
by the exact search of ``mcor_prior``, every point of a small reported grid of
``(grow_c0_min, grow_r2_min)`` is evaluated with real masks on every
validation sequence; the point with the best objective wins, and "no growing"
is kept when nothing beats it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from cablekit.evaluate.metrics import Confusion, SegmentationMetrics, confusion, union_mask
from cablekit.evaluate.scores import SequenceScores, method_masks
from cablekit.evaluate.search import ThresholdChoice


def _default_c0() -> tuple[float, ...]:
    return (0.02, 0.05, 0.1, 0.15)


def _default_r2() -> tuple[float, ...]:
    return (0.2, 0.35, 0.5, 0.65)


def _default_crossing() -> tuple[float, ...]:
    return (1.6, float("inf"))


@dataclass(frozen=True)
class GrowGrid:
    """The reported grid of growing bounds and crossing guards (``inf``: no guard)."""

    c0_min: tuple[float, ...] = field(default_factory=_default_c0)
    r2_min: tuple[float, ...] = field(default_factory=_default_r2)
    crossing: tuple[float, ...] = field(default_factory=_default_crossing)


def _objective(
    sequences: list[SequenceScores], thresholds: dict[str, float], beta: float, objective: str
) -> tuple[float, SegmentationMetrics]:
    """The objective of one threshold set and the mean validation metrics there."""
    from cablekit.evaluate.metrics import mean_metrics, metrics_from_confusion

    cs = [
        confusion(union_mask(method_masks(s, "mcor_prior", thresholds)), s.ground_truth)
        for s in sequences
    ]
    mean = mean_metrics(cs, beta)
    if objective == "mean":
        return mean.f_beta, mean
    total = Confusion(sum(c.tp for c in cs), sum(c.fp for c in cs), sum(c.fn for c in cs))
    pooled = metrics_from_confusion(total, beta)
    return pooled.f_beta, mean


def search_growth(
    sequences: list[SequenceScores],
    choices: dict[tuple[str, float], ThresholdChoice],
    objective: str = "mean",
    grid: GrowGrid | None = None,
) -> dict[tuple[str, float], ThresholdChoice]:
    """``choices`` with each ``mcor_prior`` choice extended by the best growing bounds.

    Returns a new dict; the other methods' choices are unchanged.
    """
    grid = grid or GrowGrid()
    out = dict(choices)
    for (method, beta), choice in choices.items():
        if method != "mcor_prior":
            continue
        best_value, best = _objective(sequences, choice.thresholds, beta, objective)
        best_thresholds = dict(choice.thresholds)
        for c0, r2, x in itertools.product(grid.c0_min, grid.r2_min, grid.crossing):
            t = {**choice.thresholds, "grow_c0_min": c0, "grow_r2_min": r2, "grow_crossing": x}
            value, metrics = _objective(sequences, t, beta, objective)
            if value > best_value + 1e-12:
                best_value, best, best_thresholds = value, metrics, t
        out[(method, beta)] = ThresholdChoice(method, beta, best_thresholds, best)
    return out


def growth_grid_report(grid: GrowGrid | None = None) -> dict[str, list[float] | float]:
    """The grid, as recorded in ``results.json``."""
    grid = grid or GrowGrid()
    return {
        "grow_c0_min": list(grid.c0_min),
        "grow_r2_min": list(grid.r2_min),
        "grow_crossing": list(grid.crossing),
    }
