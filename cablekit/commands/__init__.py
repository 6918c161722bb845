"""Sub-commands of the ``cablekit`` command (see :mod:`cablekit.cli`).

The only modules that print, show progress bars and parse arguments.
"""
