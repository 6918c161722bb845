"""Photo effects applied to a rendered image: what a real camera adds.

Exposure and gamma, white balance, vignetting, defocus and motion blur,
a shallow depth of field (the cables sharp, everything else out of focus),
resolution loss, sensor noise and JPEG compression, each drawn from a
``numpy.random.Generator`` with the ranges of :class:`PhotoConfig`. The
mask is geometry and is not changed by any of them.

The depth of field is off by default (``simulate masks --depth-of-field P``)
and draws from a stream jumped far ahead of the image's own
(:meth:`numpy.random.PCG64.jumped`), so an image it leaves out is byte-equal
to one rendered before it existed.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class PhotoConfig:
    """Ranges and probabilities of the photo effects (blur sizes in px at 512 px width)."""

    exposure: tuple[float, float] = (0.7, 1.5)
    gamma: tuple[float, float] = (0.75, 1.35)
    white_balance: float = 0.12
    vignetting_probability: float = 0.3
    defocus_probability: float = 0.4
    defocus_sigma: tuple[float, float] = (0.3, 1.8)
    motion_probability: float = 0.15
    motion_length: tuple[int, int] = (3, 9)
    downscale_probability: float = 0.15
    noise_sigma: tuple[float, float] = (0.0, 8.0)
    jpeg_probability: float = 0.5
    jpeg_quality: tuple[int, int] = (30, 95)
    depth_of_field_probability: float = 0.0
    depth_of_field_sigma: tuple[float, float] = (2.0, 9.0)


def exposure_and_white_balance(
    image: np.ndarray, rng: np.random.Generator, config: PhotoConfig
) -> np.ndarray:
    """Scale by an exposure gain and per-channel white-balance gains, then apply a gamma.

    ``image`` is ``(H, W, 3)`` uint8; the result is float32 in [0, 1]. The
    per-channel curve is pointwise, so it is applied as a 256-entry table.
    """
    gain = rng.uniform(*config.exposure) * np.clip(
        1 + rng.normal(0, config.white_balance, 3), 0.6, 1.5
    )
    gamma = rng.uniform(*config.gamma)
    levels = np.arange(256, dtype=np.float64)[:, None] / 255.0
    table = np.clip(levels * gain[None, :], 0, 1) ** gamma
    return cv2.LUT(image, table.astype(np.float32).reshape(256, 1, 3))


def vignetting(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Darken the corners (radial fall-off of strength up to 50 %)."""
    h, w = image.shape[:2]
    y, x = np.ogrid[0:h, 0:w]
    r2 = ((x - w / 2) / (w / 2)) ** 2 + ((y - h / 2) / (h / 2)) ** 2
    fall = (1 - rng.uniform(0.1, 0.5) * np.clip(r2 / 2, 0, 1)).astype(np.float32)
    return image * fall[..., None]


def defocus(image: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian defocus blur of ``sigma`` px."""
    return cv2.GaussianBlur(image, (0, 0), sigma)


def depth_of_field(image: np.ndarray, mask: np.ndarray, sigma: float) -> np.ndarray:
    """Cables in focus, the rest ``sigma`` px out of focus: the sharp image over the blurred
    one where ``mask`` (``(H, W)`` bool) is set, with a one-pixel soft edge.

    Real photos of cables are focused on them, and walls, windows and desks behind fall
    into smooth blobs that a model trained only on sharp scenes takes for cable.
    """
    alpha = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 0.7)[..., None]
    return image * alpha + defocus(image, sigma) * (1.0 - alpha)


def motion_blur(image: np.ndarray, rng: np.random.Generator, length: int) -> np.ndarray:
    """Linear motion blur ``length`` px long in a random direction."""
    kernel = np.zeros((length, length), np.float32)
    kernel[length // 2, :] = 1.0
    rot = cv2.getRotationMatrix2D(((length - 1) / 2, (length - 1) / 2), rng.uniform(0, 180), 1.0)
    kernel = cv2.warpAffine(kernel, rot, (length, length))
    return cv2.filter2D(image, -1, kernel / max(float(kernel.sum()), 1e-6))


def downscale(image: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Lose resolution: shrink by 1.5-3x and enlarge back (a cheaper camera)."""
    h, w = image.shape[:2]
    f = rng.uniform(1.5, 3.0)
    small = cv2.resize(
        image, (max(int(w / f), 8), max(int(h / f), 8)), interpolation=cv2.INTER_AREA
    )
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def sensor_noise(image: np.ndarray, rng: np.random.Generator, sigma: float) -> np.ndarray:
    """Signal-dependent Gaussian noise of ``sigma`` (in 8-bit levels at mid-grey).

    One ``(H, W)`` field of independent standard normals is drawn; the channels take it
    circularly shifted by different random offsets, so every pixel's three values are
    independent draws (a third of the random numbers of one field per channel).
    """
    h, w = image.shape[:2]
    field = rng.standard_normal((h, w), dtype=np.float32)
    shifts = rng.integers(1, h * w, 2)
    flat = field.reshape(-1)
    noise = np.stack([flat, np.roll(flat, int(shifts[0])), np.roll(flat, int(shifts[1]))], 1)
    scale = cv2.sqrt(np.clip(image, 0.02, 1.0) * np.float32(2.0)) * np.float32(sigma / 255.0)
    return image + noise.reshape(h, w, 3) * scale


def jpeg(image: np.ndarray, quality: int) -> np.ndarray:
    """JPEG compression round trip at ``quality`` (uint8 RGB in and out)."""
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    return cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if ok else image


def photo_effects(
    rgb: np.ndarray,
    rng: np.random.Generator,
    config: PhotoConfig | None = None,
    mask: np.ndarray | None = None,
) -> np.ndarray:
    """Apply the random photo effects to an ``(H, W, 3)`` uint8 RGB image; returns uint8 RGB.

    ``mask`` (``(H, W)`` bool, the cables) enables the depth of field.
    """
    config = config or PhotoConfig()
    scale = rgb.shape[1] / 512.0
    img = exposure_and_white_balance(np.ascontiguousarray(rgb, dtype=np.uint8), rng, config)
    if mask is not None and config.depth_of_field_probability > 0:
        focus = np.random.Generator(rng.bit_generator.jumped())
        if focus.random() < config.depth_of_field_probability:
            img = depth_of_field(img, mask, focus.uniform(*config.depth_of_field_sigma) * scale)
    if rng.random() < config.vignetting_probability:
        img = vignetting(img, rng)
    if rng.random() < config.defocus_probability:
        img = defocus(img, rng.uniform(*config.defocus_sigma) * scale)
    if rng.random() < config.motion_probability:
        lo, hi = config.motion_length
        img = motion_blur(img, rng, max(int(rng.integers(lo, hi + 1) * scale), 2))
    if rng.random() < config.downscale_probability:
        img = downscale(img, rng)
    img = sensor_noise(img, rng, rng.uniform(*config.noise_sigma))
    out = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
    if rng.random() < config.jpeg_probability:
        out = jpeg(out, int(rng.integers(config.jpeg_quality[0], config.jpeg_quality[1] + 1)))
    return out
