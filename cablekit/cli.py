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
import os
import re
import sys
from typing import NoReturn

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


class CablekitParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (``--help`` stays full)."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on one line and exit with 2."""
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every sub-command."""
    parser = CablekitParser(
        prog="cablekit",
        description="Perceive cables for robot manipulation: interactive segmentation, "
        "grasp sampling, multi-view 3D shape, simulation.",
    )
    parser.add_argument("--version", action="version", version=f"cablekit {__version__}")
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=CablekitParser
    )
    for name in COMMANDS:
        importlib.import_module(f"cablekit.commands.{name}").register(subparsers)
    _normalise_help(parser)
    return parser


#: ``(default X`` and ``(default=X`` in option help, written ``(default: X`` everywhere.
_DEFAULT_RE = re.compile(r"\(default[ =](?!:)")


def _normalise_help(parser: argparse.ArgumentParser) -> None:
    """Write every option's default as ``(default: X)`` and ``--out`` as ``--out DIR``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                _normalise_help(sub)
            continue
        if isinstance(action.help, str):
            action.help = _DEFAULT_RE.sub("(default: ", action.help)
        if "--out" in action.option_strings and action.metavar is None:
            action.metavar = "DIR"  # every --out is a folder unless its command says FILE


def _silence_stdout() -> None:
    """Point stdout at /dev/null after a broken pipe, so the exit flush cannot fail again."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # stdout is not a real file (tests capture it)
        pass


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``cablekit`` command; returns the exit status.

    A :class:`CablekitError` is one line on stderr and status 2; Ctrl-C is one
    line and status 130; a reader that goes away (``cablekit info SEQ | head``)
    ends the command quietly with status 141, as SIGPIPE would; running out of
    memory is one line and status 2.
    """
    command = "cablekit"
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        command = f"cablekit {args.command}"
        return int(args.func(args) or 0)
    except CablekitError as exc:
        message = " ".join(str(exc).split())
        print(f"{command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        _silence_stdout()
        return 141
    except MemoryError:
        print(f"{command}: error: out of memory (are the input sizes plausible?)", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
