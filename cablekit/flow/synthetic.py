"""Synthetic cable scenes with known optical flow, for tests and benchmarks.

A textured task-board background carries a few thick, smooth, tube-shaded
cables. The second image is the first one warped by a known smooth
displacement, either the whole picture or only the cable layer over a static
background (cables moving on a board, as in the MCor setting). The exact flow
in the target frame is returned with the pair.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.flow.base import warp_by_flow


@dataclass(frozen=True)
class CableSceneConfig:
    """Parameters of a synthetic cable scene.

    Parameters
    ----------
    size : (width, height)
        Image size, pixels.
    cables : int
        Number of cables.
    thickness : int
        Cable width, pixels (~14 px: a hose seen at the CMCor distance).
    max_displacement : float
        Largest displacement of the smooth motion field, pixels.
    cables_only : bool
        Move only the cables over a static background (True) or warp the
        whole image (False).
    """

    size: tuple[int, int] = (640, 480)
    cables: int = 4
    thickness: int = 14
    max_displacement: float = 7.0
    cables_only: bool = False

    def __post_init__(self) -> None:
        if self.size[0] < 16 or self.size[1] < 16:
            raise InputError(f"size: expected at least 16x16 pixels, got {self.size}")
        if self.thickness < 1 or self.cables < 0 or self.max_displacement < 0:
            raise InputError(
                "scene: expected thickness >= 1, cables >= 0, max_displacement >= 0, "
                f"got {self.thickness}, {self.cables}, {self.max_displacement}"
            )


@dataclass(frozen=True)
class FlowPair:
    """A target/image pair with its exact flow.

    Attributes
    ----------
    target, image : (H, W, 3) uint8 RGB arrays
    flow : (H, W, 2) float32 array
        True flow in the target frame, ``I_image(p + flow(p)) ~ I_target(p)``.
    cable_mask : (H, W) bool array
        Cable pixels of the target image.
    """

    target: np.ndarray
    image: np.ndarray
    flow: np.ndarray
    cable_mask: np.ndarray


def textured_background(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """A task-board-like texture: band-pass noise at three scales, ``(H, W, 3)`` float32 in [0, 1]."""
    w, h = size
    out = np.full((h, w, 3), 0.5, dtype=np.float32)
    for sigma, amplitude in ((1.5, 0.25), (6.0, 0.35), (24.0, 0.5)):
        noise = rng.standard_normal((h, w, 3)).astype(np.float32)
        smooth = cv2.GaussianBlur(noise, (0, 0), sigma)
        smooth /= max(float(smooth.std()), 1e-6)
        out += amplitude * 0.25 * smooth
    return np.clip(out, 0.0, 1.0)


def random_cable_path(
    rng: np.random.Generator, size: tuple[int, int], points: int = 60
) -> np.ndarray:
    """A smooth curve across the image: a cubic Bezier through random controls, ``(points, 2)`` (u, v)."""
    w, h = size
    controls = rng.uniform([-0.1 * w, -0.1 * h], [1.1 * w, 1.1 * h], size=(4, 2))
    t = np.linspace(0.0, 1.0, points)[:, None]
    basis = [(1 - t) ** 3, 3 * (1 - t) ** 2 * t, 3 * (1 - t) * t**2, t**3]
    return sum(b * c for b, c in zip(basis, controls, strict=True))


def draw_cables(
    rng: np.random.Generator, config: CableSceneConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Tube-shaded cables on a transparent layer.

    Returns
    -------
    colour : (H, W, 3) float32 in [0, 1]
        Premultiplied by ``alpha``.
    alpha : (H, W) float32 in [0, 1], 1 on cables (anti-aliased edges)
    """
    w, h = config.size
    colour = np.zeros((h, w, 3), dtype=np.float32)
    alpha = np.zeros((h, w), dtype=np.float32)
    for _ in range(config.cables):
        path = random_cable_path(rng, config.size)
        mask = np.zeros((h, w), dtype=np.uint8)
        cv2.polylines(mask, [np.round(path * 16).astype(np.int32)], False, 255,
                      config.thickness, cv2.LINE_AA, shift=4)  # fmt: skip
        cover = mask.astype(np.float32) / 255.0
        inside = cv2.distanceTransform((mask > 127).astype(np.uint8), cv2.DIST_L2, 5)
        shade = 0.55 + 0.45 * np.sqrt(np.clip(inside / (0.5 * config.thickness), 0.0, 1.0))
        base = rng.uniform(0.15, 0.95, size=3).astype(np.float32)
        layer = shade[..., None] * base
        colour = colour * (1 - cover[..., None]) + layer * cover[..., None]
        alpha = alpha * (1 - cover) + cover
    return colour, alpha


def smooth_displacement(
    rng: np.random.Generator, size: tuple[int, int], max_magnitude: float
) -> np.ndarray:
    """A smooth random displacement field, ``(H, W, 2)`` float32, largest magnitude ``max_magnitude`` px."""
    w, h = size
    coarse = rng.uniform(-1.0, 1.0, size=(4, 4, 2)).astype(np.float32)
    field = cv2.resize(coarse, (w, h), interpolation=cv2.INTER_CUBIC)
    peak = float(np.linalg.norm(field, axis=2).max())
    return field * (max_magnitude / peak) if peak > 0 else field


def inverse_displacement(displacement: np.ndarray, iterations: int = 8) -> np.ndarray:
    """Flow ``F`` with ``p + F(p) + D(p + F(p)) = p`` (fixed-point iteration), ``(H, W, 2)``.

    If an image is made by sampling ``I(q + D(q))``, the target-frame flow of
    a pixel ``p`` of ``I`` is ``F(p)``; the iteration converges for smooth ``D``.
    """
    flow = -displacement.copy()
    for _ in range(iterations):
        flow = -warp_by_flow(displacement, flow)
    return flow


def to_uint8(image: np.ndarray) -> np.ndarray:
    """Float image in [0, 1] to uint8."""
    return np.clip(np.round(image * 255.0), 0, 255).astype(np.uint8)


def cable_flow_pair(rng: np.random.Generator, config: CableSceneConfig | None = None) -> FlowPair:
    """A synthetic textured cable scene, the same scene moved, and the exact flow.

    Parameters
    ----------
    rng : numpy.random.Generator
    config : CableSceneConfig

    Returns
    -------
    FlowPair
        ``flow`` satisfies ``I_image(p + flow(p)) = I_target(p)`` up to
        interpolation; with ``cables_only`` it is 0 on the static background.
    """
    config = config if config is not None else CableSceneConfig()
    background = textured_background(rng, config.size)
    colour, alpha = draw_cables(rng, config)
    target = background * (1 - alpha[..., None]) + colour
    displacement = smooth_displacement(rng, config.size, config.max_displacement)
    flow = inverse_displacement(displacement)
    if config.cables_only:
        moved_alpha = warp_by_flow(alpha, displacement)
        moved = warp_by_flow(colour, displacement)
        image = background * (1 - moved_alpha[..., None]) + moved
        flow = flow * (alpha >= 0.5)[..., None]
    else:
        image = warp_by_flow(target, displacement)
    return FlowPair(to_uint8(target), to_uint8(image), flow.astype(np.float32), alpha >= 0.5)
