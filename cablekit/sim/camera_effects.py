"""A camera, not a cartoon: what a real RGB camera adds to a rendered image.

The renderer gives flat, noise-free images. :class:`CameraModel` turns each
rendered frame of a recording into what a camera on a robot records, in this
order (one small function per step):

1. **shadows** of the arm and the cables: MuJoCo shadow mapping of the key
   light (``castshadow``), switched on in the renderer
   (:func:`render_settings`);
2. **motion blur**: the exposure integrates the scene over
   ``exposure_time`` before each frame; the number of sub-exposures follows
   the gripper's image speed (:func:`blur_samples`), each one a render at
   linearly interpolated joint and mocap positions, averaged in linear light
   (:func:`expose`);
3. **exposure and white-balance drift**: slow per-frame gains, an
   Ornstein-Uhlenbeck process in log gain (:func:`drift_gains`);
4. **sensor noise**: shot noise (Poisson, approximated as Gaussian with
   variance ``signal / full_well``) plus read noise, in linear light
   (:func:`add_sensor_noise`), then the sRGB-like gamma and 8-bit quantisation;
5. **JPEG compression** at ``jpeg_quality`` (:func:`jpeg_round_trip`).

Depth, masks and ground truth stay exact. Everything is seeded: frame ``i``
of a sequence gets the same effects whatever process renders it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from cablekit.errors import InputError
from cablekit.sim.render import RenderSettings

#: ``--camera-effects`` choices.
CAMERA_EFFECTS = ("none", "realistic")
GAMMA = 2.2
#: Levels of the (square-root domain) linear-light to 8-bit lookup table.
LINEAR_LEVELS = 4096


@dataclass(frozen=True)
class CameraEffects:
    """What the simulated camera adds (defaults: a RealSense-like colour camera indoors).

    Parameters
    ----------
    shadows : bool
        Shadow mapping of the key light.
    shadow_size : int
        Shadow map side, pixels (soft-edged, and cheap on software GL).
    exposure_time : float
        Seconds the shutter is open before each frame (1/60 s at 15 fps).
    blur_step : float
        Pixels of gripper image motion per extra sub-exposure.
    max_blur_samples : int
        Most sub-exposures per frame (renders).
    full_well : float
        Electrons of a white pixel: shot-noise variance is ``signal / full_well``
        in linear units (2000 e-: ~2.2 % at white, more in the dark after gamma).
    read_noise : float
        Read noise, electrons.
    exposure_drift, white_balance_drift : float
        Stationary standard deviation of the log exposure gain and of each
        channel's log white-balance gain.
    drift_time : float
        Time constant of the drifts, seconds.
    jpeg_quality : int
        JPEG quality 1-100 of the recorded images (0: no compression).
    seed : int
        Seed of the noise and drifts.
    """

    shadows: bool = True
    shadow_size: int = 1024
    exposure_time: float = 1.0 / 60.0
    blur_step: float = 0.5
    max_blur_samples: int = 6
    full_well: float = 2000.0
    read_noise: float = 6.0
    exposure_drift: float = 0.03
    white_balance_drift: float = 0.015
    drift_time: float = 3.0
    jpeg_quality: int = 90
    seed: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.exposure_time < 1:
            raise InputError(f"exposure_time: expected 0 to 1 s, got {self.exposure_time}")
        if not self.blur_step > 0 or self.max_blur_samples < 1:
            raise InputError("blur_step and max_blur_samples: expected > 0 and >= 1")
        if not self.full_well > 0 or self.read_noise < 0:
            raise InputError("full_well and read_noise: expected > 0 and >= 0")
        if not 0 <= self.jpeg_quality <= 100:
            raise InputError(f"jpeg_quality: expected 0 to 100, got {self.jpeg_quality}")


def camera_effects(name: str, seed: int = 0) -> CameraEffects | None:
    """The preset ``--camera-effects NAME``: None for ``none``."""
    if name not in CAMERA_EFFECTS:
        raise InputError(
            f"--camera-effects: expected one of {', '.join(CAMERA_EFFECTS)}, got {name!r}"
        )
    return None if name == "none" else CameraEffects(seed=seed)


def render_settings(effects: CameraEffects | None) -> RenderSettings:
    """Renderer settings for the effects (shadow mapping on when asked)."""
    if effects is None or not effects.shadows:
        return RenderSettings()
    return RenderSettings(shadows=True, shadow_size=effects.shadow_size)


# --- step 2: motion blur --------------------------------------------------------------------


def blur_samples(image_speed: float, effects: CameraEffects, fps: float) -> int:
    """Sub-exposures for a gripper moving ``image_speed`` pixels per frame interval."""
    length = image_speed * effects.exposure_time * fps
    return int(min(effects.max_blur_samples, 1 + math.floor(length / effects.blur_step)))


def gripper_image_speed(camera, positions: np.ndarray, i: int) -> float:
    """Pixels the gripper moved in the image from frame ``i - 1`` to ``i`` (0 for ``i = 0``)."""
    if i == 0:
        return 0.0
    uv, _ = camera.project(np.asarray(positions[i - 1 : i + 1], float))
    speed = float(np.linalg.norm(uv[1] - uv[0]))
    return speed if math.isfinite(speed) else 0.0


def _positions(scene, state: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    scene.set_state(state)
    d = scene.data
    return d.qpos.copy(), d.mocap_pos.copy(), d.mocap_quat.copy()


def expose(
    scene, states: list[np.ndarray], i: int, linear: np.ndarray, samples: int, fraction: float
) -> np.ndarray:
    """Average ``samples`` renders over the exposure before frame ``i``, linear light.

    ``linear`` is frame ``i`` itself (the exposure's end), ``(H, W, 3)`` float32
    in [0, 1]; the others are rendered at positions interpolated between
    frames ``i - 1`` and ``i`` over the last ``fraction`` of the frame
    interval (exposure time x fps). The scene is left in ``states[i]``.
    """
    if samples < 2 or i == 0:
        return linear
    before, after = _positions(scene, states[i - 1]), _positions(scene, states[i])
    total = linear.astype(np.float32, copy=True)
    try:
        for k in range(samples - 1):
            t = 1.0 - fraction * (1.0 - k / (samples - 1))
            d = scene.data
            d.qpos[:], d.mocap_pos[:], d.mocap_quat[:] = (
                (1 - t) * a + t * b for a, b in zip(before, after, strict=True)
            )
            mujoco.mj_forward(scene.model, d)
            total += to_linear(scene.render(segmentation=False).rgb)
    finally:
        scene.set_state(states[i])
    return total / samples


# --- steps 3-5: drift, noise, compression ------------------------------------------------------


def to_linear(rgb: np.ndarray) -> np.ndarray:
    """8-bit sRGB-like values to linear light in [0, 1], float32 (a lookup table)."""
    table = ((np.arange(256, dtype=np.float64) / 255.0) ** GAMMA).astype(np.float32)
    return table[rgb]


def to_8bit(linear: np.ndarray) -> np.ndarray:
    """Linear light in [0, 1] to 8-bit gamma-encoded values.

    A lookup on ``sqrt(linear)`` quantised to :data:`LINEAR_LEVELS` levels,
    fine enough to keep every dark 8-bit level apart.
    """
    levels = np.linspace(0.0, 1.0, LINEAR_LEVELS) ** 2
    table = np.rint(255.0 * levels ** (1.0 / GAMMA)).astype(np.uint8)
    root = np.sqrt(np.clip(linear, 0.0, 1.0))
    return table[(root * (LINEAR_LEVELS - 1) + 0.5).astype(np.intp)]


def drift_gains(frames: int, effects: CameraEffects, fps: float, rng: np.random.Generator):
    """Per-frame exposure x white-balance gains, ``(frames, 3)`` float32.

    Log gains follow ``x_i = rho x_{i-1} + sigma sqrt(1 - rho^2) e_i`` with
    ``rho = exp(-1 / (drift_time fps))``, started in the stationary law.
    """
    rho = math.exp(-1.0 / max(effects.drift_time * fps, 1e-9))
    sigma = np.array([effects.exposure_drift] + [effects.white_balance_drift] * 3)
    x = np.empty((frames, 4))
    x[0] = sigma * rng.standard_normal(4)
    for i in range(1, frames):
        x[i] = rho * x[i - 1] + sigma * math.sqrt(1 - rho * rho) * rng.standard_normal(4)
    return np.exp(x[:, :1] + x[:, 1:] - x[:, 1:].mean(axis=1, keepdims=True)).astype(np.float32)


def add_sensor_noise(
    linear: np.ndarray, effects: CameraEffects, rng: np.random.Generator
) -> np.ndarray:
    """Shot and read noise on linear light: variance ``s / W + (r / W)^2`` (``W`` full well)."""
    w = np.float32(effects.full_well)
    variance = np.maximum(linear, 0) / w + np.float32((effects.read_noise / effects.full_well) ** 2)
    noise = rng.standard_normal(linear.shape, dtype=np.float32)
    return linear + noise * np.sqrt(variance)


def jpeg_round_trip(rgb: np.ndarray, quality: int) -> np.ndarray:
    """``rgb`` encoded as JPEG at ``quality`` and decoded (unchanged for quality 0)."""
    if quality == 0:
        return rgb
    ok, data = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise InputError("jpeg_quality: OpenCV could not encode the image")
    return np.ascontiguousarray(cv2.imdecode(data, cv2.IMREAD_COLOR)[..., ::-1])


class CameraModel:
    """The effects of one recording: ``model(scene, i, rgb)`` gives what the camera recorded.

    Parameters
    ----------
    effects : CameraEffects
    recording : Recording
        Its states (motion blur) and gripper positions (blur length).
    fps : float
        Camera frame rate, frames per second.
    """

    def __init__(self, effects: CameraEffects, recording, fps: float) -> None:
        self.effects = effects
        self.recording = recording
        self.fps = float(fps)
        rng = np.random.default_rng([effects.seed, 0])
        self.gains = drift_gains(len(recording), effects, self.fps, rng)

    def __call__(self, scene, i: int, rgb: np.ndarray) -> np.ndarray:
        """Frame ``i``'s recorded image from its render ``rgb`` (scene in ``states[i]``)."""
        e = self.effects
        speed = gripper_image_speed(scene.camera, self.recording.gripper_positions, i)
        samples = blur_samples(speed, e, self.fps)
        fraction = min(1.0, e.exposure_time * self.fps)
        linear = expose(scene, self.recording.states, i, to_linear(rgb), samples, fraction)
        linear = linear * self.gains[i]
        linear = add_sensor_noise(linear, e, np.random.default_rng([e.seed, 1, i]))
        return jpeg_round_trip(to_8bit(linear), e.jpeg_quality)
