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
from pathlib import Path
from typing import NoReturn

from cablekit import __version__
from cablekit.errors import CablekitError

#: Sub-commands in the order ``--help`` lists them: (name, module under
#: :mod:`cablekit.commands`, one-line help). Only the module of the command being
#: run is imported, so ``cablekit --help`` and usage errors start quickly;
#: ``tests/test_cli_help.py`` checks that each line equals the module's own help.
COMMANDS = (
    ("info", "info", "describe a CMCor sequence folder"),
    ("flow", "flow", "write colour-coded optical flow images of a sequence"),
    (
        "segment",
        "segment",
        "segment the grasped cable of a sequence (MCor, MSeg, no-gripper ablation)",
    ),
    (
        "replay",
        "replay",
        "replay a sequence or bag into online segmentation at its recorded times",
    ),
    (
        "simulate",
        "simulate",
        "simulate cable interaction sequences (CMCor format, with ground truth)",
    ),
    ("evaluate", "evaluate", "evaluate MSeg / MCor / ablation on a CMCor-layout dataset"),
    ("explore", "explore", "explore simulated cables with multiple automatically proposed grasps"),
    ("reconstruct", "reconstruct", "3D cable shape and grasp from wrist-camera views (or 'study')"),
    ("mask", "mask", "cable masks of images with the shipped learned model (CPU, onnxruntime)"),
    ("instances", "instances", "per-cable instances and 2D splines of cable masks"),
    ("train", "train", "train a learned model on simulated data (needs the [train] extra)"),
    (
        "import-bag",
        "import_bag",
        "convert a ROS 1 / ROS 2 (sqlite3, MCAP) bag into a CMCor sequence",
    ),
    (
        "export-bag",
        "export_bag",
        "write segmentation / reconstruction results (or a sequence) as a ROS 2 MCAP bag",
    ),
    ("view", "view", "log a sequence, segmentation, exploration or reconstruction to Rerun"),
    ("demo", "demo", "run the main jobs on simulated scenes (what `make demo` runs)"),
)


class CablekitParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr (``--help`` stays full)."""

    def error(self, message: str) -> NoReturn:
        """Print ``PROG: error: MESSAGE (see PROG --help)`` on one line and exit with 2."""
        text = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {text} (see {self.prog} --help)\n")


def chosen_command(argv: list[str]) -> str | None:
    """The sub-command named on the command line (the first word that is not an option)."""
    word = next((a for a in argv if not a.startswith("-")), None)
    return word if word in {name for name, _, _ in COMMANDS} else None


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``argv``, only the command it names is fully built.

    Without ``argv`` every sub-command's module is imported (the complete parser,
    as the tests and the documentation use it). With ``argv``, the other commands
    are listed by name and help alone.
    """
    parser = CablekitParser(
        prog="cablekit",
        description="Perceive cables for robot manipulation: interactive segmentation, "
        "grasp sampling, multi-view 3D shape, simulation.",
        epilog="Run 'cablekit COMMAND --help' for a command's options.",
    )
    parser.add_argument("--version", action="version", version=f"cablekit {__version__}")
    subparsers = parser.add_subparsers(
        dest="command", metavar="COMMAND", parser_class=CablekitParser
    )
    full = None if argv is None else chosen_command(argv)
    for name, module, summary in COMMANDS:
        if argv is None or name == full:
            importlib.import_module(f"cablekit.commands.{module}").register(subparsers)
        else:
            subparsers.add_parser(name, help=summary)
    _normalise_help(parser)
    return parser


#: ``(default X`` and ``(default=X`` in option help, written ``(default: X`` everywhere.
_DEFAULT_RE = re.compile(r"\(default[ =](?!:)")


def _normalise_help(parser: argparse.ArgumentParser) -> None:
    """Write every option's default as ``(default: X)`` and ``--out`` as ``--out DIR``.

    Each sub-command's parser is also recorded in the namespace it fills
    (``_parser``), so that an unknown option is reported by the innermost command.
    """
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in dict.fromkeys(action.choices.values()):
                sub.set_defaults(_parser=sub)
                _normalise_help(sub)
            continue
        if isinstance(action.help, str):
            action.help = _DEFAULT_RE.sub("(default: ", action.help)
        if "--out" in action.option_strings and action.metavar is None:
            action.metavar = "DIR"  # every --out is a folder unless its command says FILE
        if action.metavar is None and action.choices is None and action.nargs != 0:
            action.metavar = _metavar(action)


#: Value names of options whose command names none, by the value's type.
_METAVARS = {int: "N", float: "X", Path: "PATH"}


def _metavar(action: argparse.Action) -> str:
    """``N``, ``X``, ``PATH`` or ``VALUE`` for an option; the upper-case name of a positional."""
    if not action.option_strings:
        return action.dest.upper()
    return _METAVARS.get(action.type, "VALUE")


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
        argv = sys.argv[1:] if argv is None else list(argv)
        parser = build_parser(argv)
        args, unknown = parser.parse_known_args(argv)
        if unknown:  # named by the command they were given to, with its --help
            getattr(args, "_parser", parser).error(f"unrecognized arguments: {' '.join(unknown)}")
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
