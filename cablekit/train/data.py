"""Training batches from mask datasets: held-out split, random crops, augmentation.

Every image of the datasets is held in memory as uint8. A batch is drawn
from a ``numpy.random.Generator``: image choice, scale (zoom in and out),
crop position, flips and 90-degree turns, and colour jitter (brightness,
contrast, saturation, channel order, grey), so a seed gives the same batches.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.sim.masks import MaskDataset
from cablekit.train.config import AugmentConfig


@dataclass
class ImageSet:
    """Images ``(N, H, W, 3)`` uint8 RGB and masks ``(N, H, W)`` bool (one size per set)."""

    images: np.ndarray
    masks: np.ndarray

    def __len__(self) -> int:
        return len(self.images)


def load_split(
    datasets: list[MaskDataset], holdout: float, progress=None
) -> tuple[list[ImageSet], list[ImageSet]]:
    """Load every dataset; the last ``holdout`` fraction of each is held out.

    Returns ``(train, held_out)``, one :class:`ImageSet` per dataset.
    """
    if not 0.0 <= holdout < 1.0:
        raise InputError(f"--holdout: expected a fraction in [0, 1), got {holdout}")
    train, held = [], []
    for ds in datasets:
        n_held = round(ds.count * holdout)
        n_train = ds.count - n_held
        if n_train < 1:
            raise InputError(f"{ds.root}: {ds.count} images leave none for training")
        images = np.empty((ds.count, ds.height, ds.width, 3), np.uint8)
        masks = np.empty((ds.count, ds.height, ds.width), bool)
        for i in range(ds.count):
            rgb, mask = ds.load(i)
            if rgb.shape[:2] != (ds.height, ds.width) or mask.shape != rgb.shape[:2]:
                raise InputError(f"{ds.image_path(i)}: expected {ds.width}x{ds.height}")
            images[i], masks[i] = rgb, mask
            if progress is not None:
                progress(1)
        train.append(ImageSet(images[:n_train], masks[:n_train]))
        held.append(ImageSet(images[n_train:], masks[n_train:]))
    return train, held


def random_crop(
    rgb: np.ndarray, mask: np.ndarray, rng: np.random.Generator, config: AugmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """A ``crop x crop`` window at a random zoom (image: bilinear, mask: area then > 0.5)."""
    h, w = mask.shape
    c = config.crop
    scale = float(np.exp(rng.uniform(np.log(config.scale[0]), np.log(config.scale[1]))))
    side = min(round(c / scale), h, w)
    if rng.random() < config.cable_centred_probability and mask.any():
        cy, cx = np.unravel_index(int(rng.choice(np.flatnonzero(mask))), mask.shape)
        y = int(np.clip(cy - side // 2 + rng.integers(-side // 4, side // 4 + 1), 0, h - side))
        x = int(np.clip(cx - side // 2 + rng.integers(-side // 4, side // 4 + 1), 0, w - side))
    else:
        y = int(rng.integers(0, h - side + 1))
        x = int(rng.integers(0, w - side + 1))
    rgb = rgb[y : y + side, x : x + side]
    mask = mask[y : y + side, x : x + side]
    if side != c:
        rgb = cv2.resize(rgb, (c, c), interpolation=cv2.INTER_LINEAR)
        soft = cv2.resize(mask.astype(np.float32), (c, c), interpolation=cv2.INTER_LINEAR)
        mask = soft > 0.5
    k = int(rng.integers(4))
    rgb, mask = np.rot90(rgb, k), np.rot90(mask, k)
    if rng.random() < 0.5:
        rgb, mask = rgb[:, ::-1], mask[:, ::-1]
    return rgb, mask


def colour_jitter(rgb: np.ndarray, rng: np.random.Generator, config: AugmentConfig) -> np.ndarray:
    """Saturation, contrast, brightness, channel order and grey, on ``(H, W, 3)`` float [0, 1].

    In this order: ``g + s (x - g)`` with ``g`` the pixel's channel mean, ``m + c (x - m)``
    with ``m`` the image mean, ``b x``, a channel permutation, the channel mean. Each step is
    linear in the colour, so they are applied as one 3 x 3 matrix and one offset.
    """
    s = 1 + rng.uniform(-config.saturation, config.saturation)
    c = 1 + rng.uniform(-config.contrast, config.contrast)
    b = 1 + rng.uniform(-config.brightness, config.brightness)
    mixing = b * c * (s * np.eye(3) + (1 - s) / 3)
    if rng.random() < config.channel_shuffle_probability:
        mixing = mixing[rng.permutation(3)]
    if rng.random() < config.grey_probability:
        mixing = np.repeat(mixing.mean(axis=0, keepdims=True), 3, axis=0)
    offset = b * (1 - c) * float(rgb.mean())
    out = rgb.reshape(-1, 3) @ mixing.T.astype(np.float32) + np.float32(offset)
    return np.clip(out, 0.0, 1.0, out=out).reshape(rgb.shape)


def sample_batch(
    sets: list[ImageSet], batch: int, rng: np.random.Generator, config: AugmentConfig
) -> tuple[np.ndarray, np.ndarray]:
    """``(B, 3, C, C)`` float32 images in [0, 1] and ``(B, 1, C, C)`` float32 masks."""
    sizes = np.array([len(s) for s in sets], float)
    images = np.empty((batch, 3, config.crop, config.crop), np.float32)
    masks = np.empty((batch, 1, config.crop, config.crop), np.float32)
    for b in range(batch):
        s = sets[int(rng.choice(len(sets), p=sizes / sizes.sum()))]
        i = int(rng.integers(len(s)))
        rgb, mask = random_crop(s.images[i], s.masks[i], rng, config)
        rgb = colour_jitter(rgb.astype(np.float32) / 255.0, rng, config)
        images[b] = rgb.transpose(2, 0, 1)
        masks[b, 0] = mask
    return images, masks
