"""Image files (colour, depth, masks as PNG), PNG header checks, atomic files and folders.

In memory images are RGB; on disk they are written as OpenCV writes them (BGR
order inside the PNG, which image viewers show correctly). Depth is uint16
millimetres on disk and float32 metres in memory (0 = missing).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import struct
import tempfile
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.interrupts import interrupts_deferred
from cablekit.io.outputs import (
    TEMPORARY_OWNER_FILE,
    check_output_path,
    foreign_entry,
    is_abandoned_temporary,
    mark_png,
    mark_temporary,
    read_owner,
    write_owner,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class PngHeader:
    """What a PNG's IHDR chunk says: size, bits per channel and channel count."""

    width: int
    height: int
    bit_depth: int
    channels: int


def read_png_header(path: Path) -> PngHeader:
    """Read a PNG's size and format from its first 26 bytes, without decoding it.

    Raises
    ------
    FormatError
        When the file is missing, truncated or not a PNG.
    """
    try:
        with open(path, "rb") as fh:
            head = fh.read(26)
    except OSError as exc:
        raise FormatError(f"{path}: cannot read ({exc.strerror})") from None
    if len(head) < 26 or head[:8] != PNG_SIGNATURE or head[12:16] != b"IHDR":
        raise FormatError(f"{path}: not a PNG image")
    width, height = struct.unpack(">II", head[16:24])
    bit_depth, colour_type = head[24], head[25]
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}.get(colour_type)
    if channels is None:
        raise FormatError(f"{path}: unknown PNG colour type {colour_type}")
    return PngHeader(width, height, bit_depth, channels)


#: Most pixels an image file may have to be read (50 megapixels, e.g. 8660x5773): the
#: header is checked before decoding, so a huge image (or a forged header) is refused
#: in a line instead of taking gigabytes (``cablekit mask`` needs ~28 bytes a pixel).
MAX_IMAGE_PIXELS = 50_000_000
#: Largest ratio of raw to compressed size deflate reaches (1032:1, with a margin).
_MAX_DEFLATE_RATIO = 1100
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def image_size(data: bytes) -> tuple[int, int] | None:
    """``(width, height)`` from a PNG's IHDR or a JPEG's frame header, or None when not found."""
    if data.startswith(PNG_SIGNATURE) and len(data) >= 24 and data[12:16] == b"IHDR":
        return struct.unpack(">II", data[16:24])
    if not data.startswith(b"\xff\xd8"):
        return None
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in (0x01, *range(0xD0, 0xD9)):  # markers without a length
            pos += 2
            continue
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in _JPEG_SOF:
            if pos + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[pos + 5 : pos + 9])
            return width, height
        pos += 2 + length
    return None


def check_image_size(path: Path, data: bytes, max_pixels: int = MAX_IMAGE_PIXELS) -> None:
    """Refuse an image whose header gives more than ``max_pixels`` pixels (or none at all).

    Raises
    ------
    FormatError
        Naming the file, its size and the limit.
    """
    size = image_size(data)
    if size is None:
        return
    width, height = size
    if width == 0 or height == 0:
        raise FormatError(f"{path}: the header gives an empty image ({width}x{height})")
    if width * height > max_pixels:
        raise FormatError(
            f"{path}: {width}x{height} pixels, more than cablekit reads "
            f"(at most {max_pixels / 1e6:g} megapixels): reduce the image first"
        )


def png_problem(data: bytes) -> str | None:
    """Why ``data`` (a whole file starting with the PNG signature) is a broken PNG, or None.

    Walks the chunks: the first must be ``IHDR``, each must fit in the file and
    match its CRC, and ``IEND`` must come. A truncated or damaged PNG is caught
    here, so libpng (inside OpenCV) never prints its own ``libpng error: ...``
    line on stderr above cablekit's one-line error.
    """
    pos, first, compressed = len(PNG_SIGNATURE), True, 0
    view = memoryview(data)  # chunk slices for the CRC without copying the image data
    while True:
        if pos + 8 > len(data):
            return "truncated (it ends before the PNG's IEND chunk)"
        length, kind = struct.unpack(">I4s", data[pos : pos + 8])
        end = pos + 12 + length
        name = kind.decode("latin-1") if kind.isalpha() else repr(kind)
        if first and kind != b"IHDR":
            return "damaged (the first PNG chunk is not IHDR)"
        if end > len(data):
            return f"truncated (it ends inside the PNG's {name} chunk)"
        (crc,) = struct.unpack(">I", data[end - 4 : end])
        if zlib.crc32(view[pos + 4 : end - 4]) != crc:
            return f"damaged (the PNG's {name} chunk fails its CRC check)"
        if kind == b"IDAT":
            compressed += length
        if kind == b"IEND":
            break
        pos, first = end, False
    width, height = struct.unpack(">II", data[16:24])
    bits = data[24] * {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}.get(data[25], 1)
    raw = height * (1 + (width * bits + 7) // 8)  # filtered rows, before deflate
    if compressed * _MAX_DEFLATE_RATIO < raw:
        return f"damaged ({compressed} bytes of image data cannot hold {width}x{height} pixels)"
    return None


def _imread(path: Path, flags: int) -> np.ndarray:
    try:
        data = Path(path).read_bytes()
    except IsADirectoryError:
        raise FormatError(f"{path}: is a folder, not an image") from None
    except OSError as exc:
        raise FormatError(f"{path}: cannot read ({exc.strerror or type(exc).__name__})") from None
    check_image_size(path, data)
    if data.startswith(PNG_SIGNATURE):
        problem = png_problem(data)
        if problem is not None:
            raise FormatError(f"{path}: unreadable or corrupt image: {problem}")
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), flags) if data else None
    if image is None:
        raise FormatError(f"{path}: unreadable or corrupt image")
    return image


def _imwrite(path: Path, image: np.ndarray) -> None:
    with atomic_path(path) as tmp:
        ok, buf = cv2.imencode(Path(path).suffix or ".png", image)
        if not ok:
            raise InputError(f"{path}: OpenCV could not encode an image of shape {image.shape}")
        data = buf.tobytes()
        tmp.write_bytes(mark_png(data) if data[:4] == b"\x89PNG" else data)


def read_image(path: Path, flags: int = cv2.IMREAD_UNCHANGED) -> np.ndarray:
    """An image file as OpenCV decodes it with ``flags`` (BGR order for colour).

    The header is checked first: more than :data:`MAX_IMAGE_PIXELS` pixels, a
    truncated or damaged PNG are refused in one line, before any decoding.

    Raises
    ------
    FormatError
        Naming the file.
    """
    return _imread(Path(path), flags)


def read_image_rgb(path: Path) -> np.ndarray:
    """Read a colour image as ``(H, W, 3)`` uint8 RGB (grey images are expanded)."""
    return cv2.cvtColor(_imread(path, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


def write_image_rgb(path: Path, rgb: np.ndarray) -> None:
    """Write an ``(H, W, 3)`` uint8 RGB image (atomically)."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise InputError(
            f"{path}: expected an (H, W, 3) uint8 RGB image, got {rgb.shape} {rgb.dtype}"
        )
    _imwrite(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def read_mask(path: Path) -> np.ndarray:
    """Read a mask PNG as ``(H, W)`` bool: any non-zero channel is True."""
    image = _imread(path, cv2.IMREAD_UNCHANGED)
    if image.ndim == 3:
        image = image.max(axis=2)
    return image > 0


def write_mask(path: Path, mask: np.ndarray) -> None:
    """Write an ``(H, W)`` bool mask as an 8-bit PNG (0 / 255)."""
    mask = np.asarray(mask)
    if mask.ndim != 2:
        raise InputError(f"{path}: expected an (H, W) mask, got shape {mask.shape}")
    _imwrite(path, np.where(mask, 255, 0).astype(np.uint8))


def depth_to_millimetres(depth_m: np.ndarray) -> np.ndarray:
    """Metric depth (float, metres; NaN or <= 0 missing) to uint16 millimetres (0 missing)."""
    d = np.asarray(depth_m, dtype=np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.round(d * 1000.0), 0.0)
    return np.clip(mm, 0, np.iinfo(np.uint16).max).astype(np.uint16)


def read_depth(path: Path) -> np.ndarray:
    """Read a uint16 millimetre depth PNG as ``(H, W)`` float32 metres (0 = missing)."""
    image = _imread(path, cv2.IMREAD_UNCHANGED)
    if image.dtype != np.uint16 or image.ndim != 2:
        raise FormatError(
            f"{path}: depth must be a 16-bit single-channel PNG, got {image.dtype} {image.shape}"
        )
    return image.astype(np.float32) / 1000.0


def write_depth(path: Path, depth_m: np.ndarray) -> None:
    """Write ``(H, W)`` metric depth as a uint16 millimetre PNG (atomically)."""
    depth_m = np.asarray(depth_m)
    if depth_m.ndim != 2:
        raise InputError(f"{path}: expected an (H, W) depth image, got shape {depth_m.shape}")
    _imwrite(path, depth_to_millimetres(depth_m))


def move_into_place(tmp: Path, path: Path) -> None:
    """Rename ``tmp`` onto ``path``; an existing folder there is swapped out, then removed.

    Only a folder replaces a folder (the callers check first that it is cablekit's
    own, see :mod:`cablekit.io.outputs`); a file is never renamed onto a folder.

    Raises
    ------
    InputError
        When ``tmp`` is a file and ``path`` a folder.
    """
    path = Path(path)
    if path.is_dir() and not Path(tmp).is_dir():
        raise InputError(f"{path}: is a folder, refusing to replace it with a file")
    with contextlib.suppress(OSError):  # the temporary folder's mark stays behind
        (Path(tmp) / TEMPORARY_OWNER_FILE).unlink()
    with interrupts_deferred():  # a Ctrl-C mid-swap would leave no result at all
        if path.is_dir():
            # a fresh empty folder of our own to swap the old one onto: nothing else is removed
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.old-", dir=path.parent))
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)


def _temporary_name(path: Path) -> Path:
    """A free hidden name ``.<name>.XXXX.tmp`` beside ``path`` (its folder is created)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with interrupts_deferred():  # the placeholder file must not outlive this call
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        os.unlink(tmp_name)
    return Path(tmp_name)


def _umask() -> int:
    """The process's file-mode creation mask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def temporary_folder(path: Path) -> Path:
    """Create a hidden folder ``.<name>.XXXX.tmp`` beside ``path``, marked as cablekit's.

    The folder holds only :data:`~cablekit.io.outputs.TEMPORARY_OWNER_FILE`
    (which :func:`move_into_place` removes). Left-overs of earlier runs onto the
    same ``path`` that were killed before they could clean up (SIGKILL, a power
    cut) are removed first (:func:`remove_abandoned_temporaries`).

    A Ctrl-C during the call leaves no folder: it is held back until the folder
    exists, and then the folder is removed before ``KeyboardInterrupt`` goes on.
    The caller removes the folder (or renames it into place) when done.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_abandoned_temporaries(path)
    folder = None
    try:
        with interrupts_deferred():
            folder = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
            folder.chmod(0o777 & ~_umask())  # mkdtemp's 0700 would become the result's mode
            mark_temporary(folder)
    except KeyboardInterrupt:
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    return folder


def stale_temporaries(path: Path) -> list[Path]:
    """Temporary files or folders of ``path`` left by interrupted writes, sorted."""
    path = Path(path)
    return sorted(path.parent.glob(f".{path.name}.*.tmp"))


def remove_abandoned_temporaries(path: Path) -> list[Path]:
    """Delete the temporary folders of ``path`` that cablekit made and no process owns.

    A folder is removed only when its name is ``.<name>.XXXX.tmp`` **and** it holds
    the mark of a cablekit process of this machine that has ended
    (:func:`~cablekit.io.outputs.is_abandoned_temporary`); anything else is left.
    Returns the folders removed.
    """
    removed = []
    for tmp in stale_temporaries(path):
        if is_abandoned_temporary(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
            removed.append(tmp)
    return removed


@contextlib.contextmanager
def atomic_path(path: Path, marked: bool = False) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    The caller creates a file (or a folder) at the yielded path. On an
    exception it is removed and ``path`` is left as it was, so an interrupted
    write never leaves a half-written result; an existing folder at ``path`` is
    replaced only once the new one is complete.

    ``marked`` (for writes that take long enough to be killed, such as a Rerun
    recording): the temporary path is ``<name>`` inside a marked temporary
    folder (:func:`temporary_folder`), so that what a SIGKILL leaves behind is
    recognised as cablekit's and removed by the next write onto ``path``.
    Unmarked, it is a hidden ``.<name>.XXXX.tmp`` beside ``path`` (cheap: for
    the many small files a command writes).
    """
    path = Path(path)
    stage = temporary_folder(path) if marked else None
    tmp = stage / path.name if stage is not None else _temporary_name(path)
    try:
        yield tmp
        move_into_place(tmp, path)
    finally:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists():
            tmp.unlink()
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)


@contextlib.contextmanager
def atomic_directory(path: Path) -> Iterator[Path]:
    """Like :func:`atomic_path`, for a folder: yields a new temporary folder (:func:`temporary_folder`).

    An existing folder at ``path`` is replaced only when it is empty or carries
    cablekit's ownership file and holds nothing but the files it lists
    (:func:`~cablekit.io.outputs.foreign_entry`); anything else is refused before any work.

    Raises
    ------
    InputError
        ``path`` is a folder that cablekit did not write, or holds files it did not write.
    """
    path = Path(path)
    if path.is_dir() and any(path.iterdir()):
        owner = read_owner(path)
        if owner is None:
            raise InputError(f"{path}: a folder cablekit did not write; refusing to replace it")
        foreign = foreign_entry(path, owner["kind"])
        if foreign is not None:
            raise InputError(f"{path}: {foreign}; refusing to replace it")
    tmp = temporary_folder(path)
    try:
        yield tmp
        move_into_place(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def check_output_folder(directory: Path, what: str, option: str = "--out") -> None:
    """Raise unless ``directory`` may receive a result folder of kind ``what``.

    It may be missing, empty, or an earlier cablekit result of the same kind
    holding only the files cablekit wrote (see :mod:`cablekit.io.outputs`); it
    is then replaced. A file, or a folder holding anything else, is refused.

    Parameters
    ----------
    directory : Path
    what : str
        The kind of result (``segmentation``, ``reconstruction``).
    option : str
        The option that named the folder, for the messages.

    Raises
    ------
    InputError
    """
    check_output_path(Path(directory), what, option, folder=True)


@contextlib.contextmanager
def output_folder(directory: Path, what: str) -> Iterator[Path]:
    """:func:`atomic_directory` onto ``directory`` after :func:`check_output_folder`.

    Yields a new empty temporary folder. When the block succeeds the ownership
    file is added, the destination checked once more (a user may have put a
    file there meanwhile) and the folder renamed onto ``directory``; on an
    exception it is removed.
    """
    check_output_folder(directory, what)
    with atomic_directory(directory) as tmp:
        yield tmp
        write_owner(tmp, what)
        check_output_folder(directory, what)
