"""Training cablekit's learned models (needs the ``[train]`` extra: PyTorch).

Nothing here is imported by inference: :mod:`cablekit.detect.learned` runs
the exported ONNX model with onnxruntime. :func:`require_torch` raises a
:class:`~cablekit.errors.MissingDependencyError` naming the extra when
PyTorch is missing; :func:`keep_freed_memory` makes CPU training steps faster
under glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util

from cablekit.errors import MissingDependencyError

#: glibc ``mallopt`` parameters (``malloc.h``).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


def require_torch():
    """Import and return ``torch``, or raise saying ``pip install 'cablekit[train]'``."""
    try:
        import torch
    except ImportError:
        raise MissingDependencyError(
            "training needs PyTorch: pip install 'cablekit[train]'"
        ) from None
    return torch


def keep_freed_memory(limit_bytes: int = 1 << 30) -> bool:
    """Let glibc keep freed blocks below ``limit_bytes`` in the heap (``mallopt``).

    A CPU training step allocates and frees the same activation buffers (1-5 MB
    each) every time. By default glibc serves them with ``mmap`` and returns
    them to the kernel, so each step faults its pages in again: 12-15 % of the
    CPU time went to the kernel, and a step of the shipped network took 18 %
    longer on average (AVX2-only CPU, two threads, float32, 108-142 against 93-126 ms).
    The results are the same (400 steps: the same held-out IoU to the last digit);
    the process keeps up to ``limit_bytes`` of freed memory. Returns whether both
    settings took (False without glibc).
    """
    name = ctypes.util.find_library("c")
    if name is None:
        return False
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError):
        return False
    return bool(mallopt(_M_TRIM_THRESHOLD, limit_bytes)) and bool(
        mallopt(_M_MMAP_THRESHOLD, limit_bytes)
    )
