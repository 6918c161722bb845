"""Lazily imported package exports (PEP 562).

A package's ``__init__`` lists where each public name lives; the module is
imported on first use of the name. So ``import cablekit.evaluate.options`` (the
command line's option lists) does not load SciPy, OpenCV, MuJoCo or
onnxruntime, and ``cablekit --help`` starts in a fraction of a second.

Examples
--------
>>> import cablekit.detect as detect
>>> detect.BSplineCurve.__module__
'cablekit.detect.spline'
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module


def lazy_exports(
    package: str, exports: dict[str, tuple[str, ...]]
) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """``__getattr__``, ``__dir__`` and ``__all__`` of a package with lazy exports.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : dict of str to tuple of str
        Sub-module name (relative to ``package``) to the public names it defines.

    Returns
    -------
    getattr, dir : callable
        Module-level ``__getattr__`` and ``__dir__``.
    names : list of str
        The sorted public names, for ``__all__``.
    """
    where = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str) -> object:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(import_module(f"{package}.{module}"), name)

    def __dir__() -> list[str]:
        return sorted(where)

    return __getattr__, __dir__, sorted(where)
