"""Cable prior: gated masks, exact threshold search with the prior's gate, prior sources."""

import json

import cv2
import numpy as np
import pytest

from cablekit.detect.prior import cable_prior, check_prior, read_prior_file, truth_prior
from cablekit.errors import CablekitError, InputError
from cablekit.evaluate.metrics import confusion, intersection_mask, union_mask
from cablekit.evaluate.scores import SequenceScores, method_masks
from cablekit.evaluate.search import SearchGrids, grid_counts, search_thresholds
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.result import ActionResult, SegmentationResult, action_mask


def _random_scores(rng, name, n_actions=2, shape=(10, 12), soft=False):
    a = (n_actions, *shape)
    c0 = rng.uniform(-1, 1, a).astype(np.float32)
    r2 = rng.uniform(0, 1, a).astype(np.float32)
    c0[rng.random(a) < 0.1] = np.nan
    std = rng.uniform(0, 0.01, a).astype(np.float32)
    n = rng.integers(20, 40, n_actions)
    count = np.floor(rng.uniform(0, 1, a) * n[:, None, None]).astype(np.float32)
    gt = rng.random(shape) < 0.3
    prior = rng.uniform(0, 1, shape).astype(np.float32)
    return SequenceScores(name, gt, c0, r2, count, n, std, prior, soft)


@pytest.mark.parametrize("soft", [False, True])
@pytest.mark.parametrize("n_actions", [2, 3])
def test_prior_grid_counts_equal_brute_force_masks(n_actions, soft):
    rng = np.random.default_rng(5)
    seqs = [_random_scores(rng, f"s{i}", n_actions, soft=soft) for i in range(2)]
    grids = SearchGrids(
        tau_s=np.linspace(0, 1, 6),
        prior_c0_min=np.linspace(0, 1, 5),
        prior_r2_min=np.linspace(0, 1, 4),
        prior_min=np.array([0.0, 0.3, 0.6, 0.9]),
    )
    for method in ("mseg_prior", "mcor_prior"):
        counts = grid_counts(seqs, method, grids)
        names = list(counts.grids)
        assert names[-1] == "prior_min"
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


def _bleeding_scene(name, shift=0):
    """A cable row (prior 0.9) and a bleeding band beside it (prior 0.2) with the same MCor
    scores; a bumped neighbour cable (prior 0.9) with a strong but non-linear motion."""
    shape = (8, 12)
    c0 = np.zeros((2, *shape), np.float32)
    r2 = np.zeros((2, *shape), np.float32)
    prior = np.full(shape, 0.05, np.float32)
    gt = np.zeros(shape, bool)
    gt[2, :] = True
    prior[2, :] = 0.9
    prior[3, :] = 0.2  # bleeding band, next to the cable
    c0[0, 2, :], r2[0, 2, :] = 0.5, 0.7
    c0[0, 3, :], r2[0, 3, :] = 0.5, 0.7  # the band looks like the cable to MCor
    prior[6, :] = 0.9
    c0[1, 6, shift:], r2[1, 6, shift:] = 0.8, 0.3
    count = np.zeros((2, *shape), np.float32)
    count[0, 2:4] = 30
    n = np.array([40, 40])
    std = np.zeros((2, *shape), np.float32)
    return SequenceScores(name, gt, c0, r2, count, n, std, prior)


def test_search_with_prior_gate_removes_the_bleeding_band():
    seqs = [_bleeding_scene("a"), _bleeding_scene("b", 3)]
    choice = search_thresholds(seqs, betas=(0.4,), methods=("mcor", "mcor_prior", "mseg_prior"))
    mcor = choice[("mcor", 0.4)]
    assert mcor.validation.precision == pytest.approx(0.5)  # the band cannot be told apart
    gated = choice[("mcor_prior", 0.4)]
    assert gated.thresholds == {"c0_min": 0.0, "r2_min": 0.3, "prior_min": 0.2}
    assert gated.validation.f_beta == pytest.approx(1.0)
    assert choice[("mseg_prior", 0.4)].thresholds == {"tau_s": 0.0, "prior_min": 0.2}
    pooled = search_thresholds(seqs, (0.4,), ("mcor_prior",), objective="pooled")
    assert pooled[("mcor_prior", 0.4)].thresholds == gated.thresholds
    with pytest.raises(InputError, match="objective"):
        search_thresholds(seqs, (0.4,), ("mcor",), objective="median")


def test_action_mask_matches_stacked_prior_masks():
    rng = np.random.default_rng(2)
    for soft in (False, True):
        s = _random_scores(rng, "x", soft=soft)
        cfg = SegmentationConfig(c0_min=0.3, r2_min=0.4, tau_s=0.5, prior_min=0.5, prior_soft=soft)
        t = {"c0_min": 0.3, "r2_min": 0.4, "tau_s": 0.5, "prior_min": 0.5}
        for method in ("mcor_prior", "mseg_prior"):
            names = (
                ("c0_min", "r2_min", "prior_min")
                if method == "mcor_prior"
                else ("tau_s", "prior_min")
            )
            stacked = method_masks(s, method, {k: t[k] for k in names})
            for a in range(2):
                one = ActionResult(a, int(s.n_samples[a]), s.c0[a], s.c0[a], s.r2[a],
                                   s.flow_std[a], s.mseg_count[a])  # fmt: skip
                np.testing.assert_array_equal(action_mask(one, method, cfg, s.prior), stacked[a])
            assert not stacked[:, s.prior <= 0.5].any()
    one = ActionResult(0, 10, s.c0[0], s.c0[0], s.r2[0], s.flow_std[0], s.mseg_count[0])
    with pytest.raises(InputError, match="needs a cable prior"):
        action_mask(one, "mcor_prior", SegmentationConfig())
    # soft gating: |c0| 0.5 at P 0.8 is 0.4 (passes 0.35), at P 0.6 is 0.3 (fails)
    c0 = np.full((1, 2), 0.5, np.float32)
    r2 = np.full((1, 2), 0.9, np.float32)
    prior = np.array([[0.8, 0.6]], np.float32)
    soft_cfg = SegmentationConfig(c0_min=0.35, r2_min=0.5, prior_min=0.5, prior_soft=True)
    one = ActionResult(0, 10, c0, c0, r2, r2, r2)
    assert action_mask(one, "mcor_prior", soft_cfg, prior).tolist() == [[True, False]]
    hard = SegmentationConfig(c0_min=0.35, r2_min=0.5, prior_min=0.5)
    assert action_mask(one, "mcor_prior", hard, prior).tolist() == [[True, True]]


def test_prior_sources(tmp_path):
    rgb = np.zeros((4, 6, 3), np.uint8)
    grey = np.zeros((4, 6), np.uint8)
    grey[1, 2] = 255
    grey[2, 3] = 51
    cv2.imwrite(str(tmp_path / "p.png"), grey)
    p = read_prior_file(tmp_path / "p.png", (4, 6))
    assert p.dtype == np.float32 and p[1, 2] == 1.0 and p[2, 3] == pytest.approx(0.2)
    np.save(tmp_path / "q.npy", np.full((4, 6), 0.25, np.float32))
    assert cable_prior(str(tmp_path / "q.npy"), rgb).max() == 0.25
    (tmp_path / "folder").mkdir()
    np.save(tmp_path / "folder" / "seq1.npy", np.full((4, 6), 0.75))
    assert cable_prior(str(tmp_path / "folder"), rgb, sequence="seq1")[0, 0] == 0.75
    assert cable_prior("none", rgb) is None
    seq = tmp_path / "seq"
    (seq / "ground_truth").mkdir(parents=True)
    a = np.zeros((4, 6), np.uint8)
    a[0, :2] = 255
    b = np.zeros((4, 6), np.uint8)
    b[3, 5] = 255
    cv2.imwrite(str(seq / "ground_truth" / "instance_mask_00.png"), a)
    cv2.imwrite(str(seq / "ground_truth" / "instance_mask_01.png"), b)
    truth = truth_prior(seq, (4, 6))
    assert truth.sum() == 3 and truth[3, 5] == 1.0 and truth[0, 1] == 1.0


def test_bad_priors_are_one_line_errors(tmp_path):
    rgb = np.zeros((4, 6, 3), np.uint8)
    np.save(tmp_path / "big.npy", np.full((4, 6), 1.5))
    np.save(tmp_path / "nan.npy", np.full((4, 6), np.nan))
    np.save(tmp_path / "small.npy", np.zeros((3, 6)))
    (tmp_path / "corrupt.png").write_bytes(b"not a png")
    (tmp_path / "x.txt").write_text("0.5")
    cases = {
        "big.npy": "in \\[0, 1\\]",
        "nan.npy": "NaN",
        "small.npy": "size 6x4",
        "corrupt.png": "corrupt",
        "x.txt": ".png or .npy",
        "missing.png": "no such file",
    }
    for name, message in cases.items():
        with pytest.raises(CablekitError, match=message) as info:
            cable_prior(str(tmp_path / name), rgb)
        assert "\n" not in str(info.value)
    with pytest.raises(InputError, match="only simulated"):
        truth_prior(tmp_path, (4, 6))
    with pytest.raises(InputError, match="expected"):
        check_prior(np.array(["a"]), (1, 1), "x")
    with pytest.raises(InputError, match="no seq2"):
        (tmp_path / "d").mkdir()
        cable_prior(str(tmp_path / "d"), rgb, sequence="seq2")


def test_segment_with_truth_prior_records_it(tmp_path):
    from cablekit.cli import main
    from cablekit.interactive.result_folder import read_segmentation_result
    from tests.synthetic import SyntheticSpec, write_synthetic_sequence

    seq = write_synthetic_sequence(tmp_path / "seq", SyntheticSpec(size=(128, 96), thickness=9,
                                                                   periods=1, step=0.004))  # fmt: skip
    gt = tmp_path / "seq" / "ground_truth"
    gt.mkdir(exist_ok=True)
    cv2.imwrite(str(gt / "instance_mask_00.png"), seq.moved.astype(np.uint8) * 255)
    cv2.imwrite(str(gt / "instance_mask_01.png"), seq.perturbed.astype(np.uint8) * 255)
    out = tmp_path / "out"
    assert main(["segment", str(seq.path), "--out", str(out), "--prior", "truth",
                 "--flow", "dis"]) == 0  # fmt: skip
    doc = json.loads((out / "result.json").read_text())
    assert doc["method"] == "mcor_prior"
    assert doc["prior"] == {"source": "truth", "file": "prior.npz"}
    result = read_segmentation_result(out)
    np.testing.assert_array_equal(result.prior > 0, seq.moved | seq.perturbed)
    # the target image is kept beside the prior (growing's colour check recomputes from it)
    from cablekit.io import read_sequence

    target = read_sequence(seq.path).target_frame().rgb
    np.testing.assert_array_equal(result.target_image, target)
    from cablekit.errors import FormatError

    np.savez_compressed(out / "prior.npz", prior=result.prior, target_image=target[:10])
    with pytest.raises(FormatError, match=r"prior.npz: target_image is uint8 \(10, 128, 3\)"):
        read_segmentation_result(out)
    union = np.any(result.masks("mcor_prior"), axis=0)
    assert union.any() and not union[~(seq.moved | seq.perturbed)].any()
    assert main(["segment", str(seq.path), "--out", str(tmp_path / "o2"),
                 "--method", "mcor_prior"]) == 2  # fmt: skip


def test_model_prior_runs_at_the_prior_working_width_with_mirrors():
    """A 640x360 target is enlarged 1.5x to the prior's 960 px (not cablekit mask's 448), a
    1280x720 one shrunk to it, each averaged over its mirror images; the prior has the
    target's size."""
    from cablekit.detect.learned import CableMaskModel, InferenceConfig
    from cablekit.detect.learned.model import PRIOR_MODEL_FILE
    from cablekit.detect.prior import (
        PRIOR_MAX_ENLARGE,
        PRIOR_MIRRORS,
        PRIOR_WORKING_WIDTH,
        model_prior,
    )

    assert (PRIOR_WORKING_WIDTH, PRIOR_MAX_ENLARGE) == (960, 1.5)
    assert PRIOR_MIRRORS == ("horizontal", "vertical")
    rng = np.random.default_rng(3)
    rgb = rng.integers(0, 255, (360, 640, 3), dtype=np.uint8)
    cv2.line(rgb, (20, 40), (600, 300), (200, 30, 30), 5)
    config = InferenceConfig(working_width=960, max_enlarge=1.5, mirrors=PRIOR_MIRRORS)
    expected = CableMaskModel(path=PRIOR_MODEL_FILE, config=config).probability(rgb)
    native = CableMaskModel(PRIOR_MODEL_FILE, InferenceConfig(working_width=None)).probability(rgb)
    prior = model_prior(rgb)
    assert prior.shape == (360, 640)
    np.testing.assert_array_equal(prior, expected)
    assert np.abs(prior - native).max() > 0.05
    big = cv2.resize(rgb, (1280, 720), interpolation=cv2.INTER_NEAREST)
    assert model_prior(big).shape == (720, 1280)


def test_drawn_cables_pass_the_fused_gate():
    """Hand-drawn cables (not rendered by the simulator) keep most of their pixels above the
    fused method's prior gate, and the background stays below it."""
    from cablekit.detect.prior import model_prior
    from cablekit.interactive.config import FUSED_THRESHOLDS

    gate = FUSED_THRESHOLDS["prior_min"]
    grey = np.full((360, 640, 3), 128, np.uint8)
    noise = cv2.GaussianBlur(
        np.random.default_rng(1).integers(0, 255, (360, 640, 3), dtype=np.uint8), (0, 0), 2
    )
    green = np.zeros((360, 640, 3), np.uint8)
    green[:] = (40, 120, 50)
    points = np.array([[32, 108], [192, 288], [384, 72], [608, 252]], np.int32)
    for background, colour, thickness in (
        (grey, (25, 25, 25), 6),
        (noise, (210, 30, 30), 8),
        (green, (245, 245, 245), 3),
    ):
        image, drawn = background.copy(), np.zeros((360, 640), np.uint8)
        cv2.polylines(image, [points], False, colour, thickness, cv2.LINE_AA)
        cv2.polylines(drawn, [points], False, 1, thickness)
        passed = model_prior(image) > gate
        assert passed[drawn > 0].mean() > 0.9
        assert passed[drawn == 0].mean() < 0.01


def test_prior_keeps_mcor_judges_the_share_of_mcor_it_keeps():
    """MCor's union is a 10 x 10 block (100 px >= the 50 px bound): a prior on 60 of its pixels
    keeps it, one on 5 does not (0.05 < 0.1); a union of 40 px or no prior always keeps."""
    from cablekit.detect.prior import PRIOR_KEPT_MIN, PRIOR_KEPT_MIN_PIXELS, prior_keeps_mcor

    assert (PRIOR_KEPT_MIN, PRIOR_KEPT_MIN_PIXELS) == (0.1, 50)
    shape = (20, 30)
    c0 = np.zeros(shape, np.float32)
    c0[5:15, 5:15] = 0.8
    r2 = np.full(shape, 0.95, np.float32)
    zeros = np.zeros(shape, np.float32)
    action = ActionResult(0, 40, c0, c0, r2, zeros, zeros)
    config = SegmentationConfig.fused()
    result = SegmentationResult("s", (30, 20), [action], config)
    mcor = SegmentationConfig.dis_mcor()
    prior = np.zeros(shape, np.float32)
    prior[5:11, 5:15] = 0.9  # 60 of the 100 px
    result.prior = prior
    assert prior_keeps_mcor(result, mcor) == (True, 100, 0.6)
    prior[:] = 0.0
    prior[5, 5:10] = 0.9  # 5 px
    assert prior_keeps_mcor(result, mcor) == (False, 100, 0.05)
    c0[:] = 0.0
    c0[5:9, 5:15] = 0.8  # 40 px: too few to judge
    assert prior_keeps_mcor(result, mcor)[0] is True
    result.prior = None
    assert prior_keeps_mcor(result, mcor) == (True, 0, 1.0)
