"""Files of ``cablekit instances``: masks paired with images, and the three outputs per image.

Masks pair with images by stem (``photo.jpg`` with ``masks/photo.png``), any
extension; non-zero = cable. Per image the command writes
``<stem>_instances.png`` (labels, 8-bit, 16-bit above 255 cables),
``<stem>_cables.json`` and ``<stem>_overlay.png``. The PNGs follow the rule of
:mod:`cablekit.io.mask_outputs` (an existing file is replaced only when it is a
PNG cablekit wrote); the JSON file is replaced only when it is an instances
file cablekit wrote (its ``kind`` is :data:`INSTANCES_KIND`). Everything is
checked before any work; nothing is deleted.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import InputError
from cablekit.io.images import atomic_path
from cablekit.io.jsonio import write_json
from cablekit.io.mask_outputs import MaskOutputFolder
from cablekit.io.outputs import mark_png

#: ``kind`` of every ``<stem>_cables.json`` cablekit writes.
INSTANCES_KIND = "cablekit-instances"
#: The suffixes of one image's outputs, in order: labels, cables, overlay.
OUTPUT_SUFFIXES = ("_instances.png", "_cables.json", "_overlay.png")


def paired_masks(images: list[Path], masks: Path) -> list[Path]:
    """The mask file of each image: ``masks`` itself for one image, else by stem in a folder.

    Raises
    ------
    InputError
        When ``masks`` is missing, a file while there are several images, or a
        folder with no file (or more than one) of an image's stem.
    """
    masks = Path(masks)
    if masks.is_file():
        if len(images) != 1:
            raise InputError(
                f"--mask {masks}: names one file, but there are {len(images)} images; "
                "name a folder of masks"
            )
        return [masks]
    if not masks.is_dir():
        raise InputError(f"--mask {masks}: no such file or folder")
    by_stem: dict[str, list[Path]] = {}
    for p in masks.iterdir():
        if p.is_file() and not p.name.startswith("."):
            by_stem.setdefault(p.stem, []).append(p)
    out = []
    for image in images:
        found = by_stem.get(image.stem, [])
        if not found:
            raise InputError(f"--mask {masks}: no mask named {image.stem}.* for {image.name}")
        if len(found) > 1:
            names = ", ".join(sorted(f.name for f in found))
            raise InputError(f"--mask {masks}: several masks for {image.name} ({names})")
        out.append(found[0])
    return out


def is_instances_json(path: Path) -> bool:
    """Whether ``path`` is a ``<stem>_cables.json`` cablekit wrote."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    return isinstance(data, dict) and data.get("kind") == INSTANCES_KIND


def instance_targets(out: Path, images: list[Path], masks: list[Path]) -> list[list[Path]]:
    """The three output paths of each image in the folder ``out``, all checked before any work.

    Raises
    ------
    InputError
        When ``out`` is not a folder that may receive results, or an output file
        is an input, or exists and was not written by cablekit.
    """
    out = Path(out)
    if out.suffix.lower() in (".png", ".json", ".jpg", ".jpeg") and not out.is_dir():
        raise InputError(f"--out {out}: expected a folder (three files are written per image)")
    folder = MaskOutputFolder(out, [*images, *masks])
    inputs = {p.resolve() for p in [*images, *masks]}
    targets = []
    for image in images:
        labels, cables, overlay = (f"{image.stem}{s}" for s in OUTPUT_SUFFIXES)
        json_path = out / cables
        if json_path.resolve() in inputs:
            raise InputError(f"{json_path}: is an input file; choose another --out folder")
        if json_path.is_dir() or (json_path.exists() and not is_instances_json(json_path)):
            raise InputError(
                f"{json_path}: exists and was not written by cablekit instances; "
                "refusing to overwrite it"
            )
        targets.append([folder.claim(labels), json_path, folder.claim(overlay)])
    return targets


def write_label_png(path: Path, labels: np.ndarray) -> None:
    """Write a label image as a PNG: 8-bit when every label fits, else 16-bit (atomically)."""
    lab = np.asarray(labels)
    if lab.ndim != 2:
        raise InputError(f"{path}: expected an (H, W) label image, got shape {lab.shape}")
    dtype = np.uint8 if int(lab.max(initial=0)) <= 255 else np.uint16
    ok, buf = cv2.imencode(".png", lab.astype(dtype))
    if not ok:
        raise InputError(f"{path}: could not encode the label image")
    with atomic_path(Path(path)) as tmp:
        tmp.write_bytes(mark_png(buf.tobytes()))


def write_instances_json(path: Path, description: dict) -> None:
    """Write an instances description (``kind`` set to :data:`INSTANCES_KIND`), atomically."""
    write_json(Path(path), {"kind": INSTANCES_KIND, **description})
