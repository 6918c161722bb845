"""Files of ``cablekit mask``: the input images, and an output folder it may write into.

Masks are added to any folder (other files stay untouched). Each output file
follows cablekit's one rule for result files (:mod:`cablekit.io.outputs`): an
existing file of the same name is replaced only when it is a PNG that
cablekit wrote (its ``Software: cablekit`` text chunk); anything else, or an
input image, is refused before any work. Nothing is ever deleted. Folders
written by earlier versions kept a record of their files
(:data:`RECORD_FILE`); the files it lists count as cablekit's too.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.images import atomic_path
from cablekit.io.jsonio import read_json
from cablekit.io.outputs import check_output_path, check_output_root, mark_png

#: Image suffixes ``cablekit mask`` reads (case-insensitive).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
#: The record of what earlier versions of cablekit wrote into an output folder (read only).
RECORD_FILE = "cablekit-mask.json"
RECORD_KIND = "cablekit-mask-output"


def image_files(path: Path) -> list[Path]:
    """The image file ``path``, or the PNG/JPEG files of the folder ``path``, sorted.

    Raises
    ------
    InputError
        When ``path`` is missing, an unsupported file, a folder without images,
        or a folder with two images of the same stem.
    """
    path = Path(path)
    if path.is_file():
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(f"{path}: unsupported image type (expected PNG or JPEG)")
        return [path]
    if not path.is_dir():
        raise InputError(f"{path}: no such file or folder")
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise InputError(f"{path}: no PNG or JPEG images in this folder")
    stems: dict[str, Path] = {}
    for f in files:
        if f.stem in stems:
            raise InputError(f"{path}: {stems[f.stem].name} and {f.name} would write the same mask")
        stems[f.stem] = f
    return files


class MaskOutputFolder:
    """An output folder ``cablekit mask`` writes into, refusing files it did not write.

    Parameters
    ----------
    directory : Path
        Created when missing; must not be a file.
    inputs : list of Path
        The input images (never overwritten).
    """

    def __init__(self, directory: Path, inputs: list[Path]) -> None:
        self.directory = Path(directory)
        check_output_root(self.directory)
        self._inputs = {p.resolve() for p in inputs}
        self._recorded = self._read_record()

    def _read_record(self) -> set[str]:
        """Files an earlier version recorded in :data:`RECORD_FILE` (empty without one)."""
        path = self.directory / RECORD_FILE
        if not path.is_file():
            return set()
        data = read_json(path)
        if (
            not isinstance(data, dict)
            or data.get("kind") != RECORD_KIND
            or not isinstance(data.get("files"), list)
        ):
            raise FormatError(f"{path}: not a cablekit mask record")
        return {str(f) for f in data["files"]}

    def claim(self, name: str) -> Path:
        """The path of output file ``name``; raises unless cablekit may write it.

        Raises
        ------
        InputError
            When the file is an input image, or exists and is not a PNG cablekit
            wrote (nor listed in an earlier version's record).
        """
        path = self.directory / name
        if path.resolve() in self._inputs:
            raise InputError(f"{path}: is an input image; choose another --out folder")
        if name in self._recorded and path.is_file():
            return path
        try:
            check_output_path(path, "mask", option="", folder=False)
        except InputError as exc:
            if path.is_file() and "not written by cablekit" in str(exc):
                raise InputError(
                    f"{path}: exists and was not written by cablekit mask; refusing to overwrite it"
                ) from None
            raise InputError(f"--out {exc}") from None
        return path

    def claim_all(self, names: list[str]) -> list[Path]:
        """:meth:`claim` every name first (before any work); their paths in order."""
        return [self.claim(n) for n in names]


def mask_targets(out: Path, inputs: list[Path], suffixes: list[str]) -> list[list[Path]]:
    """The output files of each input image: ``<stem><suffix>.png`` in the folder ``out``,
    or, where ``out`` names a ``.png`` file and there is one input, ``out`` itself (the
    other suffixes beside it, ``<out stem><suffix>.png``).

    Parameters
    ----------
    out : Path
        ``--out``: a folder, or one ``.png`` file.
    inputs : list of Path
        The input images (:func:`image_files`).
    suffixes : list of str
        The outputs of one image, the mask (``""``) first, e.g. ``["", "_overlay"]``.

    Returns
    -------
    list of list of Path
        Per input, its output paths in the order of ``suffixes``, each claimed
        (:meth:`MaskOutputFolder.claim`) before any work.

    Raises
    ------
    InputError
        For an image file name other than ``.png``, a file name with several
        inputs, or an output cablekit may not write.
    """
    out = Path(out)
    if out.suffix.lower() not in IMAGE_SUFFIXES or out.is_dir():
        folder = MaskOutputFolder(out, inputs)
        return [folder.claim_all([f"{p.stem}{s}.png" for s in suffixes]) for p in inputs]
    if out.suffix.lower() != ".png":
        raise InputError(f"--out {out}: masks are PNG files; name a .png file or a folder")
    if len(inputs) != 1:
        raise InputError(
            f"--out {out}: names one file, but INPUT holds {len(inputs)} images; name a folder"
        )
    folder = MaskOutputFolder(out.parent, inputs)
    return [folder.claim_all([out.name] + [f"{out.stem}{s}.png" for s in suffixes[1:]])]


def write_probability_png(path: Path, probability: np.ndarray) -> None:
    """Write an ``(H, W)`` probability map in [0, 1] as an 8-bit grey PNG (0-255), atomically."""
    prob = np.asarray(probability, dtype=np.float32)
    if prob.ndim != 2:
        raise InputError(f"{path}: expected an (H, W) probability map, got shape {prob.shape}")
    ok, buf = cv2.imencode(".png", np.round(np.clip(prob, 0, 1) * 255).astype(np.uint8))
    if not ok:
        raise InputError(f"{path}: could not encode the probability map")
    with atomic_path(Path(path)) as tmp:
        tmp.write_bytes(mark_png(buf.tobytes()))
