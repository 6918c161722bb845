"""Seed growing along the cable prior: a hand-made scene with a bumped neighbour and a crossing."""

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.evaluate.scores import SequenceScores, method_masks
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.grow import GrowBounds, crossing_mask, grow_masks, grow_seeds
from cablekit.interactive.result import ActionResult, action_mask, mcor_prior_masks


def _scene():
    """Grasped cable A (rows 10-14): confident in its middle, weak (DIS) at its ends;
    bumped neighbour B touching A below (rows 15-19, cols 50-69), strong but out of step;
    static cable C crossing A (cols 40-44); background bleeding above A (row 9)."""
    h, w = 40, 100
    prior = np.zeros((h, w), np.float32)
    c0 = np.zeros((h, w), np.float32)
    r2 = np.full((h, w), np.nan, np.float32)
    a = np.zeros((h, w), bool)
    a[10:15, :] = True
    b = np.zeros((h, w), bool)
    b[15:20, 50:70] = True
    c = np.zeros((h, w), bool)
    c[:, 40:45] = True
    prior[a | b | c] = 0.95
    c0[c], r2[c] = 0.01, 0.05  # static (noise)
    c0[a], r2[a] = 0.3, 0.6  # the weak ends: A on top of C at the crossing
    c0[10:15, 55:85], r2[10:15, 55:85] = 0.8, 0.95  # seeds
    c0[b], r2[b] = 0.6, 0.15  # bumped: large motion, not linear in d_g
    bleed = np.zeros((h, w), bool)
    bleed[9, :] = True
    bleed &= ~c
    c0[bleed], r2[bleed] = 0.5, 0.9  # bleeding into the background: outside the prior
    return a, b, c, c0, r2, prior


def test_growing_covers_the_grasped_cable_only():
    a, b, c, c0, r2, prior = _scene()
    seeds = mcor_prior_masks(c0, r2, prior, (0.5, 0.86, 0.5))
    assert int(seeds.sum()) == 150 and not seeds[~a].any()
    bounds = GrowBounds(c0_min=0.1, r2_min=0.4, prior_min=0.5, crossing=np.inf)
    grown = grow_seeds(seeds, c0, r2, prior, bounds)
    # the whole cable, through the crossing with C, and nothing of the bumped neighbour
    np.testing.assert_array_equal(grown, a)
    # the bound on R^2 is what keeps the bumped neighbour out
    loose = grow_seeds(seeds, c0, r2, prior, GrowBounds(0.1, 0.1, 0.5, crossing=np.inf))
    np.testing.assert_array_equal(loose, a | b)
    # with the crossing guard, growing stops where B touches A (the prior is two cables
    # wide there): A from column 55 on (225 px), never B
    guarded = grow_seeds(seeds, c0, r2, prior, GrowBounds(0.1, 0.1, 0.5, crossing=1.6))
    assert int(guarded.sum()) == 225 and guarded[:, 55:].sum() == 225 and not guarded[b].any()
    # a static cable is never entered, whatever the R^2 bound
    assert not loose[c & ~a].any()
    # no seed, nothing grows
    assert not grow_seeds(np.zeros_like(a), c0, r2, prior, GrowBounds()).any()


def test_crossing_guard_cuts_touching_cables():
    """Two parallel cables touching along their whole length: the prior there is two cables
    wide; the guard blocks the contact band, so growth stays on the seeded cable."""
    h, w = 30, 60
    prior = np.zeros((h, w), np.float32)
    prior[5:10, :] = 1.0  # cable A, 5 px wide, alone on cols 0-19
    prior[10:15, 20:] = 1.0  # cable D touching A from col 20 on
    seeds = np.zeros((h, w), bool)
    seeds[5:10, 2:18] = True
    gate = prior > 0.5
    guard = crossing_mask(gate, seeds, 1.6)
    assert guard[5:15, 30].all() and not guard[5:10, :15].any() and guard[10:15, 21].all()
    c0 = np.where(gate, 0.4, 0.0).astype(np.float32)  # everything moves in step
    r2 = np.where(gate, 0.9, np.nan).astype(np.float32)
    guarded = grow_seeds(seeds, c0, r2, prior, GrowBounds(0.1, 0.4, 0.5, crossing=1.6))
    unguarded = grow_seeds(seeds, c0, r2, prior, GrowBounds(0.1, 0.4, 0.5, crossing=np.inf))
    assert unguarded[12, 40] and unguarded.sum() == gate.sum()
    assert not guarded[12, 40]  # D's middle is cut off
    # growth stops where the prior cannot tell one cable from two: A up to the contact
    assert guarded[5:10, :15].all() and not guarded[10:].any()


def test_growing_through_config_and_scores_agree():
    a, _, _, c0, r2, prior = _scene()
    cfg = SegmentationConfig(c0_min=0.5, r2_min=0.86, prior_min=0.5, grow_c0_min=0.1,
                             grow_r2_min=0.4, grow_crossing=np.inf)  # fmt: skip
    one = ActionResult(0, 20, c0, c0, r2, r2, r2)
    expected = a
    np.testing.assert_array_equal(action_mask(one, "mcor_prior", cfg, prior), expected)
    scores = SequenceScores("s", a, c0[None], r2[None], r2[None], np.array([20]), r2[None], prior)
    t = {"c0_min": 0.5, "r2_min": 0.86, "prior_min": 0.5, "grow_c0_min": 0.1, "grow_r2_min": 0.4,
         "grow_crossing": np.inf}  # fmt: skip
    np.testing.assert_array_equal(method_masks(scores, "mcor_prior", t)[0], expected)
    with pytest.raises(InputError, match="grow r2_min"):
        GrowBounds(r2_min=float("nan"))


def test_growth_search_picks_bounds_that_keep_the_neighbour_out():
    from cablekit.evaluate.grow_search import GrowGrid, search_growth
    from cablekit.evaluate.search import ThresholdChoice, search_thresholds

    a, _, _, c0, r2, prior = _scene()
    scores = [SequenceScores("s", a, c0[None], r2[None], r2[None], np.array([20]), r2[None], prior)]
    exact = search_thresholds(scores, (0.4,), ("mcor_prior",))
    # the exact search alone already separates A here (its weak ends pass c0 0.2, R^2 0.5)
    assert exact[("mcor_prior", 0.4)].validation.f_beta == pytest.approx(1.0)
    assert (
        search_growth(scores, exact)[("mcor_prior", 0.4)].thresholds
        == exact[("mcor_prior", 0.4)].thresholds
    )  # nothing beats it: no growing
    strict = {"c0_min": 0.5, "r2_min": 0.86, "prior_min": 0.5}
    seeds_only = ThresholdChoice("mcor_prior", 0.4, strict, exact[("mcor_prior", 0.4)].validation)
    choices = {("mcor_prior", 0.4): seeds_only}
    grown = search_growth(scores, choices, grid=GrowGrid((0.1, 0.4), (0.1, 0.4), (np.inf,)))
    t = grown[("mcor_prior", 0.4)].thresholds
    assert t["grow_r2_min"] == 0.4 and t["grow_c0_min"] == 0.1
    assert grown[("mcor_prior", 0.4)].validation.f_beta == pytest.approx(1.0)


def test_guard_is_off_for_a_prior_without_background():
    """A prior above the gate everywhere (e.g. a soft model map at prior_min 0) has no
    cable shape: no guard, growing follows the coherence bounds alone."""
    a, b, _, c0, r2, prior = _scene()
    flat = np.maximum(prior, 0.2)
    seeds = mcor_prior_masks(c0, r2, flat, (0.5, 0.86, 0.1))
    assert not crossing_mask(flat > 0.1, seeds, 1.6).any()
    grown = grow_seeds(seeds, c0, r2, flat, GrowBounds(0.1, 0.4, 0.1, crossing=1.6))
    # A, and the bleeding row above it (now inside the gate: c0 0.5, R^2 0.9)
    assert grown[a].all() and not grown[b].any() and int(grown[9].sum()) == 95


def _arm_scene():
    """Grasped cable A (orange, rows 10-14) whose left half the arm hid in every image of
    the action (c0, R^2 NaN on columns 0-49); a blue neighbour N touching A under the arm
    (rows 15-19, columns 0-39); the seeds (A, columns 50-99) hold 5 px of the grey
    background above A (row 9) where the prior's boundary is loose."""
    h, w = 30, 100
    image = np.full((h, w, 3), 128, np.uint8)
    a = np.zeros((h, w), bool)
    a[10:15, :] = True
    n = np.zeros((h, w), bool)
    n[15:20, :40] = True
    image[a], image[n] = (230, 120, 30), (30, 60, 200)
    prior = np.zeros((h, w), np.float32)
    prior[a | n] = 0.9
    prior[9, 50:55] = 0.9
    c0 = np.zeros((h, w), np.float32)
    r2 = np.zeros((h, w), np.float32)
    c0[10:15, 50:], r2[10:15, 50:] = 0.8, 0.95
    c0[9, 50:55], r2[9, 50:55] = 0.8, 0.95  # DIS bleeding into the band
    c0[:, :50], r2[:, :50] = np.nan, np.nan  # under the arm: no valid sample
    return a, n, image, c0, r2, prior


def test_growing_follows_the_cable_under_the_arm_by_its_colour():
    from cablekit.interactive.grow import seed_palette, target_lab

    a, n, image, c0, r2, prior = _arm_scene()
    seeds = mcor_prior_masks(c0, r2, prior, (0.5, 0.86, 0.5))
    assert int(seeds.sum()) == 255
    lab = target_lab(image)
    # the palette is the cable's orange: the 5 grey seeds are 2 % of them, under a 10 % share
    palette = seed_palette(lab, seeds, 12.0, 0.1)
    orange, grey = lab[12, 70], lab[2, 70]
    d_orange, d_grey = (np.linalg.norm(palette - c, axis=1) for c in (orange, grey))
    assert len(palette) == 250 and (d_orange < d_grey).all()
    assert len(seed_palette(lab, seeds, 12.0, 0.0)) == 255
    occluded = GrowBounds(None, prior_min=0.5, crossing=np.inf, occluded_min=0.5)
    # without a colour check growth enters everything on the prior that the arm hid,
    # the blue neighbour included
    np.testing.assert_array_equal(grow_seeds(seeds, c0, r2, prior, occluded), a | n | seeds)
    # with it: A and nothing else, the grey band seeds dropped; A's row that touches N
    # (row 14 under the arm) is blurred half blue and stays out
    coloured = GrowBounds(None, 0.4, 0.5, np.inf, occluded_min=0.5, colour_max=12.0,
                          colour_share=0.1)  # fmt: skip
    expected = a.copy()
    expected[14, :40] = False
    np.testing.assert_array_equal(grow_seeds(seeds, c0, r2, prior, coloured, lab), expected)
    # pixels the arm hid are entered only where the prior clears their own gate
    strict = GrowBounds(None, 0.4, 0.5, np.inf, occluded_min=0.95, colour_max=12.0)
    assert not grow_seeds(seeds, c0, r2, prior, strict, lab)[:, :50].any()
    # no occluded growth (c0_min None as well): only the seeds of A's colour
    plain = GrowBounds(None, 0.4, 0.5, np.inf, colour_max=12.0, colour_share=0.1)
    np.testing.assert_array_equal(grow_seeds(seeds, c0, r2, prior, plain, lab), a & (c0 > 0.5))
    with pytest.raises(InputError, match="needs the target image"):
        grow_seeds(seeds, c0, r2, prior, coloured)
    with pytest.raises(InputError, match=r"target image: expected size \(30, 100\)"):
        grow_masks(seeds[None], c0[None], r2[None], prior, coloured, image[:20])
    with pytest.raises(InputError, match="colour_share"):
        GrowBounds(colour_share=1.5)


def test_occluded_growth_through_config_scores_and_search_agree():
    from cablekit.evaluate.grow_search import GrowGrid, search_growth
    from cablekit.evaluate.search import ThresholdChoice

    a, _, image, c0, r2, prior = _arm_scene()
    seeds_t = {"c0_min": 0.5, "r2_min": 0.86, "prior_min": 0.5}
    grow_t = {"grow_occluded": 0.5, "grow_colour": 12.0, "grow_colour_share": 0.1,
              "grow_crossing": np.inf}  # fmt: skip
    cfg = SegmentationConfig(**seeds_t, **grow_t)
    one = ActionResult(0, 20, c0, c0, r2, r2, r2)
    expected = a.copy()
    expected[14, :40] = False  # the row touching N (previous test)
    np.testing.assert_array_equal(action_mask(one, "mcor_prior", cfg, prior, image), expected)
    scores = SequenceScores("s", a, c0[None], r2[None], r2[None], np.array([20]), r2[None],
                            prior, target_image=image)  # fmt: skip
    grown = method_masks(scores, "mcor_prior", {**seeds_t, **grow_t})[0]
    np.testing.assert_array_equal(grown, expected)
    # the search finds growth into the hidden half with a colour check (P 1, R 460 / 500)
    seeds_only = ThresholdChoice("mcor_prior", 0.4, seeds_t, None)
    grid = GrowGrid((0.1,), (0.4,), (np.inf,), (0.5,), (12.0, None), (0.1,))
    chosen = search_growth([scores], {("mcor_prior", 0.4): seeds_only}, grid=grid)
    t = chosen[("mcor_prior", 0.4)].thresholds
    assert (t["grow_occluded"], t["grow_colour"], t["grow_colour_share"]) == (0.5, 12.0, 0.1)
    assert chosen[("mcor_prior", 0.4)].validation.recall == pytest.approx(0.92)
    assert chosen[("mcor_prior", 0.4)].validation.precision == pytest.approx(1.0)
    # without the target image the colour check is not tried: growing then enters N
    # (F_0.4 0.74), which loses to the seeds alone (0.87): no growing
    blind = SequenceScores("s", a, c0[None], r2[None], r2[None], np.array([20]), r2[None], prior)
    t = search_growth([blind], {("mcor_prior", 0.4): seeds_only}, grid=grid)
    assert t[("mcor_prior", 0.4)].thresholds == seeds_t


def test_the_fused_defaults_keep_a_bumped_neighbour_of_the_same_colour_out():
    """The scene above with every cable the same grey-blue: the colour check cannot tell
    them apart, so the defaults' motion bounds must (the bumped neighbour's R^2 0.15, the
    static cable's |c0| 0.01)."""
    a, b, c, c0, r2, prior = _scene()
    image = np.full((*a.shape, 3), 200, np.uint8)
    image[a | b | c] = (60, 70, 110)
    fused = SegmentationConfig.fused()
    one = ActionResult(0, 20, c0, c0, r2, r2, r2)
    grown = action_mask(one, "mcor_prior", fused, prior, image)
    assert fused.grow_c0_min is not None and fused.grow_colour is not None
    assert grown[10:15, 55:85].all() and not grown[b].any() and not grown[c & ~a].any()
    assert not grown[~(a | b | c)].any()
