"""Optical flow: direction convention, accuracy on synthetic cables, crop/scale, colour coding."""

from __future__ import annotations

import importlib.util

import cv2
import numpy as np
import pytest

from cablekit.errors import FormatError, InputError, MissingDependencyError
from cablekit.flow import (
    CroppedFlow,
    DISConfig,
    DISFlow,
    FlowEstimator,
    endpoint_error,
    flow_to_rgb,
    make_flow_estimator,
    opencv_threads,
    resize_flow,
    warp_by_flow,
)
from cablekit.flow.raft import clean_state_dict, padding_to_stride
from cablekit.flow.synthetic import CableSceneConfig, cable_flow_pair, textured_background
from cablekit.sequence import ImageCrop


def shifted_pair(shift: tuple[int, int], size=(160, 120), seed=0):
    """Target and image of a textured scene with ``image(p + shift) = target(p)``."""
    w, h = size
    dx, dy = shift
    margin = 20
    texture = textured_background(np.random.default_rng(seed), (w + 2 * margin, h + 2 * margin))
    texture = np.round(texture * 255).astype(np.uint8)
    target = texture[margin : margin + h, margin : margin + w]
    image = texture[margin - dy : margin - dy + h, margin - dx : margin - dx + w]
    return np.ascontiguousarray(target), np.ascontiguousarray(image)


def test_dis_flow_points_from_target_into_image():
    target, image = shifted_pair((3, -2))
    flow = DISFlow()(target, image)
    assert flow.shape == (120, 160, 2) and flow.dtype == np.float32
    inner = flow[15:-15, 15:-15]
    np.testing.assert_allclose(np.median(inner.reshape(-1, 2), axis=0), [3.0, -2.0], atol=0.1)
    # The convention itself: sampling the image at p + flow(p) gives back the target.
    warped = warp_by_flow(image, flow)
    assert np.abs(warped[15:-15, 15:-15].astype(float) - target[15:-15, 15:-15]).mean() < 2.0


def test_dis_recovers_smooth_displacement_on_thick_cables():
    pair = cable_flow_pair(np.random.default_rng(0), CableSceneConfig(thickness=14))
    assert np.linalg.norm(pair.flow, axis=2).max() == pytest.approx(7.0, abs=0.5)
    flow = make_flow_estimator("dis")(pair.target, pair.image)
    assert endpoint_error(flow, pair.flow).mean() < 0.5
    assert endpoint_error(flow, pair.flow, pair.cable_mask).mean() < 0.5


def test_finest_scale_zero_beats_the_stock_ultrafast_preset_on_moving_cables():
    config = CableSceneConfig(cables_only=True)
    for seed in (0, 2):
        pair = cable_flow_pair(np.random.default_rng(seed), config)
        ultrafast = DISFlow(DISConfig(preset="ultrafast"))
        ours = endpoint_error(ultrafast(pair.target, pair.image), pair.flow, pair.cable_mask)
        stock = DISFlow(DISConfig(preset="ultrafast", finest_scale=None))(pair.target, pair.image)
        stock_epe = endpoint_error(stock, pair.flow, pair.cable_mask)
        assert ours.mean() < 0.85 * stock_epe.mean()


def test_auto_preset_is_fast_for_small_inputs_and_ultrafast_for_large_ones():
    from cablekit.flow import AUTO_FAST_MAX_PIXELS, dis_preset_for

    assert DISConfig().preset == "auto"
    assert dis_preset_for(372, 351) == "fast" and dis_preset_for(754, 692) == "ultrafast"
    assert dis_preset_for(500, 500) == "fast" and dis_preset_for(501, 500) == "ultrafast"
    assert AUTO_FAST_MAX_PIXELS == 250_000
    auto = DISFlow()
    assert auto.preset_for(160, 120) == "fast" and auto.preset_for(1280, 720) == "ultrafast"
    # with upscale the preset follows the size DIS actually sees
    assert DISFlow(DISConfig(upscale=4.0)).preset_for(640, 480) == "ultrafast"
    target, image = shifted_pair((2, 3))
    np.testing.assert_array_equal(auto(target, image), DISFlow(DISConfig(preset="fast"))(target, image))
    assert not np.array_equal(
        auto(target, image), DISFlow(DISConfig(preset="ultrafast"))(target, image)
    )
    with pytest.raises(InputError, match="preset: expected auto or one of"):
        DISConfig(preset="slow")


def test_dis_upscale_returns_flow_at_the_input_size_in_input_pixels():
    target, image = shifted_pair((-4, 2))
    flow = make_flow_estimator("dis", upscale=1.5)(target, image)
    assert flow.shape == (120, 160, 2)
    np.testing.assert_allclose(
        np.median(flow[15:-15, 15:-15].reshape(-1, 2), axis=0), [-4.0, 2.0], atol=0.15
    )


def test_dis_patch_stride_option_still_recovers_a_shift():
    target, image = shifted_pair((2, 3))
    estimator = make_flow_estimator("dis", patch_stride=6)
    assert estimator._engine(estimator.preset_for(160, 120)).getPatchStride() == 6
    flow = estimator(target, image)
    np.testing.assert_allclose(
        np.median(flow[15:-15, 15:-15].reshape(-1, 2), axis=0), [2.0, 3.0], atol=0.15
    )
    with pytest.raises(InputError, match="patch_stride"):
        make_flow_estimator("dis", patch_stride=12)


def test_farneback_recovers_a_shift():
    target, image = shifted_pair((2, 1))
    flow = make_flow_estimator("farneback")(target, image)
    inner = flow[20:-20, 20:-20].reshape(-1, 2)
    np.testing.assert_allclose(np.median(inner, axis=0), [2.0, 1.0], atol=0.2)


def test_cropped_flow_recovers_a_shift_inside_the_crop_and_is_zero_outside():
    target, image = shifted_pair((3, 2), size=(200, 150), seed=1)
    crop = ImageCrop(origin=(30, 20), size=(120, 100), scale_factor=1.5)
    estimator = CroppedFlow(make_flow_estimator("dis"), crop)
    flow = estimator(target, image)
    valid = estimator.valid_mask(150, 200)
    assert flow.shape == (150, 200, 2)
    assert valid.sum() == 120 * 100 and valid[20:120, 30:150].all()
    assert not flow[~valid].any()
    inner = flow[30:110, 40:140]  # inside the crop, away from its border
    error = np.linalg.norm(inner - np.array([3.0, 2.0]), axis=2)
    assert np.median(error) < 0.3
    assert np.mean(error) < 0.3


def test_cropped_flow_rejects_a_crop_outside_the_image():
    target, image = shifted_pair((1, 1))
    estimator = CroppedFlow(make_flow_estimator("dis"), ImageCrop((100, 0), (100, 50)))
    with pytest.raises(InputError, match="crop"):
        estimator(target, image)


def test_resize_flow_scales_vectors_with_the_grid():
    flow = np.zeros((10, 20, 2), np.float32)
    flow[..., 0], flow[..., 1] = 2.0, -1.0
    out = resize_flow(flow, (30, 20))
    assert out.shape == (20, 30, 2)
    np.testing.assert_allclose(out[..., 0], 3.0, rtol=1e-6)
    np.testing.assert_allclose(out[..., 1], -2.0, rtol=1e-6)


def test_flow_to_rgb_colour_wheel():
    flow = np.array([[[0.0, 0.0], [2.0, 0.0], [-2.0, 0.0], [1.0, 0.0], [4.0, 0.0]]], np.float32)
    rgb = flow_to_rgb(flow, max_magnitude=2.0)
    assert rgb.shape == (1, 5, 3) and rgb.dtype == np.uint8
    assert rgb[0, 0].tolist() == [255, 255, 255]  # no motion: white
    assert rgb[0, 1].tolist() == [255, 0, 0]  # +u at full magnitude: red
    r, g, b = rgb[0, 2].tolist()  # -u: the opposite side of the wheel, cyan-blue
    assert r == 0 and g > 150 and b == 255
    assert rgb[0, 3].tolist() == [255, 128, 128]  # half magnitude: half saturated
    assert rgb[0, 4].tolist() == [191, 0, 0]  # beyond max_magnitude: darkened
    auto = flow_to_rgb(flow)  # scaled by the largest vector (4 px)
    assert auto[0, 4].tolist() == [255, 0, 0]
    with pytest.raises(InputError, match="max_magnitude"):
        flow_to_rgb(flow, max_magnitude=0.0)


def test_flow_to_rgb_draws_non_finite_vectors_black():
    flow = np.array([[[np.nan, 0.0], [1.0, 0.0]]], np.float32)
    assert flow_to_rgb(flow)[0, 0].tolist() == [0, 0, 0]


def test_estimators_follow_the_protocol_and_validate_input():
    estimator = make_flow_estimator()
    assert isinstance(estimator, FlowEstimator) and estimator.name == "dis"
    assert estimator.valid_mask(4, 5).shape == (4, 5) and estimator.valid_mask(4, 5).all()
    image = np.zeros((20, 30, 3), np.uint8)
    with pytest.raises(InputError, match="target"):
        estimator(image.astype(np.float32), image)
    with pytest.raises(InputError, match="image"):
        estimator(image, image[:10])


def test_make_flow_estimator_rejects_unknown_names_and_options():
    with pytest.raises(InputError, match="expected one of dis"):
        make_flow_estimator("sparse")
    with pytest.raises(InputError, match="unknown option levels"):
        make_flow_estimator("dis", levels=3)
    with pytest.raises(InputError, match="preset"):
        make_flow_estimator("dis", preset="slow")
    with pytest.raises(InputError, match="weights"):
        make_flow_estimator("raft")
    with pytest.raises(InputError, match="sequence_dir"):
        make_flow_estimator("oracle")


def test_threads_option_sets_opencv_threads_only_during_the_call():
    before = cv2.getNumThreads()
    target, image = shifted_pair((1, 0))
    make_flow_estimator("dis", threads=1)(target, image)
    assert cv2.getNumThreads() == before
    with opencv_threads(1):
        assert cv2.getNumThreads() == 1
    assert cv2.getNumThreads() == before


@pytest.mark.skipif(hasattr(cv2, "optflow"), reason="opencv-contrib is installed")
def test_contrib_methods_say_what_to_install():
    for method in ("tvl1", "deepflow", "rlof"):
        with pytest.raises(MissingDependencyError, match=r"cablekit\[contrib\]"):
            make_flow_estimator(method)


@pytest.mark.skipif(not hasattr(cv2, "optflow"), reason="opencv-contrib is not installed")
@pytest.mark.parametrize("method", ["tvl1", "deepflow", "rlof"])
def test_contrib_methods_recover_a_shift(method):
    target, image = shifted_pair((2, -1), size=(96, 80))
    flow = make_flow_estimator(method)(target, image)
    np.testing.assert_allclose(
        np.median(flow[15:-15, 15:-15].reshape(-1, 2), axis=0), [2.0, -1.0], atol=0.3
    )


def test_raft_missing_weights_file_names_the_path(tmp_path):
    missing = tmp_path / "raft_small.pth"
    with pytest.raises(InputError, match=r"raft_small\.pth"):
        make_flow_estimator("raft", weights=missing)


@pytest.mark.skipif(importlib.util.find_spec("torch") is not None, reason="torch is installed")
def test_raft_without_torch_says_what_to_install(tmp_path):
    weights = tmp_path / "raft_small.pth"
    weights.write_bytes(b"not used")
    with pytest.raises(MissingDependencyError, match=r"cablekit\[raft\]"):
        make_flow_estimator("raft", weights=weights)


def test_raft_input_helpers_pad_to_stride_and_unwrap_state_dicts(tmp_path):
    assert padding_to_stride(480, 640) == (0, 0)
    assert padding_to_stride(483, 641) == (5, 7)
    state = {"module.fnet.weight": 1, "module.cnet.bias": 2}
    assert clean_state_dict({"model": state}, tmp_path) == {"fnet.weight": 1, "cnet.bias": 2}
    assert clean_state_dict({"state_dict": state}, tmp_path)["cnet.bias"] == 2
    with pytest.raises(FormatError, match="state dict"):
        clean_state_dict([1, 2], tmp_path)
