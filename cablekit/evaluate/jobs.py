"""The per-sequence segmentation jobs of an evaluation run, and the executor they run on.

Step 1 of the protocol of paper 000, Sec. V: every annotated sequence without a
current cache entry (:mod:`cablekit.evaluate.cache`) is segmented once (MSeg,
MCor and the no-gripper ablation in one pass). A job is a plain, picklable
:class:`SegmentTask` and a top-level function :func:`segment_one`, run through
an *executor*: any callable ``executor(fn, tasks, progress)`` that calls
``fn(task)`` for every task (in any order, on any machine) and returns the
results in task order, calling ``progress(i)`` once as task ``i`` finishes.
:func:`local_executor` is the default: in this process for one job, else a
pool of ``spawn`` processes. A shared executor (local processes or a Ray
cluster) can be passed to :func:`segment_missing` or
:func:`~cablekit.evaluate.run_evaluation` unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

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
    """

    sequence_dir: Path
    out_path: Path
    options: EvaluationOptions


def segment_one(task: SegmentTask) -> str:
    """Segment one sequence and write its cache entry; returns the sequence's name.

    Runs anywhere (a worker process, a cluster node): everything it needs is in ``task``.
    Its :class:`~cablekit.errors.InputError` and :class:`~cablekit.errors.FormatError`
    name the sequence.
    """
    from cablekit.flow import sequence_flow_estimator
    from cablekit.interactive.pipeline import metric_depth_for, segment_sequence
    from cablekit.io import read_sequence

    options = task.options
    name = Path(task.sequence_dir).name
    try:
        sequence = read_sequence(task.sequence_dir)
        flow = sequence_flow_estimator(options.flow, task.sequence_dir, sequence.metadata.crop)
        metric = metric_depth_for(sequence, options.depth)
        config = evaluation_config(options.arm_masks, options.photometric_max, options.fb_max)
        result = segment_sequence(sequence, flow, config, metric=metric)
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
    for i, task in enumerate(tasks):
        out.append(fn(task))
        if progress is not None:
            progress(i)
    return out


def local_executor(jobs: int = 1) -> Executor:
    """The default executor: :func:`serial_map` for one job, else ``jobs`` spawned processes."""
    if jobs <= 1:
        return serial_map

    def process_map(
        fn: Callable[[T], R], tasks: Sequence[T], progress: Callable[[int], None] | None = None
    ) -> list[R]:
        import multiprocessing

        results: list[Any] = [None] * len(tasks)
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
            pending = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
            for f in as_completed(pending):
                results[pending[f]] = f.result()
                if progress is not None:
                    progress(pending[f])
        return results

    return process_map


def frames_to_process(sequence_dir: Path) -> int:
    """Images a sequence's segmentation reads: its action images and the target (progress)."""
    from cablekit.io import parse_actions_file

    actions = parse_actions_file(Path(sequence_dir) / "actions_gripper.json").actions
    return int(np.count_nonzero(actions >= 0)) + 1


def segment_missing(
    dataset,
    names: list[str],
    out_dir: Path,
    options: EvaluationOptions,
    executor: Executor | None = None,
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
    """
    tasks = [
        SegmentTask(dataset.sequence_dir(n), options_cache_dir(out_dir, options, n), options)
        for n in names
    ]
    todo = [t for t in tasks if not cache_is_current(t.out_path, options)]
    if not todo:
        return 0
    from tqdm import tqdm

    weights = [frames_to_process(t.sequence_dir) for t in todo]
    run = executor if executor is not None else local_executor(options.jobs)
    with tqdm(
        total=sum(weights),
        unit="img",
        desc=f"segment ({options.flow})",
        disable=not options.progress,
        dynamic_ncols=True,
    ) as bar:
        run(segment_one, todo, lambda i: bar.update(weights[i]))
    return len(todo)
