"""The executor with local processes: order, errors, orphans, Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from executor_tasks import (
    SlowTask,
    default_sigint,
    die_on_two,
    fail_on_three,
    is_alive,
    slow_task,
    square,
    wait_for,
    worker_pids,
)

from cablekit.errors import InputError, MissingDependencyError
from cablekit.executor import ExecutorConfig, ExecutorError, run_tasks

TESTS = Path(__file__).parent


def test_results_in_task_order_with_progress():
    ticks = []
    for config in (ExecutorConfig(), ExecutorConfig(jobs=2)):
        ticks.clear()
        assert run_tasks(square, [5, -3, 0, 7, 2], config, ticks.append) == [25, 9, 0, 49, 4]
        assert ticks == [1] * 5
    assert run_tasks(square, [], ExecutorConfig(jobs=2)) == []


def test_task_error_reaches_the_caller_with_its_message():
    for config in (ExecutorConfig(), ExecutorConfig(jobs=2)):
        with pytest.raises(InputError, match=r"^task 3: refused on purpose$"):
            run_tasks(fail_on_three, [1, 2, 3, 4], config)


def test_bad_settings_and_missing_ray(monkeypatch):
    with pytest.raises(InputError, match="--jobs"):
        ExecutorConfig(jobs=0)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(MissingDependencyError, match=r"pip install 'cablekit\[ray\]'"):
        run_tasks(square, [1], ExecutorConfig(ray=""))


def _driver(tmp_path: Path, tasks: int, seconds: float) -> subprocess.Popen:
    """A parent process running ``tasks`` slow tasks on 2 local workers."""
    script = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(TESTS)!r})
        from executor_tasks import SlowTask, slow_task
        from cablekit.executor import ExecutorConfig, run_tasks
        tasks = [SlowTask({str(tmp_path)!r}, i, {seconds}) for i in range({tasks})]
        try:
            run_tasks(slow_task, tasks, ExecutorConfig(jobs=2, parent_poll=0.2))
        except KeyboardInterrupt:
            print("interrupted", file=sys.stderr)
            sys.exit(130)
    """)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    return subprocess.Popen(
        [sys.executable, "-c", script],
        env=env,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
    )


def test_killed_parent_leaves_no_orphan_workers(tmp_path):
    proc = _driver(tmp_path, tasks=6, seconds=60)
    try:
        assert wait_for(lambda: len(worker_pids(tmp_path)) == 2, 60)
        workers = worker_pids(tmp_path)
        assert all(is_alive(pid) for pid in workers)
        proc.kill()
        proc.wait(10)
        # the workers die with their parent instead of running the queued tasks
        assert wait_for(lambda: not any(is_alive(pid) for pid in workers), 15)
        time.sleep(0.5)
        assert len(worker_pids(tmp_path)) == 2 and not list(tmp_path.glob("done_*"))
    finally:
        proc.kill()


def test_ctrl_c_cancels_queued_tasks_at_once(tmp_path):
    proc = _driver(tmp_path, tasks=8, seconds=120)
    try:
        assert wait_for(lambda: len(worker_pids(tmp_path)) == 2, 60)
        workers = worker_pids(tmp_path)
        start = time.monotonic()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(60) == 130
        # at once: not after the running tasks (120 s) nor the queued ones (3 x 120 s);
        # about 1 s on an idle machine, the bound leaves room for a loaded one
        assert time.monotonic() - start < 20
        assert proc.stderr.read().strip().splitlines() == ["interrupted"]
        assert wait_for(lambda: not any(is_alive(pid) for pid in workers), 15)
        assert len(worker_pids(tmp_path)) == 2 and not list(tmp_path.glob("done_*"))
    finally:
        proc.kill()


def test_slow_task_runs_locally(tmp_path):
    (tmp_path / "go").touch()
    tasks = [SlowTask(str(tmp_path), i, 5) for i in range(3)]
    assert run_tasks(slow_task, tasks, ExecutorConfig(jobs=2)) == [0, 7, 14]
    assert sorted(p.name for p in tmp_path.glob("done_*")) == ["done_0", "done_1", "done_2"]


def test_dead_local_worker_and_unreachable_ray_are_one_line_errors():
    with pytest.raises(ExecutorError, match="a worker process died"):
        run_tasks(die_on_two, [0, 1, 2, 3, 4], ExecutorConfig(jobs=2))
    pytest.importorskip("ray")
    with pytest.raises(ExecutorError, match=r"^--ray 127\.0\.0\.1:1: no Ray cluster answers"):
        run_tasks(square, [1], ExecutorConfig(ray="127.0.0.1:1"))
