"""Benchmark: start-up of the ``cablekit`` command (``--help`` and argument errors).

Each figure is the median wall time of a fresh ``cablekit ...`` process (the
console script of this environment), as a user meets it: ``cablekit --help``,
``cablekit CMD --help`` of every sub-command, and an argument error
(``cablekit segment --bogus``, exit status 2). The reference, measured in the
same run, is the eager start: a process that imports every command's module and
builds the whole parser, as ``cablekit --help`` did before the commands were
imported lazily. Target: each <= 0.5 s on a quiet machine (the issue's budget;
the verdict is measured / 0.5 s, so it moves with the load that the machine line
prints).

``--quick`` runs each process twice instead of seven times.

Run: ``.venv/bin/python benchmarks/bench_startup.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

from machine import Headline, add_arguments, machine_line, report

from cablekit.cli import COMMANDS

#: The start-up budget, seconds.
BUDGET_S = 0.5
#: A process that imports every command's module and builds the complete parser.
EAGER = "from cablekit.cli import build_parser; build_parser()"


def cablekit_script() -> list[str]:
    """The ``cablekit`` console script beside this Python, else ``python -m cablekit.cli``."""
    script = Path(sys.executable).with_name("cablekit")
    return [str(script)] if script.is_file() else [sys.executable, "-m", "cablekit.cli"]


def median_wall_s(argv: list[str], runs: int, status: int = 0) -> float:
    """Median wall time of ``runs`` fresh processes of ``argv``, seconds (checks the status)."""
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.run(argv, capture_output=True, text=True, check=False)
        times.append(time.perf_counter() - t0)
        if proc.returncode != status:
            raise SystemExit(f"{' '.join(argv)}: exit {proc.returncode}: {proc.stderr[-500:]}")
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    runs = 2 if args.quick else 7
    base = cablekit_script()
    eager = median_wall_s([sys.executable, "-c", EAGER], runs)
    rows = [("cablekit --help", median_wall_s([*base, "--help"], runs))]
    for name, _, _ in COMMANDS:
        rows.append((f"cablekit {name} --help", median_wall_s([*base, name, "--help"], runs)))
    error = median_wall_s([*base, "segment", "--bogus"], runs, status=2)
    rows.append(("cablekit segment --bogus (exit 2)", error))
    print(f"\n== start-up, median of {runs} fresh processes")
    print("| command | wall s | eager start / this |")
    print("|---|---|---|")
    for label, seconds in rows:
        print(f"| {label} | {seconds:.3f} | {eager / seconds:.1f}x |")
    print(f"| eager: import every command, build the whole parser | {eager:.3f} | 1.0x |")
    top = rows[0][1]
    slowest_label, slowest = max(rows[1:-1], key=lambda r: r[1])
    headlines = [
        Headline("start-up", "cablekit --help, wall time of a fresh process", f"{top:.3f} s",
                 BUDGET_S / top, "inside the 0.5 s budget", "<= 0.5 s", 1.0),
        Headline("start-up", f"slowest sub-command help ({slowest_label})", f"{slowest:.3f} s",
                 BUDGET_S / slowest, "inside the 0.5 s budget", "<= 0.5 s", 1.0),
        Headline("start-up", "argument error (cablekit segment --bogus)", f"{error:.3f} s",
                 BUDGET_S / error, "inside the 0.5 s budget", "<= 0.5 s", 1.0),
        Headline("start-up", "cablekit --help against the eager start", f"{top:.3f} s",
                 eager / top, "faster than importing every command"),
    ]  # fmt: skip
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
