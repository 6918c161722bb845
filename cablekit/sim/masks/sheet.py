"""Contact sheet of a mask dataset: photos above their masks, in a grid."""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.sim.masks.dataset import MaskDataset


def contact_sheet(
    dataset: MaskDataset, count: int = 32, columns: int = 8, tile: int = 192
) -> np.ndarray:
    """Tile the first ``count`` images of ``dataset``, each over its mask outline.

    Returns
    -------
    (rows * 2 * t, columns * tile, 3) uint8 RGB array
        Per image a photo tile and, below it, the photo with the mask in red.
    """
    if count < 1 or columns < 1:
        raise InputError(f"contact sheet: expected count, columns >= 1, got {count}, {columns}")
    count = min(count, dataset.count)
    scale = tile / max(dataset.width, dataset.height)
    size = (max(int(dataset.width * scale), 1), max(int(dataset.height * scale), 1))
    tiles = []
    for i in range(count):
        rgb, mask = dataset.load(i)
        overlay = rgb.copy()
        overlay[mask] = (0.4 * overlay[mask] + 0.6 * np.array([255, 0, 0])).astype(np.uint8)
        pair = [cv2.resize(im, size, interpolation=cv2.INTER_AREA) for im in (rgb, overlay)]
        tiles.append(np.concatenate(pair, axis=0))
    blank = np.zeros_like(tiles[0])
    rows = []
    for r in range(0, count, columns):
        row = tiles[r : r + columns]
        row += [blank] * (columns - len(row))
        rows.append(np.concatenate(row, axis=1))
    return np.concatenate(rows, axis=0)
