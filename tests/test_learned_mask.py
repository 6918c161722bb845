"""The shipped ONNX cable-mask model (onnxruntime) and the mask scores."""

from __future__ import annotations

import shutil

import cv2
import numpy as np
import pytest

from cablekit.detect.learned import (
    MODEL_FILE,
    CableMaskModel,
    InferenceConfig,
    boundary_distance,
    cable_mask,
    cable_probability,
    mask_scores,
    pooled_iou,
)
from cablekit.detect.learned.model import PRIOR_MODEL_FILE, expected_sha256
from cablekit.errors import FormatError, InputError
from cablekit.io.jsonio import read_json
from cablekit.sim.masks import MaskDatasetConfig, generate_chunk

#: Held-out simulated images: this seed is never used in training.
HELD_OUT_SEED = 4242
#: Lower bound of the pooled IoU on them. The shipped model (cable_mask.onnx 212a39db, fine-tuned
#: towards real harness photos, with one horizontal mirror) reaches 0.499 on these four images of
#: today's generator with the default working width (the previous model 782df25e, one pass: 0.592;
#: the prior: 0.530); the issue's target of 0.90 is not reached yet.
#: Predicting every pixel as cable gives about 0.03.
IOU_BOUND = 0.45


@pytest.mark.parametrize("path", [MODEL_FILE, PRIOR_MODEL_FILE], ids=["mask", "prior"])
def test_shipped_model_files_are_consistent(path):
    assert path.is_file() and path.stat().st_size <= 10 * 2**20
    record = read_json(path.with_suffix(".json"))
    assert record["sha256"] == expected_sha256(path) and record["model"] == path.name
    assert record["steps_done"] >= 1 and 0.0 <= record["holdout"]["pooled_iou"] <= 1.0
    assert record["data"][0]["seed"] != HELD_OUT_SEED


def test_the_prior_is_the_model_the_fused_defaults_were_chosen_with():
    from cablekit.detect.prior import model_prior_settings

    assert expected_sha256(PRIOR_MODEL_FILE).startswith("fcb1af5f")  # the fused defaults' model
    assert model_prior_settings()["model_sha256"] == expected_sha256(PRIOR_MODEL_FILE)
    assert expected_sha256(MODEL_FILE) != expected_sha256(PRIOR_MODEL_FILE)


@pytest.mark.parametrize("shape", [(37, 53, 3), (120, 160, 3), (33, 700, 3), (48, 64)])
def test_probability_has_the_input_size(shape):
    rgb = np.random.default_rng(0).integers(0, 256, shape, dtype=np.uint8)
    prob = cable_probability(rgb)
    assert prob.shape == shape[:2] and prob.dtype == np.float32
    assert np.all(np.isfinite(prob)) and prob.min() >= 0.0 and prob.max() <= 1.0


def test_float_input_matches_uint8_and_mask_thresholds():
    rgb = np.random.default_rng(1).integers(0, 256, (64, 96, 3), dtype=np.uint8)
    a = cable_probability(rgb)
    b = cable_probability(rgb.astype(np.float64) / 255.0)
    np.testing.assert_allclose(a, b, atol=1e-5)
    np.testing.assert_array_equal(cable_mask(rgb, 0.3), a > 0.3)


def test_large_images_are_shrunk_and_mapped_back():
    model = CableMaskModel(config=InferenceConfig(max_side=64))
    prob = model.probability(np.zeros((100, 150, 3), np.uint8))
    assert prob.shape == (100, 150)


def test_held_out_simulated_images_are_segmented():
    config = MaskDatasetConfig(count=4, width=320, height=240, seed=HELD_OUT_SEED)
    scores = [mask_scores(cable_mask(s.rgb), s.mask) for _, s in generate_chunk(config, 0)]
    assert pooled_iou(scores) > IOU_BOUND


@pytest.mark.parametrize(
    "bad",
    [np.zeros((4, 4, 4), np.uint8), np.zeros((0, 5, 3), np.uint8), np.full((4, 4, 3), np.nan)],
)
def test_bad_images_are_refused(bad):
    with pytest.raises(InputError, match="image"):
        cable_probability(bad)


def test_checksum_mismatch_is_refused(tmp_path):
    copy = tmp_path / "m.onnx"
    shutil.copy(MODEL_FILE, copy)
    with pytest.raises(FormatError, match="sha256"):
        CableMaskModel(copy)
    (tmp_path / "m.onnx.sha256").write_text("0" * 64 + "  m.onnx\n")
    with pytest.raises(FormatError, match="does not match"):
        CableMaskModel(copy)


def test_mask_scores_on_known_masks():
    truth = np.zeros((30, 30), bool)
    truth[10:20, 10:20] = True
    pred = np.roll(truth, 2, axis=1)
    s = mask_scores(pred, truth)
    assert s.iou == pytest.approx(80 / 120)
    assert s.precision == pytest.approx(0.8) and s.recall == pytest.approx(0.8)
    same = mask_scores(truth, truth)
    assert same.iou == 1.0 and same.boundary_distance_px == 0.0
    empty = mask_scores(np.zeros_like(truth), truth)
    assert empty.iou == 0.0 and np.isnan(empty.boundary_distance_px)
    assert mask_scores(np.zeros_like(truth), np.zeros_like(truth)).iou == 1.0
    with pytest.raises(InputError):
        mask_scores(truth, truth[:5])


def test_boundary_distance_of_a_shifted_line():
    truth = np.zeros((20, 40), bool)
    truth[5:8, 5:35] = True
    pred = np.roll(truth, 3, axis=0)
    # boundary rows 5, 7 (truth) and 8, 10 (prediction): nearest distances 3, 1, 1, 3 px
    assert boundary_distance(pred, truth) == pytest.approx(2.0, abs=0.05)


def test_working_width_sets_the_network_scale():

    from cablekit.detect.learned.model import working_scale

    default = InferenceConfig()
    assert default.working_width == 448
    assert working_scale(1280, 720, default) == pytest.approx(0.35)
    assert working_scale(320, 240, default) == 1.0  # never enlarged
    enlarge = InferenceConfig(working_width=960, max_enlarge=1.5, max_side=1200)
    assert working_scale(640, 360, enlarge) == pytest.approx(1.5)
    assert working_scale(1280, 720, enlarge) == pytest.approx(0.75)
    assert working_scale(400, 300, enlarge) == pytest.approx(1.5)  # at most max_enlarge
    capped = InferenceConfig(working_width=960, max_enlarge=3.0, max_side=900)
    assert working_scale(400, 300, capped) == pytest.approx(2.25)  # max_side 900 / 400
    with pytest.raises(InputError, match="max_enlarge"):
        CableMaskModel(config=InferenceConfig(max_enlarge=0.5))
    assert working_scale(1280, 720, InferenceConfig(working_width=None)) == 1.0
    assert working_scale(4000, 100, InferenceConfig(working_width=None, max_side=2000)) == 0.5
    with pytest.raises(InputError, match="inference config"):
        CableMaskModel(config=InferenceConfig(working_width=8))
    # a wide image runs at 448 px and comes back at its own size
    prob = CableMaskModel().probability(np.zeros((90, 1000, 3), np.uint8))
    assert prob.shape == (90, 1000)


def test_mirrors_average_the_mirrored_passes():
    """mirrors: the mean of the passes on the image and its mirror images, mirrored back;
    an unknown mirror is refused."""
    rng = np.random.default_rng(8)
    rgb = rng.integers(0, 255, (96, 160, 3), dtype=np.uint8)
    cv2.line(rgb, (10, 20), (150, 70), (30, 200, 30), 4)
    plain = CableMaskModel(config=InferenceConfig(working_width=None, mirrors=()))
    flipped = plain.probability(rgb[:, ::-1].copy())[:, ::-1]
    both = CableMaskModel(config=InferenceConfig(working_width=None, mirrors=("horizontal",)))
    np.testing.assert_allclose(
        both.probability(rgb), (plain.probability(rgb) + flipped) / 2, atol=1e-6
    )
    hv = InferenceConfig(working_width=None, mirrors=("horizontal", "vertical"))
    p = CableMaskModel(config=hv).probability(rgb)
    assert p.shape == (96, 160) and p.dtype == np.float32
    upright = plain.probability(rgb[::-1].copy())[::-1]
    np.testing.assert_allclose(p, (plain.probability(rgb) + flipped + upright) / 3, atol=1e-6)
    with pytest.raises(InputError, match="mirrors"):
        CableMaskModel(config=InferenceConfig(mirrors=("diagonal",)))
