"""Procedural background textures: the four backgrounds of Table I (MCor paper).

``plain wood``, ``bushes``, ``printed cables`` and ``printed hoses``, each an
``(H, W, 3)`` uint8 RGB image drawn from a ``numpy.random.Generator``: the
same generator state gives the same image. The printed ones are deliberate
distractors: cable-like texture that never moves.
"""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.errors import InputError

#: Background names, in the order of Table I (MCor paper).
BACKGROUNDS = ("wood", "bushes", "cables", "hoses")

#: Mounts: hoses on connectors of a task board, ropes on an aluminium frame (Fig. 1).
#: (Kept here, beside the backgrounds, so option lists need not load MuJoCo.)
MOUNTS = ("board", "frame")

#: Typical garden-hose and rope colours, RGB in [0, 1].
HOSE_COLORS = (
    (0.10, 0.50, 0.15),
    (0.85, 0.75, 0.10),
    (0.10, 0.30, 0.70),
    (0.85, 0.35, 0.05),
    (0.12, 0.12, 0.12),
    (0.55, 0.75, 0.20),
    (0.70, 0.10, 0.10),
)
ROPE_COLORS = (
    (0.15, 0.25, 0.60),
    (0.80, 0.80, 0.78),
    (0.60, 0.15, 0.15),
    (0.20, 0.45, 0.30),
    (0.85, 0.55, 0.15),
)


def smooth_noise(rng: np.random.Generator, shape: tuple[int, int], scale: float) -> np.ndarray:
    """Gaussian-blurred white noise normalised to zero mean, unit std, ``(H, W)`` float32."""
    noise = rng.standard_normal(shape).astype(np.float32)
    noise = cv2.GaussianBlur(noise, (0, 0), max(scale, 0.5))
    return (noise - noise.mean()) / max(float(noise.std()), 1e-6)


def wood_texture(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Plain wood (plywood/cardboard): warm base colour, wavy grain."""
    base = np.array([0.72, 0.56, 0.38]) * rng.uniform(0.85, 1.1)
    y = np.mgrid[0:height, 0:width][0].astype(np.float32)
    warp = 25.0 * smooth_noise(rng, (height, width), 60.0)
    period = rng.uniform(9.0, 16.0)
    grain = np.sin(2 * np.pi * (y + warp) / period) * 0.5 + 0.5
    fine = smooth_noise(rng, (height, width), 1.5)
    tone = 1.0 + 0.06 * smooth_noise(rng, (height, width), 120.0) - 0.08 * grain + 0.03 * fine
    img = np.clip(base[None, None, :] * tone[..., None], 0, 1)
    return (img * 255).astype(np.uint8)


def bushes_texture(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """Bushes: layered leaves of many greens with shadows between them."""
    img = np.zeros((height, width, 3), np.float32)
    img[:] = (0.08, 0.16, 0.06)
    n_leaves = int(width * height / 90)
    for _ in range(n_leaves):
        cx, cy = rng.integers(0, width), rng.integers(0, height)
        a, b = rng.uniform(4, 14), rng.uniform(2, 6)
        green = np.array([rng.uniform(0.1, 0.35), rng.uniform(0.3, 0.65), rng.uniform(0.05, 0.2)])
        shade = rng.uniform(0.5, 1.1)
        cv2.ellipse(
            img,
            (int(cx), int(cy)),
            (int(a), int(b)),
            float(rng.uniform(0, 180)),
            0,
            360,
            tuple(float(c) for c in green * shade),
            -1,
            cv2.LINE_AA,
        )
    img *= (1.0 + 0.15 * smooth_noise(rng, (height, width), 40.0))[..., None]
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def _random_curve(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A smooth random curve crossing the image, ``(M, 2)`` int32 pixel points."""
    n = int(rng.integers(3, 6))
    pts = np.column_stack([rng.uniform(-0.1, 1.1, n) * width, rng.uniform(-0.1, 1.1, n) * height])
    pts = pts[np.argsort(pts[:, 0] if rng.random() < 0.5 else pts[:, 1])]
    t = np.linspace(0, 1, n)
    tt = np.linspace(0, 1, 200)
    curve = np.column_stack([np.interp(tt, t, pts[:, 0]), np.interp(tt, t, pts[:, 1])])
    kernel = np.ones(51) / 51
    smooth = np.column_stack(
        [np.convolve(np.pad(curve[:, i], 25, mode="edge"), kernel, mode="valid") for i in (0, 1)]
    )
    return smooth.astype(np.int32)


def _draw_tubes(
    img: np.ndarray,
    rng: np.random.Generator,
    count: int,
    thickness: tuple[int, int],
    colors: tuple[tuple[float, float, float], ...],
) -> None:
    """Draw shaded tubes (dark rim, base colour, highlight) along random curves."""
    h, w = img.shape[:2]
    for _ in range(count):
        curve = _random_curve(rng, w, h)
        t = int(rng.integers(thickness[0], thickness[1] + 1))
        color = np.asarray(colors[int(rng.integers(len(colors)))], np.float32)
        color = np.clip(color * rng.uniform(0.8, 1.15), 0, 1)
        cv2.polylines(img, [curve], False, tuple(float(c) for c in color * 0.45), t, cv2.LINE_AA)
        cv2.polylines(
            img, [curve], False, tuple(float(c) for c in color), max(1, int(t * 0.7)), cv2.LINE_AA
        )
        highlight = np.clip(color * 0.5 + 0.5, 0, 1)
        offset = curve + np.array([0, -max(1, t // 5)], np.int32)
        cv2.polylines(
            img, [offset], False, tuple(float(c) for c in highlight), max(1, t // 6), cv2.LINE_AA
        )


def printed_cables_texture(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A printed photo of many thin cables on a light desk."""
    img = np.zeros((height, width, 3), np.float32)
    img[:] = (0.82, 0.80, 0.76)
    img *= (1.0 + 0.05 * smooth_noise(rng, (height, width), 80.0))[..., None]
    colors = ((0.1, 0.1, 0.1), (0.9, 0.9, 0.9), (0.2, 0.3, 0.8), (0.8, 0.2, 0.2), (0.9, 0.7, 0.1))
    _draw_tubes(img, rng, int(rng.integers(25, 40)), (3, 7), colors)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def printed_hoses_texture(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A printed photo of coiled garden hoses on grass."""
    img = np.zeros((height, width, 3), np.float32)
    img[:] = (0.25, 0.42, 0.18)
    img *= (1.0 + 0.12 * smooth_noise(rng, (height, width), 10.0))[..., None]
    _draw_tubes(img, rng, int(rng.integers(12, 20)), (9, 16), HOSE_COLORS)
    return (np.clip(img, 0, 1) * 255).astype(np.uint8)


def background_texture(
    name: str, rng: np.random.Generator, width: int = 1024, height: int = 768
) -> np.ndarray:
    """One of :data:`BACKGROUNDS` as an ``(height, width, 3)`` uint8 RGB image."""
    makers = {
        "wood": wood_texture,
        "bushes": bushes_texture,
        "cables": printed_cables_texture,
        "hoses": printed_hoses_texture,
    }
    if name not in makers:
        raise InputError(f"background: expected one of {', '.join(BACKGROUNDS)}, got {name!r}")
    return makers[name](rng, int(width), int(height))
