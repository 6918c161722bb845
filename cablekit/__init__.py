"""cablekit: perceive cables, hoses and ropes for robot manipulation.

Stages, top to bottom (a module uses only the ones above it):
:mod:`cablekit.camera`, :mod:`cablekit.sequence`, :mod:`cablekit.io`,
:mod:`cablekit.flow`, :mod:`cablekit.interactive`, :mod:`cablekit.grasp`,
:mod:`cablekit.detect`, :mod:`cablekit.multiview`, :mod:`cablekit.sim`,
:mod:`cablekit.evaluate`, :mod:`cablekit.explore`, and the ``cablekit`` command in
:mod:`cablekit.cli` (``tools/import_graph.py`` lists any import against this order).
"""

from cablekit.errors import CablekitError, FormatError, InputError, MissingDependencyError

__version__ = "0.1.0"

__all__ = ["CablekitError", "FormatError", "InputError", "MissingDependencyError", "__version__"]
