"""Contact sheet of a mask dataset: photos above their masks, in a grid."""

from __future__ import annotations

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.sim.masks.dataset import MaskDataset


def sheet_grid(count: int, columns: int) -> tuple[int, int]:
    """``(rows, columns)`` of a sheet of ``count`` images, at most ``columns`` wide.

    As few rows as ``columns`` allows, then as few columns as fill those rows, so the
    cells left empty are fewer than the rows: 4 images in at most 8 columns are
    1 x 4, 9 are 2 x 5, 32 are 4 x 8.
    """
    if count < 1 or columns < 1:
        raise InputError(f"contact sheet: expected count, columns >= 1, got {count}, {columns}")
    rows = -(-count // min(columns, count))
    return rows, -(-count // rows)


def contact_sheet(
    dataset: MaskDataset, count: int = 32, columns: int = 8, tile: int = 192
) -> np.ndarray:
    """Tile the first ``count`` images of ``dataset``, each over its mask outline.

    The grid follows the number of images (:func:`sheet_grid`): a few images fill
    one row instead of leaving most of a wide sheet black.

    Returns
    -------
    (rows * 2 * t, cols * tile_w, 3) uint8 RGB array
        Per image a photo tile and, below it, the photo with the mask in red;
        ``rows, cols = sheet_grid(min(count, dataset.count), columns)``.
    """
    if count < 1 or columns < 1:
        raise InputError(f"contact sheet: expected count, columns >= 1, got {count}, {columns}")
    count = min(count, dataset.count)
    if count < 1:
        raise InputError("contact sheet: the dataset has no images")
    rows, columns = sheet_grid(count, columns)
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
    tiles += [blank] * (rows * columns - count)
    return np.concatenate(
        [np.concatenate(tiles[r * columns : (r + 1) * columns], axis=1) for r in range(rows)],
        axis=0,
    )
