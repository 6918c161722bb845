"""The one executor behind dataset-scale jobs: local processes, or a Ray cluster.

A job is a list of picklable tasks and a top-level function ``fn(task)``;
:func:`run_tasks` returns ``[fn(task) for task in tasks]``, in task order,
whatever ran where. Three back ends, chosen by :class:`ExecutorConfig`:

- ``jobs=1`` (default): in this process, one task after the other;
- ``jobs=N``: ``N`` local worker processes (``spawn``), nothing to install.
  Workers die with their parent (``PR_SET_PDEATHSIG`` on Linux plus a
  parent-pid watch), ignore Ctrl-C (the parent handles it), and on an
  interrupt the queued tasks are cancelled and the running workers stopped at
  once;
- ``ray=ADDRESS``: the tasks as Ray tasks (``ray.init(address=ADDRESS)``;
  ``ray=""`` starts a local instance, or joins the one already initialised in
  this process). Ray re-runs a task whose worker died (``max_retries``).

Tasks must write their results only through temporary names that are
renamed into place (as every cablekit writer does), so a killed or re-run
task never leaves a half-written result, and the outputs are the same bytes
whatever back end ran them. A task's :class:`~cablekit.errors.CablekitError`
is raised in the caller with its one-line message.

Example
-------
>>> run_tasks(abs, [-2, 3, -5], ExecutorConfig(jobs=2))   # doctest: +SKIP
[2, 3, 5]
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from cablekit.errors import CablekitError, InputError, MissingDependencyError

#: ``prctl`` option that sends the calling process a signal when its parent dies (Linux).
PR_SET_PDEATHSIG = 1


class ExecutorError(CablekitError):
    """A worker died or the cluster failed; a rerun resumes where this one stopped."""


@dataclass(frozen=True)
class ExecutorConfig:
    """Where dataset-scale tasks run.

    Parameters
    ----------
    jobs : int
        Local worker processes (1 = in this process). Ignored with ``ray``.
    ray : str or None
        ``None``: local processes. Otherwise the Ray cluster address
        (``"host:port"`` or ``"auto"``); ``""`` = a local Ray instance (or the
        one this process already initialised).
    max_retries : int
        Ray re-runs of a task whose worker died.
    parent_poll : float
        Seconds between a local worker's checks that its parent is alive.
    """

    jobs: int = 1
    ray: str | None = None
    max_retries: int = 3
    parent_poll: float = 0.5

    def __post_init__(self) -> None:
        if self.jobs < 1:
            raise InputError(f"--jobs: expected >= 1, got {self.jobs}")
        if self.max_retries < 0:
            raise InputError(f"max_retries: expected >= 0, got {self.max_retries}")

    def describe(self) -> str:
        """A few words for messages: ``"2 processes"``, ``"Ray (local)"``."""
        if self.ray is not None:
            return f"Ray ({self.ray or 'local'})"
        return "1 process" if self.jobs == 1 else f"{self.jobs} processes"


@dataclass(frozen=True)
class _Failure:
    """A task's :class:`CablekitError`, sent back as a value (Ray would wrap it in a traceback)."""

    error: CablekitError


def _call(fn: Callable[[Any], Any], task: Any) -> Any:
    """Run one task; a CablekitError comes back as a :class:`_Failure` value."""
    try:
        return fn(task)
    except CablekitError as exc:
        return _Failure(exc)


def _unwrap(value: Any) -> Any:
    if isinstance(value, _Failure):
        raise value.error
    return value


# --- in this process ------------------------------------------------------------------------


def _run_serial(fn, tasks, progress) -> list:
    out = []
    for task in tasks:
        out.append(fn(task))
        progress(1)
    return out


# --- local processes ------------------------------------------------------------------------


def die_with_parent(parent_pid: int, poll: float = 0.5) -> None:
    """Make this (worker) process exit when ``parent_pid`` is gone.

    ``PR_SET_PDEATHSIG`` = SIGKILL where ``prctl`` exists (Linux), and a
    daemon thread that exits the process once the parent pid changes (the
    process was re-parented), for other systems and for the race before the
    ``prctl`` call. Ctrl-C is ignored: the parent handles it and stops us.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL))
        except (OSError, AttributeError):  # no libc prctl: the watch below still works
            pass
    if os.getppid() != parent_pid:
        os._exit(1)

    def watch() -> None:
        while True:
            threading.Event().wait(poll)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="cablekit-parent-watch", daemon=True).start()


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Cancel queued tasks and kill the running workers now (they write only temporaries)."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(timeout=5)


def _run_processes(fn, tasks, config: ExecutorConfig, progress) -> list:
    import multiprocessing

    results: list = [None] * len(tasks)
    _quiet_resource_tracker()
    pool = ProcessPoolExecutor(
        min(config.jobs, len(tasks)),
        mp_context=multiprocessing.get_context("spawn"),
        initializer=die_with_parent,
        initargs=(os.getpid(), config.parent_poll),
    )
    try:
        index: dict[Future, int] = {pool.submit(_call, fn, t): i for i, t in enumerate(tasks)}
        pending = set(index)
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                results[index[future]] = _unwrap(future.result())
                progress(1)
    except BrokenProcessPool:
        _stop_workers(pool)
        raise ExecutorError(
            "a worker process died (killed, or out of memory); rerun to resume"
        ) from None
    except BaseException:
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)
    return results


# --- Ray --------------------------------------------------------------------------------------


def import_ray():
    """The ``ray`` module, or :class:`MissingDependencyError` saying what to install."""
    try:
        import ray
    except ImportError:
        raise MissingDependencyError("--ray needs Ray: pip install 'cablekit[ray]'") from None
    return ray


def check_ray_address(address: str, timeout: float = 5.0) -> None:
    """Fail fast when nothing listens at ``HOST:PORT`` (Ray itself retries for minutes)."""
    host, sep, port = address.rpartition(":")
    if not sep or not port.isdigit():
        return  # "auto", "ray://..." or a name Ray resolves itself
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ExecutorError(
            f"--ray {address}: no Ray cluster answers there ({exc.strerror or exc})"
        ) from None


def _connect_ray(ray, address: str) -> bool:
    """Initialise Ray for ``address`` unless it already is; returns whether we did."""
    if ray.is_initialized():
        return False
    if address:
        check_ray_address(address)
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    except (ConnectionError, RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ExecutorError(f"--ray {address}: cannot connect ({first})") from None
    return True


def _cancel_ray_tasks(ray, refs: list, timeout: float = 10.0) -> None:
    """Cancel queued and kill running tasks, and wait (bounded) until they have stopped.

    Waiting matters for resuming: a rerun must not find a cancelled task still
    writing its result. Only unfinished tasks are cancelled: cancelling a task
    whose result is arriving races with Ray's completion callback, which can
    abort the driver (a RAY_CHECK in ``TaskManager::CompletePendingTask``, seen
    with Ray 2.61 under load).
    """
    try:
        _, unfinished = ray.wait(refs, num_returns=len(refs), timeout=0)
    except Exception:  # the cluster is gone: nothing runs any more
        return
    for ref in unfinished:
        try:
            ray.cancel(ref, force=True)
        except Exception:  # already finished, or the cluster is gone
            pass
    try:
        ray.wait(refs, num_returns=len(refs), timeout=timeout)
    except Exception:  # the cluster is gone: nothing runs any more
        pass


def _run_ray(fn, tasks, config: ExecutorConfig, progress) -> list:
    ray = import_ray()
    started = _connect_ray(ray, config.ray or "")
    remote = ray.remote(_call).options(max_retries=config.max_retries, retry_exceptions=False)
    refs: list = []
    try:
        refs = [remote.remote(fn, task) for task in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list = [None] * len(tasks)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                    raise ExecutorError(
                        f"Ray task {index[ref]} failed after {config.max_retries} retries "
                        f"({type(exc).__name__}: {first}); rerun to resume"
                    ) from None
                results[index[ref]] = _unwrap(value)
                progress(1)
        return results
    except BaseException:
        _cancel_ray_tasks(ray, refs)
        raise
    finally:
        if started:
            ray.shutdown()


# --- the entry point --------------------------------------------------------------------------


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    config: ExecutorConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> list:
    """Run ``fn`` on every task; results in task order.

    Parameters
    ----------
    fn : callable
        A top-level (importable, picklable) function of one task; with Ray
        every worker must have the same cablekit installed.
    tasks : sequence
        Picklable task descriptions (e.g. dataclasses).
    config : ExecutorConfig
        Local processes (default: in this process) or Ray.
    progress : callable or None
        Called with ``1`` in the caller each time a task has finished
        (anywhere in the cluster), e.g. ``tqdm.update``.

    Returns
    -------
    list
        ``[fn(task) for task in tasks]``.

    Raises
    ------
    CablekitError
        A task's own error (the first one to finish), or :class:`ExecutorError`
        when a worker died (local) or a task failed past its retries (Ray).
    KeyboardInterrupt
        After cancelling what was queued and stopping what was running.
    """
    config = config or ExecutorConfig()
    tasks = list(tasks)
    progress = progress or (lambda n: None)
    if not tasks:
        return []
    if config.ray is not None:
        return _run_ray(fn, tasks, config, progress)
    with terminate_as_exit():
        if config.jobs == 1:
            return _run_serial(fn, tasks, progress)
        return _run_processes(fn, tasks, config, progress)


@contextlib.contextmanager
def terminate_as_exit() -> Iterator[None]:
    """Turn SIGTERM into ``SystemExit(143)`` in this block (main thread only).

    So a terminated run unwinds like an interrupted one: the workers are
    stopped and the callers' clean-ups (temporary folders) run before the exit.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL if previous is None else previous)


#: ``-W`` option given to multiprocessing's resource tracker: when this process is
#: killed its tracker would print a "leaked semaphore objects" warning as the first
#: line on stderr (the semaphores are released by the tracker either way).
TRACKER_WARNING_FILTER = "ignore:resource_tracker:UserWarning"


def _quiet_resource_tracker() -> None:
    """Have the resource tracker (started with the pool) ignore its leak warning."""
    if TRACKER_WARNING_FILTER not in sys.warnoptions:
        sys.warnoptions.append(TRACKER_WARNING_FILTER)
