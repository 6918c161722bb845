"""Threshold search: exact counts against brute-force masks, and planted best thresholds."""

import numpy as np
import pytest

from cablekit.evaluate.metrics import confusion, intersection_mask, union_mask
from cablekit.evaluate.scores import SequenceScores, method_masks
from cablekit.evaluate.search import SearchGrids, grid_counts, search_thresholds


def _random_scores(rng, name, n_actions=2, shape=(12, 14)):
    a = (n_actions, *shape)
    c0 = rng.uniform(-1, 1, a).astype(np.float32)
    r2 = rng.uniform(0, 1, a).astype(np.float32)
    c0[rng.random(a) < 0.1] = np.nan
    r2[np.isnan(c0)] = np.nan
    std = rng.uniform(0, 0.01, a).astype(np.float32)
    n = rng.integers(20, 40, n_actions)
    count = np.floor(rng.uniform(0, 1, a) * n[:, None, None]).astype(np.float32)
    gt = rng.random(shape) < 0.3
    return SequenceScores(name, gt, c0, r2, count, n, std)


@pytest.mark.parametrize("n_actions", [2, 3])
def test_grid_counts_equal_brute_force_masks(n_actions):
    rng = np.random.default_rng(0)
    seqs = [_random_scores(rng, f"s{i}", n_actions) for i in range(2)]
    grids = SearchGrids(
        tau_s=np.linspace(0, 1, 11),
        c0_min=np.linspace(0, 1, 9),
        r2_min=np.linspace(0, 1, 7),
        std_min=np.linspace(0, 0.01, 5),
    )
    for method in ("mseg", "mcor", "flowstd"):
        counts = grid_counts(seqs, method, grids)
        names = list(counts.grids)
        for index in np.ndindex(counts.tp_union.shape[1:]):
            th = {k: float(counts.grids[k][i]) for k, i in zip(names, index, strict=True)}
            for s, seq in enumerate(seqs):
                masks = method_masks(seq, method, th)
                cu = confusion(union_mask(masks), seq.ground_truth)
                ci = confusion(intersection_mask(masks), seq.ground_truth)
                assert counts.tp_union[(s, *index)] == cu.tp
                assert counts.fp_union[(s, *index)] == cu.fp
                assert counts.tp_inter[(s, *index)] == ci.tp
                assert counts.fp_inter[(s, *index)] == ci.fp


def _planted(name):
    """GT pixels: |c0| 0.4, R^2 0.9. Distractors: (0.6, 0.5), (0.1, 0.99), and a pixel that
    passes |c0| only in action 0 and R^2 only in action 1 (never both in one action)."""
    shape = (6, 10)
    c0 = np.zeros((2, *shape), np.float32)
    r2 = np.zeros((2, *shape), np.float32)
    gt = np.zeros(shape, bool)
    gt[0, :] = gt[1, :5] = True
    c0[0, 0], r2[0, 0] = -0.4, 0.9  # grasped cable seen by action 0 (negative slope)
    c0[1, 1, :5], r2[1, 1, :5] = 0.4, 0.9  # ... and by action 1
    c0[0, 3], r2[0, 3] = 0.6, 0.5  # perturbed neighbour: strong but non-linear
    c0[1, 4], r2[1, 4] = 0.1, 0.99  # weakly dragged neighbour: linear but small
    c0[0, 5], r2[0, 5] = 0.9, 0.2  # split pixel: c0 from action 0 ...
    c0[1, 5], r2[1, 5] = 0.05, 0.95  # ... R^2 from action 1
    count = np.zeros((2, *shape), np.float32)
    n = np.array([50, 40])
    count[0, 0] = 30  # ratio 0.6 on the cable
    count[0, 3] = 20  # ratio 0.4 on a neighbour
    count[1, 1, :5] = 26  # ratio 0.65
    std = np.zeros((2, *shape), np.float32)
    std[0, 0] = 0.004
    std[0, 3] = 0.002
    return SequenceScores(name, gt, c0, r2, count, n, std)


def test_search_finds_planted_thresholds():
    seqs = [_planted("a"), _planted("b")]
    grids = SearchGrids(std_min=np.linspace(0, 0.005, 51))
    choice = search_thresholds(seqs, betas=(1.0, 0.4), grids=grids)
    for beta in (1.0, 0.4):
        mcor = choice[("mcor", beta)]
        # every (c0_min, R2_min) in [0.1, 0.4) x [0.5, 0.9) is perfect; the first one wins
        assert mcor.thresholds == {"c0_min": 0.1, "r2_min": 0.5}
        assert mcor.validation.f_beta == pytest.approx(1.0)
        assert choice[("mseg", beta)].thresholds == {"tau_s": 0.4}
        assert choice[("mseg", beta)].validation.precision == pytest.approx(1.0)
        assert choice[("flowstd", beta)].thresholds["std_min"] == pytest.approx(0.002)


def test_split_pixel_is_not_in_the_union():
    seq = _planted("a")
    counts = grid_counts([seq], "mcor", SearchGrids())
    # at (c0_min 0.1, R2_min 0.5): exactly the 15 GT pixels, no false positive
    i = int(np.flatnonzero(np.isclose(counts.grids["c0_min"], 0.1))[0])
    j = int(np.flatnonzero(np.isclose(counts.grids["r2_min"], 0.5))[0])
    assert counts.tp_union[0, i, j] == 15
    assert counts.fp_union[0, i, j] == 0
    # at (0.0, 0.0) the pixels of both distractors and the split pixel's two halves count
    assert counts.fp_union[0, 0, 0] == 30


def test_masks_agree_with_the_interactive_module():
    from cablekit.evaluate.scores import scores_from_result
    from cablekit.interactive.result import (
        ActionResult,
        SegmentationResult,
        flowstd_mask,
        mcor_mask,
        mseg_mask,
    )

    rng = np.random.default_rng(3)
    seq = _random_scores(rng, "s")
    # values exactly at float32 thresholds must compare the same way in both modules
    seq.c0[0, 0, :3] = np.float32(0.18)
    seq.r2[0, 0, :3] = np.float32(0.86)
    actions = [
        ActionResult(
            a,
            int(seq.n_samples[a]),
            seq.c0[a],
            seq.c0[a] * 0,
            seq.r2[a],
            seq.flow_std[a],
            seq.mseg_count[a],
        )
        for a in range(seq.n_actions)
    ]
    result = SegmentationResult("s", (14, 12), actions, None)
    scores = scores_from_result(result, seq.ground_truth)
    for a, ar in enumerate(actions):
        for c0_min, r2_min in ((0.18, 0.86), (0.3, 0.5)):
            mine = method_masks(scores, "mcor", {"c0_min": c0_min, "r2_min": r2_min})[a]
            assert np.array_equal(mine, mcor_mask(ar, c0_min, r2_min))
        for tau in (0.31, 0.47):
            mine = method_masks(scores, "mseg", {"tau_s": tau})[a]
            assert np.array_equal(mine, mseg_mask(ar, tau))
        mine = method_masks(scores, "flowstd", {"std_min": 0.004})[a]
        assert np.array_equal(mine, flowstd_mask(ar, 0.004))
