"""Random mask scenes: camera, lights and cables of one image, around the scenery.

:func:`random_layout` draws everything a photo of cables varies from a
``numpy.random.Generator`` (see :class:`LayoutConfig` for the ranges) and
returns a :class:`MaskLayout`: plain primitives the renderer writes into a
MuJoCo scene. Cable capsules carry their instance label (``k + 1``); all else
(the table, walls, clutter and large objects of :mod:`~cablekit.sim.masks.scenery`)
is label 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from cablekit.camera import Camera
from cablekit.sim.masks import curves
from cablekit.sim.masks.primitives import Primitive, capsule_chain_primitives, log_uniform
from cablekit.sim.masks.scenery import clutter, foreground_objects, room


@dataclass
class Light:
    """A directional or spot light (MuJoCo's light model), colours RGB in [0, 1]."""

    position: np.ndarray
    direction: np.ndarray
    diffuse: np.ndarray
    ambient: np.ndarray
    specular: np.ndarray
    directional: bool = False
    shadow: bool = False
    cutoff_deg: float = 70.0
    exponent: float = 2.0
    softness: float = 0.02


@dataclass
class MaskLayout:
    """Everything one image shows; ``textures`` is a list of ``(key, image)`` slots."""

    camera: Camera
    primitives: list[Primitive]
    lights: list[Light]
    textures: list[tuple[object, np.ndarray]]
    shadows: bool = True
    cable_count: int = 0


@dataclass(frozen=True)
class LayoutConfig:
    """Ranges of the randomisation (metres, degrees).

    The cable ranges follow issue 11: 1-12 cables of radius 1-8 mm, lying,
    hanging, dangling and in harness bundles, with crossings and ends running
    off the image.
    """

    cable_count: tuple[int, int] = (1, 12)
    radius_m: tuple[float, float] = (0.001, 0.008)
    distance_m: tuple[float, float] = (0.2, 1.6)
    elevation_deg: tuple[float, float] = (15.0, 90.0)
    fov_deg: tuple[float, float] = (35.0, 85.0)
    max_roll_deg: float = 25.0
    clutter_count: tuple[int, int] = (0, 30)
    wall_probability: float = 0.6
    shadow_probability: float = 0.85
    max_capsules_per_cable: int = 260
    #: capsule chains are simplified until they deviate from the drawn centre line by at most
    #: this many pixels (at each point's depth); 0 keeps every point (slower: the renderer's
    #: cost grows with the number of capsules)
    chain_tolerance_px: float = 0.5
    #: solid-colour cables as one tube mesh each (the renderer's cost is per drawn geom)
    tubes: bool = True
    #: relative frequency of lying, hanging, dangling cables and harness bundles
    shape_weights: tuple[float, float, float, float] = (0.5, 0.2, 0.12, 0.18)
    #: share of a key-lit surface's brightness that is ambient light, so remains in the key
    #: light's shadow: the light a room scatters back, which MuJoCo does not model. Fill lights
    #: add to it; the darkest shadow of an image keeps 0.35 / 0.6 / 0.8 of the lit brightness
    #: (10th / 50th / 90th percentile, seed 3001), where a near-black shadow looked like a dark
    #: cable before (0 / 0.16 / 0.54)
    shadow_level: tuple[float, float] = (0.1, 0.5)
    #: how many large smooth objects stand between the camera and the table
    #: (:func:`foreground_objects`); (0, 0) draws none
    foreground_count: tuple[int, int] = (0, 2)


def look_at(eye: np.ndarray, target: np.ndarray, roll: float) -> np.ndarray:
    """Camera-to-world pose at ``eye`` looking at ``target`` (+z forward, y down), rolled."""
    z = target - eye
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.99 else np.array([0.0, 1.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = np.cos(roll), np.sin(roll)
    x, y = c * x + s * y, -s * x + c * y
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


# --- the parts of a layout ---------------------------------------------------------------
def random_camera(
    config: LayoutConfig, rng: np.random.Generator, width: int, height: int
) -> tuple[Camera, np.ndarray, float]:
    """A camera looking at the table; returns ``(camera, target, visible half-extent m)``."""
    distance = log_uniform(rng, *config.distance_m)
    elevation = np.radians(rng.uniform(*config.elevation_deg))
    azimuth = rng.uniform(0, 2 * np.pi)
    target = np.r_[rng.uniform(-0.05, 0.05, 2), 0.0]
    if rng.random() < 0.3:
        target[2] = rng.uniform(0.0, 0.4) * distance
    eye = (
        target
        + distance
        * np.r_[
            np.cos(elevation) * np.cos(azimuth),
            np.cos(elevation) * np.sin(azimuth),
            np.sin(elevation),
        ]
    )
    roll = np.radians(rng.uniform(-config.max_roll_deg, config.max_roll_deg))
    fov = np.radians(rng.uniform(*config.fov_deg))
    f = 0.5 * width / np.tan(0.5 * fov)
    cx = (width - 1) / 2 + rng.normal(0, 0.02 * width)
    cy = (height - 1) / 2 + rng.normal(0, 0.02 * height)
    camera = Camera.from_intrinsics(f, f * rng.uniform(0.98, 1.02), cx, cy, width, height)
    extent = distance * np.tan(0.5 * fov) * 1.2
    return camera.with_pose(look_at(eye, target, roll)), target, float(extent)


def ambient_for_shadow(level: float, diffuse: float) -> tuple[float, float]:
    """Ambient light and a diffuse scale giving shadows ``level`` times as bright as lit
    surfaces, at the lit brightness of the unscaled lights plus 0.375 (the mean ambient light
    before it was drawn this way, so the exposure stays as it was).

    Lit brightness ``B = 0.375 + 0.8 * diffuse`` (incidence cosine 0.8); returns
    ``(level * B, (1 - level) * B / (0.8 * diffuse))``.
    """
    lit = 0.375 + 0.8 * diffuse
    return level * lit, (1.0 - level) * lit / (0.8 * diffuse)


def random_lights(
    rng: np.random.Generator,
    target: np.ndarray,
    eye: np.ndarray,
    shadows: bool,
    shadow_level: tuple[float, float] = (0.1, 0.5),
) -> list[Light]:
    """An ambient light, then 1-4 lights on the camera's side of any wall: a key light
    casting shadows, fill lights.

    Hard (small bulb) or soft light, a colour cast shared by all. The ambient light keeps
    the key light's shadows at least ``shadow_level`` (drawn uniformly) as bright as lit
    surfaces (:func:`ambient_for_shadow`).
    """
    count = int(rng.integers(1, 5))
    cast = np.clip(1.0 + rng.normal(0, 0.12, 3), 0.6, 1.3)
    total = rng.uniform(0.9, 1.8)
    shares = np.sort(rng.dirichlet(np.ones(count) * 1.5))[::-1]
    ambient, scale = ambient_for_shadow(rng.uniform(*shadow_level), total)
    total *= scale
    span = max(float(np.linalg.norm(eye - target)), 0.2)
    lights = []
    for k in range(count):
        position = target + rng.uniform(-0.3, 1.0) * (eye - target)
        position = position + np.r_[rng.normal(0, 0.8 * span, 2), rng.uniform(0.5, 2.0) * span]
        position[2] = max(position[2], target[2] + 0.3 * span)
        aim = target + np.r_[rng.normal(0, 0.3 * span, 2), 0.0]
        tint = cast * np.clip(1.0 + rng.normal(0, 0.05, 3), 0.8, 1.2)
        lights.append(
            Light(
                position=position,
                direction=aim - position,
                diffuse=tint * total * shares[k],
                ambient=np.zeros(3),
                specular=tint * rng.uniform(0.1, 0.6),
                directional=bool(rng.random() < 0.4),
                shadow=bool(shadows and k == 0),
                cutoff_deg=float(rng.uniform(40, 90)),
                exponent=float(rng.uniform(0, 6)),
                softness=float(log_uniform(rng, 0.005, 0.3)),
            )
        )
    return [ambient_light(cast * ambient, target, eye), *lights]


def ambient_light(ambient: np.ndarray, target: np.ndarray, eye: np.ndarray) -> Light:
    """A light giving only ambient light, which casts no shadow.

    MuJoCo's shadow removes all of the shadowing light, its ambient part too, so ambient
    light on the key light would leave its shadows lit by the fill lights only (black in a
    one-light scene).
    """
    return Light(
        position=np.asarray(eye, float),
        direction=np.asarray(target, float) - eye,
        diffuse=np.zeros(3),
        ambient=np.asarray(ambient, float),
        specular=np.zeros(3),
        directional=True,
    )


def cable_colours(rng: np.random.Generator, count: int) -> np.ndarray:
    """Per-capsule RGB colours of one cable: solid black/white/grey/colour, or striped."""
    family = rng.choice(["black", "white", "grey", "colour", "colour", "dark"])
    if family == "black":
        base = np.full(3, rng.uniform(0.01, 0.08))
    elif family == "white":
        base = np.full(3, rng.uniform(0.75, 0.97)) * (1 + rng.normal(0, 0.02, 3))
    elif family == "grey":
        base = np.full(3, rng.uniform(0.2, 0.65))
    else:
        hsv = np.uint8([[[rng.integers(0, 180), rng.integers(120, 256), rng.integers(60, 256)]]])
        base = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)[0, 0] / 255.0
        if family == "dark":
            base = base * 0.35
    colours = np.tile(np.clip(base, 0, 1), (count, 1))
    if rng.random() < 0.2:
        other = np.clip(rng.uniform(0, 1, 3), 0, 1)
        period = int(rng.integers(2, 9))
        on = (np.arange(count) // max(period // 2, 1)) % 2 == 1
        colours[on] = other
    return colours


def pixel_tolerance(points: np.ndarray, camera: Camera, pixels: float) -> np.ndarray:
    """``(N,)`` metres that ``pixels`` px span at each point's depth (points behind the camera:
    the value at 1 cm)."""
    camera_T_world = camera.camera_T_world
    depth = points @ camera_T_world[2, :3] + camera_T_world[2, 3]
    focal = float(max(camera.K[0, 0], camera.K[1, 1]))
    return pixels * np.maximum(depth, 0.01) / focal


def cable_primitives(
    rng: np.random.Generator,
    points: np.ndarray,
    radius: float,
    label: int,
    tolerance: np.ndarray | None = None,
    tubes: bool = False,
) -> list[Primitive]:
    """The capsule chain of one cable with its colours and material.

    With ``tolerance`` (``(N,)`` metres per point) the chain is simplified
    (:func:`~cablekit.sim.masks.curves.simplify_chain`) without merging across a
    colour change; the colours are drawn per segment of the full chain either way.
    With ``tubes``, a solid-colour cable is one ``"tube"`` primitive along the
    (simplified) points instead (striped cables stay capsule chains).
    """
    colours = cable_colours(rng, len(points) - 1)
    if tolerance is not None:
        changes = np.flatnonzero(np.any(colours[1:] != colours[:-1], axis=1)) + 1
        kept = curves.simplify_chain(points, tolerance, changes)
        points, colours = points[kept], colours[kept[:-1]]
    rgba = np.hstack([colours, np.ones((len(colours), 1))])
    specular = float(rng.choice([rng.uniform(0.0, 0.15), rng.uniform(0.3, 1.0)]))
    shininess = float(rng.uniform(0.05, 0.9))
    if tubes and not np.any(rgba != rgba[0]):
        return [
            Primitive(
                kind="tube",
                size=np.array([radius, 0.0, 0.0]),
                position=np.zeros(3),
                rotation=np.eye(3),
                rgba=rgba[0],
                specular=specular,
                shininess=shininess,
                label=label,
                path=np.asarray(points, float),
            )
        ]
    return capsule_chain_primitives(points, radius, rgba, specular, shininess, label)


def random_cables(
    rng: np.random.Generator, config: LayoutConfig, center: np.ndarray, extent: float
) -> tuple[list[np.ndarray], list[float]]:
    """Centre lines and radii of 1-12 cables (bundles count their members)."""
    target = int(rng.integers(config.cable_count[0], config.cable_count[1] + 1))
    if rng.random() < 0.4:
        target = int(rng.integers(config.cable_count[0], min(4, config.cable_count[1]) + 1))
    lines: list[np.ndarray] = []
    radii: list[float] = []
    shapes = (curves.lying_cable, curves.hanging_cable, curves.dangling_cable, "bundle")
    weights = np.asarray(config.shape_weights) / np.sum(config.shape_weights)
    while len(lines) < target:
        radius = log_uniform(rng, *config.radius_m)
        step = max(extent * 2.5 / config.max_capsules_per_cable, 2.0 * radius, 0.0015)
        shape = shapes[int(rng.choice(len(shapes), p=weights))]
        if shape == "bundle":
            n = int(min(rng.integers(2, 9), target - len(lines)))
            if n < 2:
                continue
            radius = min(radius, 0.004)
            maker = curves.lying_cable if rng.random() < 0.6 else curves.hanging_cable
            path = maker(rng, center, extent, radius, step)
            members = curves.bundle(path, rng, n, radius)
            lines.extend(members)
            radii.extend([radius * rng.uniform(0.7, 1.0) for _ in members])
        else:
            lines.append(shape(rng, center, extent, radius, step))
            radii.append(radius)
    return curves.lift_crossings(lines, radii), radii


@dataclass
class TextureBank:
    """Texture slots ``(key, image)`` shared by a chunk of images."""

    slots: list[tuple[object, np.ndarray]] = field(default_factory=list)


def random_layout(
    rng: np.random.Generator,
    config: LayoutConfig,
    width: int,
    height: int,
    textures: TextureBank,
) -> MaskLayout:
    """One random scene at ``width x height`` px using the texture slots of ``textures``."""
    camera, target, extent = random_camera(config, rng, width, height)
    shadows = bool(rng.random() < config.shadow_probability)
    slots = len(textures.slots)
    primitives = room(rng, config, slots, extent, camera) + clutter(
        rng, config, slots, target, extent
    )
    primitives += foreground_objects(rng, config, camera, target, extent)
    lines, radii = random_cables(rng, config, target, extent)
    px = config.chain_tolerance_px
    for k, (points, radius) in enumerate(zip(lines, radii, strict=True)):
        tolerance = pixel_tolerance(points, camera, px) if px > 0 else None
        primitives += cable_primitives(rng, points, radius, k + 1, tolerance, config.tubes)
    return MaskLayout(
        camera=camera,
        primitives=primitives,
        lights=random_lights(
            rng, target, camera.world_T_camera[:3, 3], shadows, config.shadow_level
        ),
        textures=textures.slots,
        shadows=shadows,
        cable_count=len(lines),
    )
