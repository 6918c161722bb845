"""The simulated camera: blur length, drift statistics, noise variance, JPEG, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.sim.camera_effects import (
    CameraEffects,
    add_sensor_noise,
    blur_samples,
    camera_effects,
    drift_gains,
    jpeg_round_trip,
    render_settings,
    to_8bit,
    to_linear,
)
from cablekit.sim.interaction import InteractionConfig, make_grasp, record_interaction
from cablekit.sim.scene import SceneConfig, build_scene
from cablekit.sim.writer import write_recording


def test_presets_and_bad_values():
    assert camera_effects("none") is None
    realistic = camera_effects("realistic", seed=4)
    assert realistic.seed == 4 and realistic.shadows and realistic.jpeg_quality == 90
    assert render_settings(realistic).shadows and render_settings(realistic).shadow_size == 1024
    assert not render_settings(None).shadows
    with pytest.raises(InputError, match="--camera-effects"):
        camera_effects("cartoon")
    with pytest.raises(InputError, match="jpeg_quality"):
        CameraEffects(jpeg_quality=101)


def test_blur_samples_follow_the_gripper_speed():
    e = CameraEffects(exposure_time=1 / 60, blur_step=0.5, max_blur_samples=6)
    # 1/60 s of a 15 fps frame interval: a quarter of the image motion
    assert blur_samples(0.0, e, 15.0) == 1
    assert blur_samples(1.9, e, 15.0) == 1  # 0.475 px of blur
    assert blur_samples(2.0, e, 15.0) == 2  # 0.5 px
    assert blur_samples(6.0, e, 15.0) == 4  # 1.5 px
    assert blur_samples(500.0, e, 15.0) == 6
    assert blur_samples(500.0, CameraEffects(exposure_time=0.0), 15.0) == 1


def test_drift_is_slow_small_and_seeded():
    e = CameraEffects(exposure_drift=0.03, white_balance_drift=0.015, drift_time=3.0)
    gains = drift_gains(20000, e, 15.0, np.random.default_rng(1))
    assert gains.shape == (20000, 3) and gains.dtype == np.float32
    log = np.log(gains.astype(np.float64))
    exposure = log.mean(axis=1)  # the white balance has zero mean over channels
    assert 0.025 < exposure.std() < 0.035
    balance = log - exposure[:, None]
    assert 0.009 < balance.std() < 0.016
    # slow: consecutive frames differ far less than the spread (rho = exp(-1/45))
    assert np.abs(np.diff(exposure)).mean() < 0.3 * exposure.std()
    again = drift_gains(20000, e, 15.0, np.random.default_rng(1))
    np.testing.assert_array_equal(gains, again)


def test_sensor_noise_variance_is_shot_plus_read():
    e = CameraEffects(full_well=1000.0, read_noise=10.0)
    rng = np.random.default_rng(0)
    for level in (0.0, 0.05, 0.5):
        flat = np.full((200, 300, 3), level, np.float32)
        noisy = add_sensor_noise(flat, e, rng)
        expected = level / 1000.0 + (10.0 / 1000.0) ** 2
        assert abs(noisy.var() / expected - 1) < 0.03
        assert abs(noisy.mean() - level) < 0.001


def test_gamma_tables_and_jpeg():
    values = np.arange(256, dtype=np.uint8).reshape(16, 16)
    rgb = np.stack([values] * 3, axis=2)
    np.testing.assert_array_equal(to_8bit(to_linear(rgb)), rgb)
    assert to_linear(rgb)[8, 0, 0] == pytest.approx((128 / 255) ** 2.2, rel=1e-6)
    image = np.random.default_rng(3).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    assert jpeg_round_trip(image, 0) is image
    decoded = jpeg_round_trip(image, 90)
    assert decoded.shape == image.shape and decoded.dtype == np.uint8
    assert not np.array_equal(decoded, image)  # lossy
    smooth = np.tile(np.linspace(0, 255, 64, dtype=np.uint8)[None, :, None], (48, 1, 3))
    assert np.abs(jpeg_round_trip(smooth, 90).astype(int) - smooth).max() <= 4


def test_written_sequence_with_effects_is_seeded_and_keeps_exact_depth(tmp_path):
    from cablekit.io import read_sequence

    config = SceneConfig(width=64, height=48, cable_count=2, texture_size=(256, 192))
    effects = CameraEffects(seed=7, shadow_size=256)
    scene = build_scene(config, np.random.default_rng(3), render_settings(effects))
    written = {}
    try:
        scene.settle()
        short = InteractionConfig(
            frames_per_period=4, periods=1, actions=1, approach_frames=4, retract_frames=4
        )
        grasp = make_grasp(scene, 0, 20, short.actions)
        recording = record_interaction(scene, grasp, short)
        for name, e in (("plain", None), ("real", effects), ("again", effects)):
            write_recording(tmp_path / name, scene, recording, effects=e)
            written[name] = read_sequence(tmp_path / name)
        other = CameraEffects(seed=8, shadow_size=256, max_blur_samples=1)
        write_recording(tmp_path / "other", scene, recording, effects=other)
        written["other"] = read_sequence(tmp_path / "other")
    finally:
        scene.close()
    plain, real = written["plain"], written["real"]
    i = len(recording) // 2
    assert np.array_equal(real[i].rgb, written["again"][i].rgb)  # seeded
    assert not np.array_equal(real[i].rgb, written["other"][i].rgb)
    diff = np.abs(real[i].rgb.astype(int) - plain[i].rgb)
    assert 1.0 < diff.mean() < 40.0  # blur, noise, drift, JPEG; still the same scene
    np.testing.assert_array_equal(real[i].depth, plain[i].depth)  # depth stays exact
    np.testing.assert_array_equal(real[i].arm_mask, plain[i].arm_mask)
    gt = {name: tmp_path / name / "ground_truth" for name in ("plain", "real")}
    for path in sorted(gt["plain"].glob("flow_*.npz")):
        assert (gt["real"] / path.name).read_bytes() == path.read_bytes()  # exact flow
