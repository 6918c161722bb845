"""Every command's help: quick to build, every option described, value names readable."""

from __future__ import annotations

import argparse
import importlib
import re

import pytest

from cablekit.cli import COMMANDS, build_parser, chosen_command, main


def _parsers(parser: argparse.ArgumentParser, prog: str = "cablekit"):
    """``(prog, parser)`` of every command and sub-command under ``parser``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield f"{prog} {name}", sub
                yield from _parsers(sub, f"{prog} {name}")


def test_every_option_has_a_description_and_a_readable_value_name():
    missing, automatic = [], []
    for prog, parser in _parsers(build_parser()):
        for action in parser._actions:
            if action.help is None and not isinstance(action, argparse._SubParsersAction):
                missing.append(f"{prog} {action.option_strings or action.dest}")
        # argparse's automatic value names are the option's name in capitals (REJECT_PX)
        automatic += [
            f"{prog} {w}" for w in re.findall(r"\b[A-Z]+_[A-Z_]+\b", parser.format_usage())
        ]
        automatic += [
            f"{prog} {w}" for w in re.findall(r"--[a-z-]+ VALUE\b", parser.format_usage())
        ]
    assert missing == []
    assert automatic == []
    reconstruct = dict(_parsers(build_parser()))["cablekit reconstruct"].format_usage()
    assert "[--reject-px X]" in reconstruct and "[--seed N]" in reconstruct


def test_the_command_table_matches_each_module():
    full = build_parser()
    subparsers = next(a for a in full._actions if isinstance(a, argparse._SubParsersAction))
    helps = {c.dest: c.help for c in subparsers._choices_actions}
    assert [name for name, _, _ in COMMANDS] == list(subparsers.choices)
    assert {name: summary for name, _, summary in COMMANDS} == helps
    for _, module, _ in COMMANDS:
        assert hasattr(importlib.import_module(f"cablekit.commands.{module}"), "register")


def test_only_the_named_command_is_built():
    assert chosen_command(["--version"]) is None
    assert chosen_command(["segment", "--help"]) == "segment"
    assert chosen_command(["import-bag", "B"]) == "import-bag"
    parser = build_parser(["info", "x"])
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert subparsers.choices["info"]._actions[-1].dest != "help"  # info's own options
    assert [a.dest for a in subparsers.choices["segment"]._actions] == ["help"]


def test_an_unknown_option_names_the_command_it_was_given_to(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["info", str(tmp_path), "--bogus"])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2
    assert err == [
        "cablekit info: error: unrecognized arguments: --bogus (see cablekit info --help)"
    ]
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "sequence", "--out", str(tmp_path / "s"), "--bogus", "1"])
    assert exc.value.code == 2
    assert "(see cablekit simulate sequence --help)" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


#: Libraries that no command's help or argument error may load (each costs 0.1-0.5 s).
HEAVY = ("scipy", "mujoco", "onnxruntime", "skimage", "matplotlib", "rosbags", "rerun", "torch")


@pytest.mark.parametrize("name", [name for name, _, _ in COMMANDS])
def test_a_commands_help_loads_no_heavy_library(name):
    import subprocess
    import sys

    code = (
        "import sys\nfrom cablekit.cli import build_parser\n"
        f"build_parser([{name!r}, '--help'])\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]", f"cablekit {name} --help imports {run.stdout.strip()}"
