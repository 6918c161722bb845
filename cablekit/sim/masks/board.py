"""Mask training images of the interaction simulator's own scenes (``--scenes board``).

The segmentation prior of issue 12 runs on the target images of task-board
sequences (:mod:`cablekit.sim.scene`): hoses on a task board and ropes on a
frame, in front of the four backgrounds of Table I. The random scenes of
:mod:`cablekit.sim.masks.layout` rarely look like that, and on those target
images the model trained on them alone over-predicts around the cables. This
module renders that domain: a random :class:`SceneConfig` per image (background,
mount, 1-6 cables, entangled or not, camera distance and zoom, shadows), the
cables settled under gravity, then the same photo effects as the random
scenes on a share of the images. Image ``i`` depends only on ``(seed, i)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from cablekit.sim.masks.photo import PhotoConfig, photo_effects
from cablekit.sim.render import RenderSettings
from cablekit.sim.scene import TaskBoardScene, build_scene
from cablekit.sim.scene_layout import PlacementError, SceneConfig
from cablekit.sim.textures import BACKGROUNDS, MOUNTS


@dataclass(frozen=True)
class BoardSceneConfig:
    """Ranges of the random task-board scenes.

    Parameters
    ----------
    cable_count : (int, int)
        Cables per scene, inclusive range (the simulator allows 1-6).
    entangled_probability : float
        Share of scenes with tightly entangled cables.
    frame_probability : float
        Share of ropes on the aluminium frame (else hoses on the task board).
    camera_distance : (float, float)
        Camera to board centre, metres (the datasets use 1.0).
    zoom : (float, float)
        Focal length factor (the datasets use 1.0).
    shadow_probability : float
        Share of images rendered with shadow mapping.
    photo_probability : float
        Share of images given the random photo effects
        (:func:`cablekit.sim.masks.photo.photo_effects`); the rest are plain renders,
        as the simulated datasets' target images are.
    settle_time : float
        Seconds the cables settle before the image is rendered.
    """

    cable_count: tuple[int, int] = (1, 6)
    entangled_probability: float = 0.25
    frame_probability: float = 0.3
    camera_distance: tuple[float, float] = (0.8, 1.3)
    zoom: tuple[float, float] = (0.9, 1.4)
    shadow_probability: float = 0.5
    photo_probability: float = 0.5
    settle_time: float = 2.5


def random_scene_config(
    rng: np.random.Generator, config: BoardSceneConfig, width: int, height: int
) -> SceneConfig:
    """One random :class:`SceneConfig` of the ranges in ``config``."""
    entangled = bool(rng.random() < config.entangled_probability)
    lo, hi = config.cable_count
    return replace(
        SceneConfig(),
        width=width,
        height=height,
        background=BACKGROUNDS[int(rng.integers(len(BACKGROUNDS)))],
        mount=MOUNTS[1] if rng.random() < config.frame_probability else MOUNTS[0],
        cable_count=int(rng.integers(max(lo, 4) if entangled else lo, hi + 1)),
        entangled=entangled,
        camera_distance=float(rng.uniform(*config.camera_distance)),
        zoom=float(rng.uniform(*config.zoom)),
        settle_time=config.settle_time,
    )


def build_random_scene(
    rng: np.random.Generator,
    config: BoardSceneConfig,
    width: int,
    height: int,
    settings: RenderSettings,
    attempts: int = 20,
) -> TaskBoardScene:
    """Build a random scene; a draw whose cables cannot be placed is redrawn from ``rng``."""
    for _ in range(attempts - 1):
        try:
            return build_scene(random_scene_config(rng, config, width, height), rng, settings)
        except PlacementError:
            continue
    return build_scene(random_scene_config(rng, config, width, height), rng, settings)


def render_board_sample(
    rng: np.random.Generator,
    config: BoardSceneConfig,
    photo: PhotoConfig,
    width: int,
    height: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one settled task-board scene.

    Returns
    -------
    rgb : (height, width, 3) uint8
    instances : (height, width) uint8
        0 = no cable, ``k`` = cable ``k - 1`` of the scene (visible pixels only).
    """
    shadows = bool(rng.random() < config.shadow_probability)
    scene = build_random_scene(rng, config, width, height, RenderSettings(shadows=shadows))
    try:
        scene.settle()
        scene.forward()
        images = scene.render(segmentation=True)
    finally:
        scene.close()
    instances = np.where(images.cable_ids >= 0, images.cable_ids + 1, 0).astype(np.uint8)
    rgb = images.rgb
    if rng.random() < config.photo_probability:
        rgb = photo_effects(rgb, rng, photo)
    return np.ascontiguousarray(rgb, dtype=np.uint8), instances
