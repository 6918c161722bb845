"""Optical flow files: Middlebury ``.flo`` and cablekit's compressed ``.npz``.

``.flo`` layout: the bytes ``PIEH``, int32 width, int32 height, then float32
``(u, v)`` interleaved row by row. Unknown flow is stored as 1e10
(Middlebury's ``UNKNOWN_FLOW``); reading maps anything above 1e9 to invalid.
A 1280x720 file is 7.4 MB.

Compressed flow (``.npz``, written by :func:`write_flow_npz`): a NumPy
``savez_compressed`` archive (zip + zlib) holding

- ``format``: the string ``cablekit-flow-1``;
- ``flow``: ``(H, W, 2)`` int16, the flow quantised to ``round(flow / step)``
  (0 where unknown);
- ``step``: float64, pixels per unit, the smallest power of two that fits the
  largest ``|flow|`` into int16 (at least 2^-12 px), so the error is at most
  ``step / 2`` per component: 1/8192 px for flow under 8 px, 1/1024 px
  under 64 px, 1/64 px up to 1024 px;
- ``valid``: ``(H, W)`` bool, packed with ``numpy.packbits`` along rows.

Static pixels quantise to 0 and compress to almost nothing, so a simulated
sequence's flow is a few hundred times smaller than in ``.flo``.
"""

from __future__ import annotations

import io
import math
import zipfile
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.images import atomic_path

FLO_MAGIC = b"PIEH"
UNKNOWN_FLOW = 1e10


def write_flo(path: Path, flow: np.ndarray, valid: np.ndarray | None = None) -> None:
    """Write ``(H, W, 2)`` flow (pixels) to a ``.flo`` file; invalid pixels become 1e10."""
    data = np.array(flow, dtype="<f4")
    if data.ndim != 3 or data.shape[2] != 2:
        raise InputError(f"{path}: expected (H, W, 2) flow, got shape {data.shape}")
    bad = ~np.isfinite(data).all(axis=2)
    if valid is not None:
        bad |= ~np.asarray(valid, dtype=bool)
    data[bad] = UNKNOWN_FLOW
    h, w = data.shape[:2]
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(FLO_MAGIC)
        fh.write(np.array([w, h], dtype="<i4").tobytes())
        fh.write(data.tobytes())


def read_flo(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a ``.flo`` file.

    Returns
    -------
    flow : (H, W, 2) float32 array
        Flow in pixels, 0 where unknown.
    valid : (H, W) bool array
        False where the file stores unknown flow.
    """
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot read flow file ({exc.strerror})") from None
    if len(raw) < 12 or raw[:4] != FLO_MAGIC:
        raise FormatError(f"{path}: not a Middlebury .flo file")
    w, h = (int(x) for x in np.frombuffer(raw[4:12], dtype="<i4"))
    if w <= 0 or h <= 0 or len(raw) != 12 + 8 * w * h:
        raise FormatError(
            f"{path}: header says {w}x{h} but the file holds {len(raw) - 12} data bytes"
        )
    flow = np.frombuffer(raw, dtype="<f4", offset=12).reshape(h, w, 2).astype(np.float32)
    valid = (np.abs(flow) < 1e9).all(axis=2)  # False for NaN and infinities too
    flow[~valid] = 0.0
    return flow, valid


#: The ``format`` entry of a compressed flow file.
FLOW_NPZ_FORMAT = "cablekit-flow-1"
#: The finest quantisation step of compressed flow, pixels.
FINEST_FLOW_STEP = 2.0**-12


def flow_step(max_abs: float) -> float:
    """Quantisation step (pixels) for flow up to ``max_abs`` pixels: a power of two."""
    if not max_abs > 0:
        return FINEST_FLOW_STEP
    return max(FINEST_FLOW_STEP, 2.0 ** math.ceil(math.log2(max_abs / 32767.0)))


def write_flow_npz(path: Path, flow: np.ndarray, valid: np.ndarray | None = None) -> float:
    """Write ``(H, W, 2)`` flow (pixels) compressed (see the module notes); returns the step.

    The largest error added is ``step / 2`` per component, pixels.
    """
    data = np.asarray(flow, dtype=np.float64)
    if data.ndim != 3 or data.shape[2] != 2:
        raise InputError(f"{path}: expected (H, W, 2) flow, got shape {data.shape}")
    good = np.isfinite(data).all(axis=2)
    if valid is not None:
        good &= np.asarray(valid, dtype=bool)
    data = np.where(good[..., None], data, 0.0)
    step = flow_step(float(np.abs(data).max(initial=0.0)))
    quantised = np.clip(np.rint(data / step), -32767, 32767).astype(np.int16)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(
            fh,
            format=np.array(FLOW_NPZ_FORMAT),
            flow=quantised,
            step=np.array(step),
            valid=np.packbits(good, axis=1),
        )
    return step


def read_flow_npz(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a compressed flow file; returns ``(flow (H, W, 2) float32, valid (H, W) bool)``."""
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise FormatError(f"{path}: cannot read flow file ({exc.strerror})") from None
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
            fmt, quantised = str(npz["format"]), npz["flow"]
            step, packed = float(npz["step"]), npz["valid"]
    except (zipfile.BadZipFile, KeyError, ValueError, OSError, EOFError, TypeError):
        raise FormatError(f"{path}: not a cablekit compressed flow file") from None
    if fmt != FLOW_NPZ_FORMAT or quantised.dtype != np.int16 or quantised.ndim != 3:
        raise FormatError(f"{path}: not a cablekit compressed flow file ({FLOW_NPZ_FORMAT})")
    h, w = quantised.shape[:2]
    if quantised.shape[2] != 2 or packed.shape != (h, (w + 7) // 8) or not step > 0:
        raise FormatError(f"{path}: flow, valid and step do not agree")
    valid = np.unpackbits(packed, axis=1, count=w).astype(bool)
    flow = (quantised.astype(np.float64) * step).astype(np.float32)
    flow[~valid] = 0.0
    return flow, valid


def read_flow_file(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``.flo`` or compressed ``.npz`` flow, chosen by the file name."""
    if Path(path).suffix == ".npz":
        return read_flow_npz(path)
    return read_flo(path)
