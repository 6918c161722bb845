"""Procedural textures for mask scenes: surfaces a real photo of cables sits on.

Each maker draws an ``(S, S, 3)`` uint8 RGB image from a
``numpy.random.Generator``. Besides plain and natural surfaces (wood, noise,
concrete, fabric, bushes) there are deliberate non-cable distractors: printed
lines, grids, pegboards, text-like rows of glyphs and stripes, so that a thin
dark line alone is not enough to call a pixel "cable".
"""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.sim.textures import bushes_texture
from cablekit.sim.textures import smooth_noise as full_resolution_noise

#: Blur scale (px) from which :func:`smooth_noise` draws the noise at a lower resolution.
COARSE_SCALE = 4.0


def smooth_noise(rng: np.random.Generator, shape: tuple[int, int], scale: float) -> np.ndarray:
    """Gaussian-blurred white noise, zero mean and unit std, ``(H, W)`` float32.

    Like :func:`cablekit.sim.textures.smooth_noise`, but noise blurred over
    ``scale >= COARSE_SCALE`` px is drawn and blurred on a grid ``scale / 2`` times
    coarser, then enlarged (bicubic): the same smooth field for a fraction of the
    cost of a wide blur at full resolution.
    """
    if scale < COARSE_SCALE:
        return full_resolution_noise(rng, shape, scale)
    factor = scale / 2.0
    h, w = shape
    small = (max(int(np.ceil(h / factor)) + 2, 2), max(int(np.ceil(w / factor)) + 2, 2))
    noise = cv2.GaussianBlur(rng.standard_normal(small).astype(np.float32), (0, 0), 2.0)
    full = cv2.resize(
        noise,
        (int(np.ceil(small[1] * factor)), int(np.ceil(small[0] * factor))),
        interpolation=cv2.INTER_CUBIC,
    )[:h, :w]
    return (full - full.mean()) / max(float(full.std()), 1e-6)


def _random_colour(rng: np.random.Generator, saturation: float = 0.6) -> np.ndarray:
    """An RGB colour in [0, 1]: random hue, saturation up to ``saturation``, any value."""
    hsv = np.array(
        [[[rng.uniform(0, 180), rng.uniform(0, saturation) * 255, rng.uniform(30, 250)]]],
        dtype=np.float32,
    ).astype(np.uint8)
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0].astype(np.float32) / 255.0


def _to_uint8(img: np.ndarray) -> np.ndarray:
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def plain_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """A plain painted or laminated surface with faint smooth shading."""
    base = _random_colour(rng, 0.5)
    tone = 1.0 + rng.uniform(0.01, 0.08) * smooth_noise(rng, (size, size), size / 6)
    fine = rng.uniform(0.0, 0.04) * smooth_noise(rng, (size, size), 0.7)
    return _to_uint8(base[None, None] * (tone + fine)[..., None])


def noise_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """Multi-scale coloured noise: concrete, granite, carpet, foam."""
    a, b = _random_colour(rng, 0.4), _random_colour(rng, 0.4)
    t = np.zeros((size, size), np.float32)
    for scale in (0.8, 3.0, 12.0, 40.0):
        t += rng.uniform(0.0, 1.0) * smooth_noise(rng, (size, size), scale)
    t = 1.0 / (1.0 + np.exp(-t * rng.uniform(0.5, 2.0)))
    return _to_uint8(a[None, None] * t[..., None] + b[None, None] * (1 - t[..., None]))


def fabric_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """Woven cloth or a cutting mat: fine crossed threads."""
    base = _random_colour(rng, 0.7)
    y, x = np.mgrid[0:size, 0:size].astype(np.float32)
    period = rng.uniform(2.0, 6.0)
    weave = np.sin(2 * np.pi * x / period) * np.sin(2 * np.pi * y / period)
    tone = 1.0 + 0.12 * weave + 0.05 * smooth_noise(rng, (size, size), 20.0)
    return _to_uint8(base[None, None] * tone[..., None])


def grid_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """A printed grid or cutting-mat pattern: thin lines on a plain ground."""
    img = plain_texture(rng, size).astype(np.float32) / 255
    colour = _random_colour(rng, 0.8)
    step = int(rng.integers(12, 80))
    width = int(rng.integers(1, 4))
    for k in range(0, size, step):
        cv2.line(img, (k, 0), (k, size), tuple(map(float, colour)), width, cv2.LINE_AA)
        cv2.line(img, (0, k), (size, k), tuple(map(float, colour)), width, cv2.LINE_AA)
    return _to_uint8(img)


def lines_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """Printed straight and gently curved lines (drawings, tape edges, markings)."""
    img = plain_texture(rng, size).astype(np.float32) / 255
    for _ in range(int(rng.integers(3, 30))):
        colour = tuple(map(float, _random_colour(rng, 0.9)))
        p = rng.uniform(-0.2, 1.2, (int(rng.integers(2, 4)), 2)) * size
        cv2.polylines(
            img, [p.astype(np.int32)], False, colour, int(rng.integers(1, 8)), cv2.LINE_AA
        )
    return _to_uint8(img)


def text_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """Rows of text-like glyphs: labels, posters, printed sheets, screens."""
    img = plain_texture(rng, size)
    ink = tuple(map(float, _random_colour(rng, 0.5) * rng.uniform(0.0, 0.5) * 255))
    scale = rng.uniform(0.3, 1.6)
    letters = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 -/"
    row = int(30 * scale) + 4
    for y in range(row, size, row):
        text = "".join(rng.choice(list(letters), size=int(size / (12 * scale) + 1)))
        cv2.putText(img, text, (2, y), int(rng.integers(0, 8)), scale, ink, 1, cv2.LINE_AA)
    return img


def pegboard_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """A perforated lab pegboard or breadboard: a regular array of holes."""
    img = plain_texture(rng, size).astype(np.float32) / 255
    step = int(rng.integers(8, 40))
    hole = max(1, int(step * rng.uniform(0.1, 0.3)))
    dark = tuple(map(float, img[0, 0] * 0.2))
    for y in range(step // 2, size, step):
        for x in range(step // 2, size, step):
            cv2.circle(img, (x, y), hole, dark, -1, cv2.LINE_AA)
    return _to_uint8(img)


def stripes_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """Parallel stripes of two colours (planks, tiles, shelving, blinds)."""
    a, b = _random_colour(rng, 0.7), _random_colour(rng, 0.7)
    y = np.mgrid[0:size, 0:size][0].astype(np.float32)
    period = rng.uniform(8, 120)
    duty = rng.uniform(0.05, 0.9)
    s = ((y / period) % 1.0 < duty).astype(np.float32)
    s = cv2.GaussianBlur(s, (0, 0), rng.uniform(0.3, 2.0))
    img = a[None, None] * s[..., None] + b[None, None] * (1 - s[..., None])
    if rng.random() < 0.5:
        img = np.ascontiguousarray(np.rot90(img))
    return _to_uint8(img * (1 + 0.05 * smooth_noise(rng, (size, size), 30.0))[..., None])


def wood(rng: np.random.Generator, size: int) -> np.ndarray:
    """Plain wood (plywood, cardboard) as cablekit's table top draws it (warm base colour,
    wavy grain), with the coarse-grid :func:`smooth_noise`, tinted."""
    base = np.array([0.72, 0.56, 0.38]) * rng.uniform(0.85, 1.1)
    y = np.mgrid[0:size, 0:size][0].astype(np.float32)
    warp = 25.0 * smooth_noise(rng, (size, size), 60.0)
    grain = np.sin(2 * np.pi * (y + warp) / rng.uniform(9.0, 16.0)) * 0.5 + 0.5
    fine = smooth_noise(rng, (size, size), 1.5)
    tone = 1.0 + 0.06 * smooth_noise(rng, (size, size), 120.0) - 0.08 * grain + 0.03 * fine
    img = base[None, None, :] * tone[..., None] * rng.uniform(0.5, 1.2, 3)
    return _to_uint8(img)


def bushes(rng: np.random.Generator, size: int) -> np.ndarray:
    """Leaves (outdoor scenes)."""
    return bushes_texture(rng, size, size)


#: Texture makers and their relative frequencies.
TEXTURES = {
    "plain": (plain_texture, 3.0),
    "noise": (noise_texture, 2.0),
    "wood": (wood, 2.0),
    "fabric": (fabric_texture, 1.0),
    "grid": (grid_texture, 1.0),
    "lines": (lines_texture, 1.0),
    "text": (text_texture, 1.0),
    "pegboard": (pegboard_texture, 0.7),
    "stripes": (stripes_texture, 1.0),
    "bushes": (bushes, 0.3),
}


def random_texture(rng: np.random.Generator, size: int) -> np.ndarray:
    """One texture of a random kind (weights in :data:`TEXTURES`), ``(size, size, 3)`` uint8."""
    names = list(TEXTURES)
    weights = np.array([TEXTURES[n][1] for n in names])
    name = names[int(rng.choice(len(names), p=weights / weights.sum()))]
    return TEXTURES[name][0](rng, size)
