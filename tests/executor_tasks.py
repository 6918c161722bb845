"""Top-level task functions for the executor tests (importable by worker processes)."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

from cablekit.errors import InputError


def square(x: int) -> int:
    return x * x


def fail_on_three(x: int) -> int:
    if x == 3:
        raise InputError("task 3: refused on purpose")
    return x


@dataclass(frozen=True)
class SlowTask:
    """Write ``pid_<index>_<pid>`` on start, wait up to ``seconds`` for ``<folder>/go``,
    then write ``done_<index>`` (through a temporary name) holding ``index * 7``."""

    folder: str
    index: int
    seconds: float


def slow_task(task: SlowTask) -> int:
    folder = Path(task.folder)
    name = f"pid_{task.index}_{os.getpid()}"
    (folder / f".{name}.tmp").write_text(str(os.getpid()))
    os.replace(folder / f".{name}.tmp", folder / name)  # readers never see it empty
    end = time.monotonic() + task.seconds
    while time.monotonic() < end and not (folder / "go").exists():
        time.sleep(0.05)
    tmp = folder / f".done_{task.index}.{os.getpid()}.tmp"
    tmp.write_text(str(task.index * 7))
    os.replace(tmp, folder / f"done_{task.index}")
    return task.index * 7


def worker_pids(folder: Path, index: int | None = None) -> list[int]:
    """Pids that started task ``index`` (any task when None), in start order."""
    pattern = "pid_*" if index is None else f"pid_{index}_*"
    files = sorted(Path(folder).glob(pattern), key=lambda p: p.stat().st_mtime_ns)
    return [int(p.read_text()) for p in files]


def is_alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie counts as dead)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state not in ("Z", "X")


def wait_for(condition, timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return bool(condition())


def die_on_two(x: int) -> int:
    """Kill the worker process running task 2 (as the OOM killer would)."""
    if x == 2:
        os.kill(os.getpid(), 9)
    time.sleep(0.2)
    return x


def default_sigint() -> None:
    """``preexec_fn`` for a child that must see Ctrl-C: pytest-xdist workers ignore SIGINT and
    an ignored signal stays ignored across exec."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
