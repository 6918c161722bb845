"""The ``cablekit`` command: one sub-command per user task.

Each sub-command lives in :mod:`cablekit.commands` as a module with a
``register(subparsers)`` function that adds its parser and sets ``func``; the
function receives the parsed arguments and returns the exit status. A
:class:`~cablekit.errors.CablekitError` becomes one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from cablekit import __version__
from cablekit.errors import CablekitError

#: Sub-command modules under ``cablekit.commands``, in the order ``--help`` lists them.
COMMANDS = (
    "info",
    "flow",
    "segment",
    "simulate",
    "evaluate",
    "explore",
    "reconstruct",
    "mask",
    "train",
    "import_bag",
    "export_bag",
    "view",
    "demo",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = argparse.ArgumentParser(
        prog="cablekit",
        description="Perceive cables for robot manipulation: interactive segmentation, "
        "grasp sampling, multi-view 3D shape, simulation.",
    )
    parser.add_argument("--version", action="version", version=f"cablekit {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"cablekit.commands.{name}").register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cablekit`` command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CablekitError as exc:
        print(f"cablekit {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"cablekit {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
