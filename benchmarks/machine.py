"""What every benchmark shares: the machine line, ``--quick`` / ``--json`` and headline rows.

A benchmark prints :func:`machine_line` first, then its tables, then its
headline figures (:class:`Headline`): each an absolute figure beside a ratio
measured in the same run (against the plain-numpy oracle, a reference variant,
the ridge filters or the camera's frame interval) and a verdict that rests on
the ratio alone, because absolute times move with the machine and its load.
``--json FILE`` also writes the headline rows for ``benchmarks/write_results.py``,
which puts them into ``docs/results.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

#: The camera's frame interval at 15 frames/s, ms: the budget of one pipeline frame.
FRAME_INTERVAL_MS = 1000.0 / 15.0


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what :mod:`platform` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine_line() -> str:
    """One line naming the machine: cores, load average (1, 5, 15 min), CPU, library versions.

    Examples
    --------
    >>> machine_line().startswith("machine: ")
    True
    """
    import cv2
    import numpy as np

    load = " ".join(f"{v:.2f}" for v in os.getloadavg())
    return (
        f"machine: {os.cpu_count()} cores, load average {load}, CPU {cpu_model()}, "
        f"Python {platform.python_version()}, numpy {np.__version__}, OpenCV {cv2.__version__}"
    )


def verdict(ratio: float | None, target_ratio: float | None) -> str:
    """``"met"`` / ``"NOT met"`` from the ratio against its target, ``"no target"`` without one.

    Examples
    --------
    >>> verdict(22.0, 20.0), verdict(0.8, 1.0), verdict(3.0, None)
    ('met', 'NOT met', 'no target')
    """
    if target_ratio is None or ratio is None:
        return "no target"
    return "met" if ratio >= target_ratio else "NOT met"


@dataclass
class Headline:
    """One headline figure of a benchmark.

    Parameters
    ----------
    area : str
        The row group of ``docs/results.md`` (``"correlation"``, ``"pipeline, ROI"``, ...).
    figure : str
        What was measured, e.g. ``"MCor correlation stage, 1280x720 frame, one core"``.
    value : str
        The absolute figure with its unit, e.g. ``"3.30 ms/frame"``.
    ratio : float or None
        The ratio measured in the same run, larger is better.
    reference : str
        What the ratio is against, read after ``"<ratio>x "``, e.g.
        ``"faster than the original online variant"`` or ``"the camera rate"``.
    target : str
        The target in words (DESIGN.md's, as a ratio), ``"none set"`` without one.
    target_ratio : float or None
        The smallest ratio that meets the target.
    """

    area: str
    figure: str
    value: str
    ratio: float | None
    reference: str
    target: str = "none set"
    target_ratio: float | None = None

    @property
    def verdict(self) -> str:
        return verdict(self.ratio, self.target_ratio)

    def line(self) -> str:
        """The printed form: figure, absolute value, ratio, target, verdict."""
        ratio = "" if self.ratio is None else f" = {self.ratio:.2f}x {self.reference}"
        return f"{self.figure}: {self.value}{ratio}; target {self.target}: {self.verdict}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--quick`` (the real code path on a tiny input, seconds) and ``--json FILE``."""
    parser.add_argument(
        "--quick", action="store_true", help="the same code path on a tiny input (seconds)"
    )
    parser.add_argument(
        "--json", type=Path, default=None, metavar="FILE", help="also write the headline rows here"
    )


def command_line() -> str:
    """This run's command as a user types it (``--json FILE`` left out)."""
    argv, out, skip = sys.argv[1:], [], False
    for a in argv:
        if skip:
            skip = False
        elif a == "--json":
            skip = True
        elif not a.startswith("--json="):
            out.append(a)
    script = Path(sys.argv[0])
    try:
        script = script.resolve().relative_to(Path.cwd())
    except ValueError:
        pass
    python = "python"
    try:
        python = str(Path(sys.executable).relative_to(Path.cwd()))
    except ValueError:
        pass
    words = [python, str(script), *out]
    env = f"MUJOCO_GL={os.environ['MUJOCO_GL']} " if os.environ.get("MUJOCO_GL") else ""
    return env + " ".join(shlex.quote(w) for w in words)


def report(headlines: list[Headline], args: argparse.Namespace, machine: str) -> None:
    """Print the headline figures; with ``--json`` write them with the machine and command."""
    print("\n== headline figures (verdicts rest on the ratios)")
    for h in headlines:
        print(f"  {h.line()}")
    if getattr(args, "json", None) is None:
        return
    doc = {
        "benchmark": Path(sys.argv[0]).stem,
        "command": command_line(),
        "quick": bool(getattr(args, "quick", False)),
        "machine": machine,
        "rows": [{**asdict(h), "verdict": h.verdict} for h in headlines],
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=1) + "\n")
