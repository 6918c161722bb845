"""Validation search of the seed-growing bounds (not in paper 000).

Growing (:mod:`cablekit.interactive.grow`) is not a per-pixel threshold, so
the exact histogram search does not apply. Given the seeds' thresholds chosen
by the exact search of ``mcor_prior``, the points of a small reported grid are
evaluated with real masks on every validation sequence, in two stages:

1. growing into the pixels an action cannot see: ``grow_occluded`` x
   (``grow_colour`` x ``grow_colour_share``, or no colour check) x
   ``grow_crossing``;
2. growing along coherent motion, ``(grow_c0_min, grow_r2_min)`` x
   ``grow_crossing``, on top of the best of stage 1 (its occluded gate and colour
   check kept).

The point with the best objective wins, and "no growing" is kept when nothing
beats it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

from cablekit.evaluate.metrics import Confusion, SegmentationMetrics, confusion, union_mask
from cablekit.evaluate.scores import SequenceScores, method_masks
from cablekit.evaluate.search import ThresholdChoice
from cablekit.interactive.grow import GrowBounds


def _default_c0() -> tuple[float, ...]:
    return (0.02, 0.05, 0.1, 0.15)


def _default_r2() -> tuple[float, ...]:
    return (0.2, 0.35, 0.5, 0.65)


def _default_crossing() -> tuple[float, ...]:
    return (1.6, float("inf"))


def _default_occluded() -> tuple[float, ...]:
    return (0.5, 0.7)


def _default_colour() -> tuple[float | None, ...]:
    return (8.0, 12.0, 16.0, None)


def _default_share() -> tuple[float, ...]:
    return (0.0, 0.05, 0.1)


@dataclass(frozen=True)
class GrowGrid:
    """The reported grid of growing bounds and guards (crossing ``inf``: no guard;
    colour None: no colour check)."""

    c0_min: tuple[float, ...] = field(default_factory=_default_c0)
    r2_min: tuple[float, ...] = field(default_factory=_default_r2)
    crossing: tuple[float, ...] = field(default_factory=_default_crossing)
    occluded: tuple[float, ...] = field(default_factory=_default_occluded)
    colour: tuple[float | None, ...] = field(default_factory=_default_colour)
    colour_share: tuple[float, ...] = field(default_factory=_default_share)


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


#: The growing fields of stage 1 that stage 2 keeps.
_OCCLUDED_KEYS = ("grow_occluded", "grow_colour", "grow_colour_share")


def _occluded_points(seeds: dict, grid: GrowGrid, colours: tuple) -> list[dict]:
    """Stage 1: growing into unseen pixels, with each colour check (or none) and guard."""
    checks = [(c, s) for c in colours if c is not None for s in grid.colour_share]
    checks += [(None, GrowBounds.colour_share)] if None in colours else []
    return [
        {**seeds, "grow_occluded": o, "grow_colour": c, "grow_colour_share": s, "grow_crossing": x}
        for o, (c, s), x in itertools.product(grid.occluded, checks, grid.crossing)
    ]


def _motion_points(base: dict, grid: GrowGrid) -> list[dict]:
    """Stage 2: growing along coherent motion on top of ``base``, with each guard."""
    return [
        {**base, "grow_c0_min": c0, "grow_r2_min": r2, "grow_crossing": x}
        for c0, r2, x in itertools.product(grid.c0_min, grid.r2_min, grid.crossing)
    ]


def _best(
    sequences: list[SequenceScores],
    points: list[dict],
    beta: float,
    objective: str,
    best: tuple[float, SegmentationMetrics, dict],
) -> tuple[float, SegmentationMetrics, dict]:
    """``(objective, metrics, thresholds)`` of the best of ``best`` and every point
    (a tie keeps the earlier)."""
    for t in points:
        value, metrics = _objective(sequences, t, beta, objective)
        if value > best[0] + 1e-12:
            best = (value, metrics, t)
    return best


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
    # the colour check needs every target image; without them only "no check" is tried
    with_images = all(s.target_image is not None for s in sequences)
    colours = grid.colour if with_images else (None,)
    out = dict(choices)
    for (method, beta), choice in choices.items():
        if method != "mcor_prior":
            continue
        seeds = choice.thresholds
        best = (*_objective(sequences, seeds, beta, objective), seeds)
        best = _best(sequences, _occluded_points(seeds, grid, colours), beta, objective, best)
        stage1 = {k: v for k, v in best[2].items() if k in _OCCLUDED_KEYS}
        best = _best(sequences, _motion_points({**seeds, **stage1}, grid), beta, objective, best)
        out[(method, beta)] = ThresholdChoice(method, beta, dict(best[2]), best[1])
    return out


def growth_grid_report(grid: GrowGrid | None = None) -> dict[str, list[float] | float]:
    """The grid, as recorded in ``results.json``."""
    grid = grid or GrowGrid()
    return {
        "grow_c0_min": list(grid.c0_min),
        "grow_r2_min": list(grid.r2_min),
        "grow_crossing": list(grid.crossing),
        "grow_occluded": list(grid.occluded),
        "grow_colour": list(grid.colour),
        "grow_colour_share": list(grid.colour_share),
    }
