"""The executor on a real Ray instance on the loopback (started once for this module).

A worker killed mid-task is retried and the result is complete; a driver
interrupted with Ctrl-C stops, the rerun resumes, and the dataset simulated
through Ray is byte-identical to the local run.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from executor_tasks import (
    SlowTask,
    default_sigint,
    is_alive,
    slow_task,
    wait_for,
    worker_pids,
)

from cablekit.executor import ExecutorConfig, run_tasks
from cablekit.io import BUFFERS_DIR, is_complete_sequence
from cablekit.sim.dataset import DatasetConfig, dataset_jobs, simulate_dataset
from cablekit.sim.interaction import InteractionConfig
from cablekit.sim.scene import SceneConfig
from cablekit.sim.writer import GroundTruthConfig

ray = pytest.importorskip("ray")

#: The dataset of these tests, in options and as a config (64x48, 68 images a sequence).
OPTIONS = [
    "--validation", "1", "--test", "2", "--seed", "5", "--width", "64", "--height", "48",
    "--frames-per-period", "4", "--flow-every", "8",
]  # fmt: skip
CONFIG = DatasetConfig(
    validation=1,
    test=2,
    seed=5,
    scene=SceneConfig(width=64, height=48, texture_size=(256, 192)),
    interaction=InteractionConfig(frames_per_period=4),
    ground_truth=GroundTruthConfig(flow_every=8),
)


@pytest.fixture(scope="module")
def cluster():
    """A 2-CPU Ray instance bound to 127.0.0.1; yields its address."""
    tests = str(Path(__file__).parent)
    old = os.environ.get("PYTHONPATH")
    # workers import the task functions of these tests, and this cablekit
    os.environ["PYTHONPATH"] = os.pathsep.join([tests, *sys.path])
    for attempt in range(3):  # Ray gives a node 30 s to start: on a loaded machine, retry
        try:
            ray.init(
                num_cpus=2,
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                object_store_memory=80 * 1024 * 1024,
                log_to_driver=False,
            )
            break
        except Exception as exc:
            ray.shutdown()
            if attempt == 2 or "timed out during startup" not in str(exc):
                raise
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


@pytest.fixture(scope="module")
def local_dataset(tmp_path_factory):
    """The reference: the dataset simulated by 2 local processes."""
    root = tmp_path_factory.mktemp("local") / "sim"
    simulate_dataset(root, CONFIG, ExecutorConfig(jobs=2))
    return root


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


def test_cli_options_match_the_config(tmp_path):
    from cablekit.commands.simulate import _image_scene  # the command's scene for --width

    assert _image_scene(64, 48) == CONFIG.scene


def test_killed_worker_is_retried_and_the_result_complete(cluster, tmp_path):
    tasks = [SlowTask(str(tmp_path), i, 30) for i in range(3)]
    out: dict = {}

    def drive():
        try:
            out["results"] = run_tasks(slow_task, tasks, ExecutorConfig(ray="", max_retries=2))
        except BaseException as exc:  # reported below
            out["error"] = exc

    driver = threading.Thread(target=drive)
    driver.start()
    try:
        assert wait_for(lambda: worker_pids(tmp_path, 0), 60)
        victim = worker_pids(tmp_path, 0)[0]  # os.getpid() as the Ray task reported it
        os.kill(victim, signal.SIGKILL)
        assert wait_for(lambda: not is_alive(victim), 10)
        assert not (tmp_path / "done_0").exists()
    finally:
        (tmp_path / "go").touch()  # the tasks may finish now; Ray starts task 0 again
        driver.join(60)
    assert "error" not in out, out.get("error")
    assert out["results"] == [0, 7, 14]
    assert len(worker_pids(tmp_path, 0)) == 2 and worker_pids(tmp_path, 0)[1] != victim
    assert [(tmp_path / f"done_{i}").read_text() for i in range(3)] == ["0", "7", "14"]
    assert not list(tmp_path.glob(".done_*"))


def test_interrupted_driver_then_the_rerun_resumes(cluster, local_dataset, tmp_path):
    root = tmp_path / "sim"
    args = ["simulate", "dataset", "--out", str(root), *OPTIONS]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    cmd = [sys.executable, "-m", "cablekit.cli", *args, "--ray", cluster]
    proc = subprocess.Popen(
        cmd, env=env, stderr=subprocess.PIPE, text=True, preexec_fn=default_sigint
    )
    names = [job.name for job in dataset_jobs(CONFIG)]

    def finished() -> int:
        return sum(is_complete_sequence(root / BUFFERS_DIR / n) for n in names)

    try:
        assert wait_for(lambda: finished() >= 1, 400)  # ~20 s on an idle machine
        proc.send_signal(signal.SIGINT)
        assert proc.wait(30) == 130
    finally:
        proc.kill()
    assert "interrupted" in proc.stderr.read()
    done = finished()
    assert 1 <= done < 3
    # the rerun (in this process, on the same cluster) skips what is complete and redoes the
    # rest; the whole dataset, simulated through Ray, is byte-identical to the local run
    ticks = []
    simulate_dataset(root, CONFIG, ExecutorConfig(ray=cluster), ticks.append)
    assert len(ticks) == 3 - done
    local, remote = _files(local_dataset), _files(root)
    assert len(local) > 3 * 68 * 3  # rgb, depth, arm per image, plus ground truth
    assert sorted(local) == sorted(remote)
    assert [name for name in local if local[name] != remote[name]] == []
