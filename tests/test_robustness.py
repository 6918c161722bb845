"""Robustness harness: every command on malformed inputs, bad options, existing outputs, Ctrl-C.

Each case of :mod:`robustness_cases` must give its expected exit status (2 for
bad input, 130 for SIGINT, 141 for a closed pipe, 0 plus a warning for unusable
actions), at most 2 lines on stderr, no traceback, no abort, and keep every
user file. The slow cases (signals to a dataset's workers, SIGKILL and a rerun:
tens of seconds) run with ``CABLEKIT_SLOW_CASES=1`` and in
``tools/robustness_report.py``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from robustness_cases import Bases, all_cases, execute, is_root, judge, make_bases

CASES = all_cases()


def _param(case):
    return pytest.param(case, id=case.name)


@pytest.fixture(scope="session")
def bases(tmp_path_factory) -> Bases:
    return make_bases(tmp_path_factory.mktemp("robustness_bases"))


def test_case_names_are_unique():
    names = [c.name for c in CASES]
    assert len(names) == len(set(names))
    assert len(names) > 150


@pytest.mark.parametrize("case", [_param(c) for c in CASES])
def test_robustness_case(case, bases, tmp_path):
    if case.nonroot and is_root():
        pytest.skip("root may write into read-only folders")
    if case.slow and os.environ.get("CABLEKIT_SLOW_CASES") != "1":
        pytest.skip("slow case: CABLEKIT_SLOW_CASES=1 or tools/robustness_report.py runs it")
    run, kept = execute(case, bases, tmp_path / "work")
    outcome, reason = judge(case, run, tmp_path / "work", kept)
    assert outcome == "clean", f"{outcome}: {reason}\n{run.stderr[-2000:]}"
