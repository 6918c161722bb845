"""Upper bounds of settings that would otherwise stall or exhaust the machine.

Each is checked where the setting is made (a config's ``__post_init__``), so
the library refuses the same values as the commands, in one line.
"""

from __future__ import annotations

from cablekit.errors import InputError

#: Most threads a ``--threads`` setting may ask for: a larger number is a typo, and
#: starting that many threads stalls the machine (100000 onnxruntime threads did).
MAX_THREADS = 256


def check_threads(value: object, option: str = "--threads") -> int:
    """``value`` as a thread count in 1..:data:`MAX_THREADS`.

    Raises
    ------
    InputError
        Naming ``option``.
    """
    ok = isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= MAX_THREADS
    if not ok:
        raise InputError(f"{option}: expected 1..{MAX_THREADS} threads, got {value!r}")
    return int(value)
