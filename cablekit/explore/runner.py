"""Exploring many cables into one dataset folder, resumable, through the executor (Sec. V-B).

:func:`explore` claims the output folder, reuses the cables whose record was
written with the same configuration, runs the others through
:func:`cablekit.executor.run_tasks` (one :class:`CableTask` per cable, in this
process or in worker processes / on a Ray cluster) and writes
``multigrasp_sequences.json``, the grouping of Table VIII.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from cablekit.executor import ExecutorConfig, run_tasks
from cablekit.explore.config import ExploreConfig
from cablekit.explore.loop import explore_cable
from cablekit.explore.names import EXPLORATION_DIR, EXPLORATION_KIND
from cablekit.explore.records import CableExploration, CablePaths, load_cable_record
from cablekit.io import MULTIGRASP_FILE, write_multigrasp
from cablekit.io.outputs import claim_output_folder


def is_exploration_output(path: Path) -> bool:
    """Whether ``path`` is an exploration output written before output markers existed."""
    return (Path(path) / EXPLORATION_DIR).is_dir()


@dataclass(frozen=True)
class CableTask:
    """One cable to explore (picklable, for the executor's workers)."""

    root: Path
    index: int
    config: ExploreConfig


def explore_cable_task(task: CableTask) -> CableExploration:
    """:func:`explore_cable` of one :class:`CableTask` (the executor's top-level function)."""
    return explore_cable(task.root, task.index, task.config)


def explore(
    root: Path,
    config: ExploreConfig,
    progress: Callable[[int, str], None] | None = None,
    resume: bool = True,
    executor: ExecutorConfig | None = None,
) -> list[CableExploration]:
    """Explore ``config.cables`` cables into a dataset folder; write ``multigrasp_sequences.json``.

    Parameters
    ----------
    root : Path
        Output dataset root: missing, empty or an earlier exploration (anything else is
        refused with :class:`~cablekit.errors.InputError` before any work).
    config : ExploreConfig
    progress : callable, optional
        ``progress(cables_done, message)``.
    resume : bool
        Reuse cables whose record exists with the same configuration.
    executor : ExecutorConfig, optional
        Where the cables run (:func:`cablekit.executor.run_tasks`): default, one after
        the other in this process. Each cable's scene and choices depend only on
        ``config.seed`` and its index, so the records are the same wherever they run.

    Returns
    -------
    list of CableExploration, in cable order.
    """
    root = claim_output_folder(Path(root), EXPLORATION_KIND, "--out", is_exploration_output)
    (root / EXPLORATION_DIR).mkdir(parents=True, exist_ok=True)
    fingerprint = config.fingerprint()
    records: list[CableExploration | None] = [None] * config.cables
    for i in range(config.cables):
        path = CablePaths(root, f"cable{i:03d}").record
        if resume and path.is_file():
            old = load_cable_record(path)
            if old.config == fingerprint:
                records[i] = old
    todo = [i for i, r in enumerate(records) if r is None]
    done = config.cables - len(todo)
    if progress is not None and done:
        progress(done, f"{done} cables resumed")

    def finished(n: int) -> None:
        nonlocal done
        done += n
        if progress is not None:
            progress(done, f"{done} of {config.cables} cables explored")

    tasks = [CableTask(root, i, config) for i in todo]
    for i, record in zip(
        todo, run_tasks(explore_cable_task, tasks, executor, finished), strict=True
    ):
        records[i] = record
    explored = [r for r in records if r is not None]
    write_multigrasp(root / MULTIGRASP_FILE, [r.sequences for r in explored])
    return explored
