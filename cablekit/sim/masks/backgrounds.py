"""Photographic textures for mask scenes: crops of real photos that packages ship.

Procedural surfaces (:mod:`cablekit.sim.masks.textures`) teach the model that
lines, grids and text are not cable; they do not look like the rooms, desks,
plants and bokeh behind a real photo of a harness. A *background folder* holds
such photos (``tools/fetch_backgrounds.py`` extracts the wallpapers of a few
Debian packages) and its ``SOURCES.json``, which names each file's package,
version and licence; a dataset rendered with it records that list.

Each photo texture is a random square crop (a sixth of the photo's shorter side
up to all of it), flipped or not, enlarged or shrunk to the texture size and,
half of the time, blurred (a surface out of focus). Its generator is separate
from the procedural textures' (``(seed, 2, chunk)``), so a dataset rendered
without a background folder is unchanged.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError

#: The list of photos and their sources a background folder holds.
SOURCES_FILE = "SOURCES.json"
#: Photo file endings a background folder may hold.
PHOTO_SUFFIXES = (".jpg", ".jpeg", ".png", ".webp")
#: Photos are decoded at most this long on their longer side (enough for a 512 px texture of a
#: sixth of the photo).
DECODE_SIDE = 2048


def background_photos(folder: Path) -> list[Path]:
    """The photos of a background folder (sorted; what its ``SOURCES.json`` lists).

    Raises
    ------
    InputError
        When the folder or its ``SOURCES.json`` is missing, or it lists no photo.
    FormatError
        When ``SOURCES.json`` is not a list of objects with a ``file`` that exists.
    """
    return list(_checked_folder(*_index_key(folder))[0])


def background_sources(folder: Path) -> list[dict]:
    """``SOURCES.json`` of a background folder (its photos' packages and licences)."""
    return json.loads(_checked_folder(*_index_key(folder))[1])


def _index_key(folder: Path) -> tuple[str, int]:
    """The folder and its ``SOURCES.json``'s modification time (0 when missing): a changed
    index is read again."""
    try:
        return str(Path(folder)), (Path(folder) / SOURCES_FILE).stat().st_mtime_ns
    except OSError:
        return str(Path(folder)), 0


@functools.lru_cache(maxsize=4)
def _checked_folder(folder: str, mtime_ns: int) -> tuple[tuple[Path, ...], str]:
    """A background folder's photos and ``SOURCES.json`` text, read and checked once per
    version of the index (every chunk of a dataset and every harness image asks for them)."""
    index = Path(folder) / SOURCES_FILE
    if not index.is_file():
        raise InputError(
            f"{folder}: not a background folder (no {SOURCES_FILE}; "
            "make one with tools/fetch_backgrounds.py)"
        )
    try:
        text = index.read_text()
        rows = json.loads(text)
    except (OSError, ValueError) as exc:
        raise FormatError(f"{index}: cannot read it ({exc})") from None
    if not isinstance(rows, list) or not all(isinstance(r, dict) and "file" in r for r in rows):
        raise FormatError(f"{index}: expected a list of objects with a 'file'")
    photos = tuple(sorted(Path(folder) / str(r["file"]) for r in rows))
    missing = [p.name for p in photos if not p.is_file()]
    if missing:
        raise FormatError(f"{index}: lists {len(missing)} missing files, e.g. {missing[0]}")
    if not photos:
        raise InputError(f"{index}: lists no photo")
    return photos, text


@functools.lru_cache(maxsize=8)
def _decoded(path: Path) -> np.ndarray:
    """A photo as ``(H, W, 3)`` uint8 RGB, at most :data:`DECODE_SIDE` px long (cached)."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise FormatError(f"{path}: cannot decode the photo")
    scale = DECODE_SIDE / max(bgr.shape[:2])
    if scale < 1.0:
        bgr = cv2.resize(bgr, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(bgr[:, :, ::-1])


def photo_texture(rng: np.random.Generator, photos: list[Path], size: int) -> np.ndarray:
    """A random crop of a random photo as a ``(size, size, 3)`` uint8 RGB texture."""
    photo = _decoded(photos[int(rng.integers(len(photos)))])
    h, w = photo.shape[:2]
    side = max(int(rng.uniform(1 / 6, 1.0) * min(h, w)), 8)
    y = int(rng.integers(h - side + 1))
    x = int(rng.integers(w - side + 1))
    crop = photo[y : y + side, x : x + side]
    if rng.random() < 0.5:
        crop = crop[:, ::-1]
    interpolation = cv2.INTER_AREA if side > size else cv2.INTER_CUBIC
    out = cv2.resize(np.ascontiguousarray(crop), (size, size), interpolation=interpolation)
    if rng.random() < 0.5:
        out = cv2.GaussianBlur(out, (0, 0), rng.uniform(1.0, 8.0) * size / 512)
    return out
