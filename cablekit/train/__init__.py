"""Training cablekit's learned models (needs the ``[train]`` extra: PyTorch).

Nothing here is imported by inference: :mod:`cablekit.detect.learned` runs
the exported ONNX model with onnxruntime. :func:`require_torch` raises a
:class:`~cablekit.errors.MissingDependencyError` naming the extra when
PyTorch is missing.
"""

from __future__ import annotations

from cablekit.errors import MissingDependencyError


def require_torch():
    """Import and return ``torch``, or raise saying ``pip install 'cablekit[train]'``."""
    try:
        import torch
    except ImportError:
        raise MissingDependencyError(
            "training needs PyTorch: pip install 'cablekit[train]'"
        ) from None
    return torch
