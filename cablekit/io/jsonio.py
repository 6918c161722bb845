"""JSON files: one guarded reader, one atomic NaN-safe writer, one array validator."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError
from cablekit.io.images import atomic_path

#: Integers beyond this magnitude are read as floats (``1e30``): NumPy and the range
#: checks then see an ordinary (possibly infinite) number instead of a Python big int.
_MAX_JSON_INT = 2**63 - 1


def _parse_int(text: str) -> int | float:
    """A JSON integer literal; one outside the 64-bit range becomes a float (maybe ``inf``)."""
    if len(text) > 18:
        value = float(text)  # never raises: a huge literal becomes inf
        if abs(value) > _MAX_JSON_INT:
            return value
    return int(text)


def read_json(path: Path) -> object:
    """The parsed content of a JSON file.

    Integers outside the 64-bit range are read as floats (``10**30`` as ``1e30``,
    longer ones as infinity), so every range check downstream refuses them
    with its own message instead of failing on a Python big int.

    Raises
    ------
    FormatError
        When the file is missing, unreadable or not valid JSON.
    """
    try:
        with open(path) as fh:
            return json.load(fh, parse_int=_parse_int)
    except FileNotFoundError:
        raise FormatError(f"{path}: missing") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None


def _json_safe(value: object) -> object:
    """``value`` with NaN and infinities as None and NumPy scalars as Python numbers."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def write_json(path: Path, data: object, indent: int | None = 1) -> None:
    """Write a standard JSON document atomically (NaN and infinities become null).

    Parameters
    ----------
    path : Path
    data : dict, list or scalar
        Nested dicts, lists and tuples of JSON values and NumPy scalars.
    indent : int or None
        Spaces per nesting level (None: one line).
    """
    with atomic_path(Path(path)) as tmp:
        tmp.write_text(json.dumps(_json_safe(data), indent=indent))


def finite_array(value: object, shape: tuple[int, ...], where: str) -> np.ndarray:
    """``value`` as a float64 array of exactly ``shape`` with finite entries.

    Raises
    ------
    FormatError
        Naming ``where`` when ``value`` is not numeric, has another shape or
        holds NaN or infinities.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise FormatError(f"{where}: expected numbers of shape {shape}") from None
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise FormatError(f"{where}: expected finite numbers of shape {shape}, got {arr.shape}")
    return arr


def json_bool(value: object, where: str) -> bool:
    """A JSON ``true`` / ``false``; anything else (``"false"``, 0, 1) is refused.

    Raises
    ------
    FormatError
        Naming ``where``.
    """
    if isinstance(value, bool):
        return value
    raise FormatError(f"{where}: expected true or false, got {value!r}")


def json_int(
    value: object, where: str, minimum: int | None = None, maximum: int | None = None
) -> int:
    """A JSON integer (an integral number such as ``2`` or ``2.0``) within the bounds.

    ``true``, ``"0"``, ``0.7``, infinities and numbers outside ``minimum..maximum``
    are refused instead of being coerced.

    Raises
    ------
    FormatError
        Naming ``where``.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FormatError(f"{where}: expected an integer, got {value!r}")
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise FormatError(f"{where}: expected an integer, got {value!r}")
    out = int(value)
    if (minimum is not None and out < minimum) or (maximum is not None and out > maximum):
        low = "" if minimum is None else f"{minimum}"
        high = "" if maximum is None else f"{maximum}"
        raise FormatError(f"{where}: expected an integer in {low}..{high}, got {value!r}")
    return out
