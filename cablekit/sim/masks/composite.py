"""Harness photos composed in 2D: lit wires drawn over a photo or texture, in focus.

The rendered scenes (:mod:`cablekit.sim.masks.layout`) are 3D rooms seen from
anywhere; real photos of harnesses are mostly close-ups: a few bundles of thin
insulated wires crossing the whole frame, focused, in front of a board, a desk
or an out-of-focus room. These images are composed directly in the image plane:

1. **Background**: a crop of a background photo
   (:mod:`cablekit.sim.masks.backgrounds`) or a procedural texture, resized to
   the image, and out of focus with probability ``background_blur_probability``.
2. **Bundles**: each follows a smooth random curve that enters and leaves the
   image (a cubic Bézier between two border points); its wires run beside it at
   ``spacing`` wire widths, each with its own small wander.
3. **Wires** are lit round tubes: across the wire, at normalised offset
   ``u in [-1, 1]`` from its centre line, the colour is
   ``c (a + d sqrt(1 - u^2)) + s exp(-((u - u_s) / 0.25)^2)``
   (ambient ``a``, diffuse ``d``, a specular stripe of strength ``s`` at ``u_s``); some are bicolour
   (a second colour along one half, as earth wires are), wires drawn later lie on top.
4. **Shadows**: the bundles' mask, offset, blurred and darkening the background.
5. The photo effects of :mod:`cablekit.sim.masks.photo` (without the depth of field,
   which step 1 already gives).

The instance image numbers the wires (1 ... n), the mask is every wire pixel.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cablekit.sim.masks.backgrounds import photo_texture
from cablekit.sim.masks.photo import PhotoConfig, photo_effects
from cablekit.sim.masks.textures import random_texture

#: Insulation colours (RGB 0-255) that wires are drawn in most often; the rest are random.
WIRE_COLOURS = np.array(
    [
        [200, 30, 30],  # red
        [30, 80, 190],  # blue
        [25, 25, 25],  # black
        [235, 235, 230],  # white
        [130, 130, 130],  # grey
        [230, 200, 30],  # yellow
        [40, 140, 60],  # green
        [110, 70, 40],  # brown
        [230, 120, 30],  # orange
        [120, 180, 230],  # light blue
        [150, 60, 160],  # violet
    ],
    dtype=np.float32,
)


@dataclass(frozen=True)
class CompositeConfig:
    """Ranges of the composed harness photos (widths in px at 512 px image width)."""

    bundles: tuple[int, int] = (1, 4)
    wires_per_bundle: tuple[int, int] = (1, 10)
    wire_width: tuple[float, float] = (2.0, 16.0)
    spacing: tuple[float, float] = (1.0, 1.8)
    wander_px: float = 6.0
    palette_probability: float = 0.8
    bicolour_probability: float = 0.15
    background_blur_probability: float = 0.5
    background_blur_sigma: tuple[float, float] = (1.0, 10.0)
    shadow_probability: float = 0.5


def border_point(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A random point on the image border, ``(2,)`` px."""
    side = int(rng.integers(4))
    t = rng.uniform(0, 1)
    return np.array(
        [
            (t * width, 0.0),
            (t * width, height - 1.0),
            (0.0, t * height),
            (width - 1.0, t * height),
        ][side]
    )


def bezier(points: np.ndarray, n: int) -> np.ndarray:
    """``n`` points of the cubic Bézier curve with control points ``points`` ``(4, 2)``."""
    t = np.linspace(0, 1, n)[:, None]
    b = np.hstack([(1 - t) ** 3, 3 * (1 - t) ** 2 * t, 3 * (1 - t) * t**2, t**3])
    return b @ points


def bundle_axis(rng: np.random.Generator, width: int, height: int) -> np.ndarray:
    """A bundle's centre curve, ``(n, 2)`` px: a gentle sweep from border to border."""
    a, d = border_point(rng, width, height), border_point(rng, width, height)
    while np.hypot(*(a - d)) < 0.5 * min(width, height):
        d = border_point(rng, width, height)
    chord = d - a
    normal = np.array([-chord[1], chord[0]])
    bends = rng.uniform(-0.35, 0.35, 2)
    inner = [a + chord * t + normal * b for t, b in zip((1 / 3, 2 / 3), bends, strict=True)]
    return bezier(np.vstack([a, *inner, d]), 200)


def offset_curve(axis: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``axis`` ``(n, 2)`` moved along its normals by ``offset`` ``(n,)`` px."""
    tangent = np.gradient(axis, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)
    return axis + normal * offset[:, None]


def wander(rng: np.random.Generator, n: int, amplitude: float) -> np.ndarray:
    """A smooth random offset along a curve of ``n`` points, ``(n,)`` px within ``amplitude``."""
    knots = rng.uniform(-amplitude, amplitude, 5)
    return np.interp(np.linspace(0, 4, n), np.arange(5), knots)


def wire_colour(rng: np.random.Generator, config: CompositeConfig) -> np.ndarray:
    """An insulation colour, ``(3,)`` float RGB 0-255."""
    if rng.random() < config.palette_probability:
        base = WIRE_COLOURS[int(rng.integers(len(WIRE_COLOURS)))]
        return np.clip(base * rng.uniform(0.8, 1.15) + rng.normal(0, 8, 3), 0, 255)
    return rng.uniform(0, 255, 3).astype(np.float32)


def draw_wire(
    canvas: np.ndarray,
    instances: np.ndarray,
    label: int,
    line: np.ndarray,
    width: float,
    colours: tuple[np.ndarray, np.ndarray | None],
    light: tuple[float, float, float, float],
) -> None:
    """Draw one lit tube along ``line`` ``(n, 2)`` px into ``canvas`` ``(H, W, 3)`` float and
    ``instances`` ``(H, W)`` uint8 (in place), on top of what is there."""
    h, w = instances.shape
    radius = width / 2.0
    centre = np.full((h, w), 255, np.uint8)
    pts = np.round(line * 16).astype(np.int32)[None]
    cv2.polylines(centre, pts, False, 0, 1, cv2.LINE_8, shift=4)
    dist = cv2.distanceTransform(centre, cv2.DIST_L2, cv2.DIST_MASK_5)
    inside = dist <= radius
    if not inside.any():
        return
    side = np.zeros((h, w), np.uint8)
    shifted = offset_curve(line, np.full(len(line), radius))
    cv2.polylines(side, np.round(shifted * 16).astype(np.int32)[None], False, 1, 1, shift=4)
    side_dist = cv2.distanceTransform(1 - side, cv2.DIST_L2, cv2.DIST_MASK_5)
    u = np.clip(dist / max(radius, 0.5), 0, 1) * np.where(side_dist < radius, 1.0, -1.0)
    ambient, diffuse, specular_at, shine = light
    shade = ambient + diffuse * np.sqrt(np.clip(1 - u**2, 0, 1))
    spec = shine * np.exp(-(((u - specular_at) / 0.3) ** 2))
    first, second = colours
    colour = np.broadcast_to(first, (h, w, 3)).astype(np.float32)
    if second is not None:
        colour = np.where((u > 0)[..., None], second, colour)
    lit = colour * shade[..., None] + spec[..., None]
    canvas[inside] = lit[inside]
    instances[inside] = label


def background(
    rng: np.random.Generator,
    width: int,
    height: int,
    photos: list[Path] | None,
    config: CompositeConfig,
) -> np.ndarray:
    """The background, ``(height, width, 3)`` float32 RGB 0-255: a photo crop (when ``photos``
    are given, half of the time) or a procedural texture, maybe out of focus."""
    side = 512
    if photos and rng.random() < 0.5:
        tex = photo_texture(rng, photos, side)
    else:
        tex = random_texture(rng, side)
    image = cv2.resize(tex, (width, height), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    if rng.random() < config.background_blur_probability:
        sigma = rng.uniform(*config.background_blur_sigma) * width / 512
        image = cv2.GaussianBlur(image, (0, 0), sigma)
    return image


def cast_shadow(rng: np.random.Generator, image: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Darken ``image`` under the mask moved a few px and blurred (a soft shadow)."""
    h, w = mask.shape
    shift = rng.uniform(-0.03, 0.03, 2) * w
    moved = cv2.warpAffine(
        mask.astype(np.float32), np.float32([[1, 0, shift[0]], [0, 1, shift[1]]]), (w, h)
    )
    soft = cv2.GaussianBlur(moved, (0, 0), rng.uniform(1.0, 6.0) * w / 512)
    return image * (1 - rng.uniform(0.3, 0.7) * soft)[..., None]


def compose_harness(
    rng: np.random.Generator,
    width: int,
    height: int,
    photos: list[Path] | None = None,
    config: CompositeConfig | None = None,
    photo: PhotoConfig | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """One composed harness photo.

    Returns
    -------
    rgb : (height, width, 3) uint8
    instances : (height, width) uint8
        0 = background, ``k`` = wire ``k`` (visible pixels).
    """
    cfg = config or CompositeConfig()
    scale = width / 512.0
    canvas = background(rng, width, height, photos, cfg)
    instances = np.zeros((height, width), np.uint8)
    bundles = []
    for _ in range(int(rng.integers(cfg.bundles[0], cfg.bundles[1] + 1))):
        axis = bundle_axis(rng, width, height)
        wire_w = rng.uniform(*cfg.wire_width) * scale
        count = int(rng.integers(cfg.wires_per_bundle[0], cfg.wires_per_bundle[1] + 1))
        pitch = wire_w * rng.uniform(*cfg.spacing)
        offsets = (np.arange(count) - (count - 1) / 2) * pitch
        bundles.append((axis, wire_w, offsets))
    lines = [
        (offset_curve(axis, off + wander(rng, len(axis), cfg.wander_px * scale)), w)
        for axis, w, offs in bundles
        for off in offs
    ]
    if rng.random() < cfg.shadow_probability:
        shadow = np.zeros((height, width), np.uint8)
        for line, w in lines:
            cv2.polylines(
                shadow,
                np.round(line * 16).astype(np.int32)[None],
                False,
                1,
                max(round(w), 1),
                shift=4,
            )
        canvas = cast_shadow(rng, canvas, shadow > 0)
    light = (
        rng.uniform(0.4, 0.7),
        rng.uniform(0.3, 0.6),
        rng.uniform(-0.6, 0.6),
        rng.uniform(0.0, 70.0),
    )
    order = rng.permutation(len(lines))
    for label, k in enumerate(order[:255], start=1):
        line, w = lines[k]
        width_k = w * rng.uniform(0.85, 1.15)
        second = wire_colour(rng, cfg) if rng.random() < cfg.bicolour_probability else None
        draw_wire(canvas, instances, label, line, width_k, (wire_colour(rng, cfg), second), light)
    rgb = np.clip(canvas, 0, 255).astype(np.uint8)
    effects = photo or PhotoConfig()
    return photo_effects(rgb, rng, effects), instances
