"""The per-sequence segmentation jobs of an evaluation run, and the executor they run on.

Step 1 of the protocol of paper 000, Sec. V: every annotated sequence without a
current cache entry (:mod:`cablekit.evaluate.cache`) is segmented once (MSeg,
MCor and the no-gripper ablation in one pass). A job is a plain, picklable
:class:`SegmentTask` and a top-level function :func:`segment_one`, run through
an *executor*: any callable ``executor(fn, tasks, progress)`` that calls
``fn(task)`` for every task (in any order, on any machine) and returns the
results in task order, calling ``progress(1)`` each time a task finishes.
The default, :func:`local_executor`, is cablekit's one executor
(:func:`cablekit.executor.run_tasks`): in this process for one job, else
local worker processes, or a Ray cluster (``EvaluationOptions.ray``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from cablekit.errors import FormatError, InputError
from cablekit.evaluate.cache import (
    cache_is_current,
    evaluation_config,
    options_cache_dir,
    write_cached_result,
)
from cablekit.evaluate.options import EvaluationOptions

T = TypeVar("T")
R = TypeVar("R")

#: ``executor(fn, tasks, progress) -> results``: see the module docstring.
Executor = Callable[[Callable[[Any], Any], Sequence[Any], Callable[[int], None] | None], list]


@dataclass(frozen=True)
class SegmentTask:
    """One sequence to segment (picklable, for worker processes).

    Attributes
    ----------
    sequence_dir : Path
        The sequence folder (``motion_correlation_buffers/<sequence>``).
    out_path : Path
        Its cache entry (:func:`~cablekit.evaluate.cache.cache_dir`).
    options : EvaluationOptions
        Flow, depth, arm masks and photometric check.
    online : bool
        Segment in the online order (:func:`~cablekit.interactive.online.segment_sequence_online`).
    """

    sequence_dir: Path
    out_path: Path
    options: EvaluationOptions
    online: bool = False


def segment_one(task: SegmentTask) -> str:
    """Segment one sequence and write its cache entry; returns the sequence's name.

    Runs anywhere (a worker process, a cluster node): everything it needs is in ``task``.
    Its :class:`~cablekit.errors.InputError` and :class:`~cablekit.errors.FormatError`
    name the sequence.
    """
    from cablekit.flow import sequence_flow_estimator
    from cablekit.interactive.depth import metric_depth_for
    from cablekit.interactive.pipeline import segment_sequence
    from cablekit.io import read_sequence

    options = task.options
    name = Path(task.sequence_dir).name
    try:
        sequence = read_sequence(task.sequence_dir)
        flow = sequence_flow_estimator(options.flow, task.sequence_dir, sequence.metadata.crop)
        metric = metric_depth_for(sequence, options.depth)
        config = evaluation_config(options.arm_masks, options.photometric_max, options.fb_max)
        result = segment_sequence(sequence, flow, config, metric=metric, online=task.online)
    except (InputError, FormatError) as exc:
        if name in str(exc):
            raise
        raise type(exc)(f"sequence {name}: {exc}") from None
    result.flow = options.flow
    result.depth_mode = options.depth
    write_cached_result(task.out_path, result)
    return sequence.name


def serial_map(
    fn: Callable[[T], R], tasks: Sequence[T], progress: Callable[[int], None] | None = None
) -> list[R]:
    """The executor protocol in this process, one task after the other."""
    out = []
    for task in tasks:
        out.append(fn(task))
        if progress is not None:
            progress(1)
    return out


def local_executor(jobs: int = 1, ray: str | None = None) -> Executor:
    """The default executor: :func:`cablekit.executor.run_tasks` on ``jobs`` processes or Ray."""
    from cablekit.executor import ExecutorConfig, run_tasks

    config = ExecutorConfig(jobs=jobs, ray=ray)

    def run(
        fn: Callable[[T], R], tasks: Sequence[T], progress: Callable[[int], None] | None = None
    ) -> list[R]:
        return run_tasks(fn, tasks, config, progress)

    return run


def segment_missing(
    dataset,
    names: list[str],
    out_dir: Path,
    options: EvaluationOptions,
    executor: Executor | None = None,
    online: bool = False,
) -> int:
    """Segment every sequence of ``names`` without a current cache entry; returns how many ran.

    Parameters
    ----------
    dataset : CMCorDataset
    names : list of str
        Sequences to have in the cache.
    out_dir : Path
        The evaluation's output folder (the cache is under ``segmentation/``).
    options : EvaluationOptions
    executor : callable, optional
        ``executor(fn, tasks, progress)``; default :func:`local_executor` of ``options.jobs``.
    online : bool
        The online order, cached apart from the offline one (:func:`options_cache_dir`).
    """
    tasks = [
        SegmentTask(
            dataset.sequence_dir(n), options_cache_dir(out_dir, options, n, online), options, online
        )
        for n in names
    ]
    todo = [t for t in tasks if not cache_is_current(t.out_path, options, online)]
    if not todo:
        return 0
    from tqdm import tqdm

    run = executor if executor is not None else local_executor(options.jobs, options.ray)
    with tqdm(
        total=len(todo),
        unit="seq",
        desc=f"segment ({options.flow}{', online' if online else ''})",
        disable=not options.progress,
        dynamic_ncols=True,
    ) as bar:
        run(segment_one, todo, bar.update)
    return len(todo)
