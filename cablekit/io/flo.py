"""Optical flow files in the Middlebury ``.flo`` format.

Layout: the bytes ``PIEH``, int32 width, int32 height, then float32 ``(u, v)``
interleaved row by row. Unknown flow is stored as 1e10 (Middlebury's
``UNKNOWN_FLOW``); reading maps anything above 1e9 to invalid.
"""

from __future__ import annotations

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
