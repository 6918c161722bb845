"""Seconds per simulated ~400-frame sequence (issue 4 target: <= 60 s at 1280x720, 2 cores).

Each phase is timed in one run: scene build + settle, physics of the whole
interaction (K_p = 3 periods of +-0.02 m per action, 15 fps), and rendering +
writing the CMCor folder with ground truth (flow for every image, or none with
``--flow-every 0``). With ``--jobs 2`` two sequences run in parallel processes
and the wall time per sequence is reported too (the dataset command's mode).

Usage::

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_sim.py [--sizes 640x360 1280x720]
        [--frames-per-period 60] [--flow-every 1] [--jobs 1]
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from cablekit.sim.interaction import InteractionConfig, make_grasp, record_interaction
from cablekit.sim.render import RenderedImages
from cablekit.sim.scene import SceneConfig, build_scene
from cablekit.sim.writer import GroundTruthConfig, write_recording


def cpu_seconds() -> float:
    """CPU time of this process and its threads (user + system), seconds."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def one_sequence(width: int, height: int, fpp: int, flow_every: int, seed: int) -> dict:
    """Simulate and write one sequence; returns phase timings in seconds."""
    out = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    try:
        c0 = cpu_seconds()
        t0 = time.perf_counter()
        scene = build_scene(
            SceneConfig(width=width, height=height, cable_count=4), np.random.default_rng(seed)
        )
        scene.settle()
        t1 = time.perf_counter()
        grasp = make_grasp(scene, 1, scene.config.segments // 2)
        recording = record_interaction(scene, grasp, InteractionConfig(frames_per_period=fpp))
        t2 = time.perf_counter()
        gt = GroundTruthConfig(flow=flow_every > 0, flow_every=max(flow_every, 1))
        write_recording(out / "seq", scene, recording, gt)
        t3 = time.perf_counter()
        cpu = cpu_seconds() - c0
        scene.set_state(recording.states[len(recording) // 2])
        renders = []
        for segmentation in (False, True):
            r0 = time.perf_counter()
            for _ in range(5):
                images: RenderedImages = scene.render(segmentation=segmentation)
            renders.append((time.perf_counter() - r0) / 5)
        scene.close()
        size = sum(f.stat().st_size for f in (out / "seq").rglob("*") if f.is_file())
        return {
            "frames": len(recording),
            "build_settle": t1 - t0,
            "physics": t2 - t1,
            "render_write": t3 - t2,
            "total": t3 - t0,
            "cpu": cpu,
            "render_rgbd_ms": renders[0] * 1e3,
            "render_all_ms": renders[1] * 1e3,
            "megabytes": size / 1e6,
            "warnings": recording.warnings,
            "pixels": images.rgb.shape[:2],
        }
    finally:
        shutil.rmtree(out, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", nargs="+", default=["640x360", "1280x720"])
    parser.add_argument("--frames-per-period", type=int, default=60)
    parser.add_argument("--flow-every", type=int, default=1)
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    print(f"cores: {os.cpu_count()}, load average before: {os.getloadavg()[0]:.1f}")
    for size in args.sizes:
        w, h = (int(x) for x in size.split("x"))
        if args.jobs == 1:
            results = [one_sequence(w, h, args.frames_per_period, args.flow_every, 0)]
            wall = results[0]["total"]
        else:
            t0 = time.perf_counter()
            with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
                futures = [
                    pool.submit(one_sequence, w, h, args.frames_per_period, args.flow_every, s)
                    for s in range(args.jobs)
                ]
                results = [f.result() for f in futures]
            wall = time.perf_counter() - t0
        r = results[0]
        per_frame = r["render_write"] / r["frames"] * 1e3
        print(
            f"{size}: {r['frames']} frames, build+settle {r['build_settle']:.1f} s, physics "
            f"{r['physics']:.1f} s ({r['physics'] / r['frames'] * 1e3:.0f} ms/frame), "
            f"render+write {r['render_write']:.1f} s ({per_frame:.0f} ms/frame; one render "
            f"RGB-D {r['render_rgbd_ms']:.0f} ms, +segmentation {r['render_all_ms']:.0f} ms), "
            f"{r['megabytes']:.0f} MB written, warnings {r['warnings'] or 'none'}"
        )
        print(
            f"{size}: CPU time {r['cpu']:.1f} s per sequence (all threads; on two idle cores "
            f"the wall time is at least {r['cpu'] / 2:.1f} s)"
        )
        print(
            f"{size}: {r['total']:.1f} s per sequence in one process; "
            f"{wall / len(results):.1f} s per sequence wall with {len(results)} process(es) "
            f"(target at 1280x720: <= 60 s, ratio {60.0 / (wall / len(results)):.2f}x)"
        )
    print(f"load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
