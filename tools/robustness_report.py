"""Run the robustness case table and print the counts of each outcome.

Usage (from the repository root)::

    PYTHONPATH=$PWD MUJOCO_GL=egl python tools/robustness_report.py [--jobs 2] [--verbose]
    ... python tools/robustness_report.py --only replay   # the cases named replay-*
    PYTHONPATH=/other/checkout ... python tools/robustness_report.py   # another version's code

The cases are those of ``tests/test_robustness.py`` (``tests/robustness_cases.py``);
the code under test is whichever ``cablekit`` the Python path gives. Prints
one line per outcome (cases, clean errors, tracebacks, aborts, silent wrong
results, lost data, other) and, with ``--verbose``, every case that is not
clean with its reason.
"""

from __future__ import annotations

import argparse
import multiprocessing
import shutil
import sys
import tempfile
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from robustness_cases import OUTCOMES, all_cases, execute, is_root, judge, make_bases


def _run_named(name: str, bases, root: Path, timeout: float) -> tuple[str, str, str, str | None]:
    """:func:`_run_one` of the case called ``name`` (cases hold functions: found by name)."""
    case = next(c for c in all_cases() if c.name == name)
    return _run_one(case, bases, root, timeout)


def _run_one(case, bases, root: Path, timeout: float) -> tuple[str, str, str, str | None]:
    work = Path(tempfile.mkdtemp(prefix=f"{case.name}.", dir=root))
    try:
        run, kept = execute(case, bases, work / "work", always_subprocess=True, timeout=timeout)
        outcome, reason = judge(case, run, work / "work", kept)
    except Exception as exc:  # the harness itself failed on this case
        outcome, reason = "other", f"harness: {exc!r}"
    finally:
        for path in work.rglob("*"):  # read-only folders the case made
            if path.is_dir() and not path.is_symlink():
                path.chmod(0o755)
        shutil.rmtree(work, ignore_errors=True)
    return case.name, outcome, reason


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, default=2, help="cases run at once (default: 2)")
    parser.add_argument(
        "--timeout", type=float, default=120, help="seconds a case may run (default: 120)"
    )
    parser.add_argument("--verbose", action="store_true", help="list every case not clean")
    parser.add_argument(
        "--only", metavar="PREFIX", help="run only the cases whose name starts with PREFIX"
    )
    args = parser.parse_args(argv)
    import cablekit

    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="cablekit-robustness.") as tmp:
        root = Path(tmp)
        bases = make_bases(root / "bases")
        cases = [c for c in all_cases() if not (c.nonroot and is_root())]
        cases = [c for c in cases if args.only is None or c.name.startswith(args.only)]
        # Worker processes are spawned, not forked (a fork of a process that used OpenCV
        # threads can deadlock); risky cases run as subprocesses with a time limit.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(args.jobs, mp_context=context) as pool:
            futures = [pool.submit(_run_named, c.name, bases, root, args.timeout) for c in cases]
            rows = [f.result() for f in futures]
    counts = Counter(outcome for _, outcome, _ in rows)
    print(f"cablekit from {Path(cablekit.__file__).parent.parent}")
    print(f"cases                   {len(rows)}")
    labels = {
        "clean": "clean errors",
        "traceback": "tracebacks",
        "abort": "aborts",
        "silent": "silent wrong results",
        "lost data": "lost user data",
        "hang": "hangs (killed)",
        "other": "other (exit status, stderr lines, temporaries)",
    }
    for outcome in OUTCOMES:
        print(f"{labels[outcome]:<23} {counts.get(outcome, 0)}")
    if args.verbose:
        for name, outcome, reason in rows:
            if outcome != "clean":
                print(f"{outcome:<10} {name}: {reason}")
    print(f"({time.perf_counter() - start:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
