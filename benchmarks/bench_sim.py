"""Seconds per simulated ~400-frame sequence (target: <= 60 s at 1280x720, 2 cores).

Each phase is timed in one run: scene build + settle, physics of the whole
interaction (K_p = 3 periods of +-0.02 m per action, 15 fps), and rendering +
writing the CMCor folder with ground truth (flow for every image, or none with
``--flow-every 0``). With ``--jobs 2`` two sequences run in parallel processes
and the wall time per sequence is reported too (the dataset command's mode).

With ``--camera-effects none,realistic`` each size runs once per setting and
the cost of the camera effects per frame is printed. The ground-truth flow is
written compressed: its size per frame and the error the compression adds
(measured on a few frames against the exact float flow) are printed, and the
CPU time per sequence gives the projection of the paper-scale benchmark
(74 sequences of ~400 images) in core-hours and on a cluster of ``--nodes``
nodes of ``--cores`` cores each (Ray: ``cablekit simulate dataset --ray``).

The target is an absolute budget (the ratio 60 s / measured); ``--quick``
simulates one 160x90 sequence of one short action (one period of 4 frames).

Usage::

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_sim.py [--sizes 640x360 1280x720]
        [--frames-per-period 60] [--flow-every 1] [--jobs 1]
        [--camera-effects none,realistic] [--nodes 4 --cores 16] [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

import numpy as np
from machine import Headline, add_arguments, machine_line, report

from cablekit.io import read_flow_npz, write_flow_npz
from cablekit.sim.camera_effects import camera_effects, render_settings
from cablekit.sim.ground_truth import ground_truth_flow, target_geometry
from cablekit.sim.interaction import InteractionConfig, make_grasp, record_interaction
from cablekit.sim.render import RenderedImages
from cablekit.sim.scene import SceneConfig, build_scene
from cablekit.sim.writer import GroundTruthConfig, write_recording

#: The paper-scale benchmark: 8 validation + 66 test sequences of about 400 images.
PAPER_SEQUENCES = 74
PAPER_FRAMES = 400


def cpu_seconds() -> float:
    """CPU time of this process and its threads (user + system), seconds."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def compression_error(scene, recording, frames: int = 3) -> tuple[float, float]:
    """Largest |compressed - exact| ground-truth flow (px) on a few action frames, and the
    largest |flow| there."""
    target_vertices = [v[-1] for v in recording.vertices]
    scene.set_state(recording.states[-1])
    target = target_geometry(scene.render(), scene.camera, target_vertices)
    moving = np.flatnonzero(recording.actions >= 0)
    worst = largest = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for i in moving[:: max(1, len(moving) // frames)][:frames]:
            scene.set_state(recording.states[i])
            verts = [v[i] for v in recording.vertices]
            flow, valid = ground_truth_flow(target, scene.render(), scene.camera, target_vertices,
                                            verts, 0.005)  # fmt: skip
            write_flow_npz(Path(tmp) / "f.npz", flow, valid)
            back, _ = read_flow_npz(Path(tmp) / "f.npz")
            if valid.any():
                worst = max(worst, float(np.abs(back[valid] - flow[valid]).max()))
                largest = max(largest, float(np.abs(flow[valid]).max()))
    return worst, largest


def one_sequence(
    width: int,
    height: int,
    interaction: InteractionConfig,
    flow_every: int,
    seed: int,
    effects_name: str = "none",
) -> dict:
    """Simulate and write one sequence; returns phase timings in seconds."""
    out = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    effects = camera_effects(effects_name, seed)
    try:
        c0 = cpu_seconds()
        t0 = time.perf_counter()
        scene = build_scene(
            SceneConfig(width=width, height=height, cable_count=4),
            np.random.default_rng(seed),
            render_settings(effects),
        )
        scene.settle()
        t1 = time.perf_counter()
        grasp = make_grasp(scene, 1, scene.config.segments // 2)
        recording = record_interaction(scene, grasp, interaction)
        t2 = time.perf_counter()
        gt = GroundTruthConfig(flow=flow_every > 0, flow_every=max(flow_every, 1))
        write_recording(out / "seq", scene, recording, gt, effects=effects)
        t3 = time.perf_counter()
        cpu = cpu_seconds() - c0
        error, largest = compression_error(scene, recording) if flow_every > 0 else (0.0, 0.0)
        scene.set_state(recording.states[len(recording) // 2])
        renders = []
        for segmentation in (False, True):
            r0 = time.perf_counter()
            for _ in range(5):
                images: RenderedImages = scene.render(segmentation=segmentation)
            renders.append((time.perf_counter() - r0) / 5)
        scene.close()
        size = sum(f.stat().st_size for f in (out / "seq").rglob("*") if f.is_file())
        flows = list((out / "seq" / "ground_truth").glob("flow_*"))
        return {
            "flow_files": len(flows),
            "flow_megabytes": sum(f.stat().st_size for f in flows) / 1e6,
            "flow_error": error,
            "flow_largest": largest,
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
    parser.add_argument("--camera-effects", default="none", help="comma-separated: none,realistic")
    parser.add_argument("--nodes", type=int, default=4, help="cluster size for the projection")
    parser.add_argument("--cores", type=int, default=16, help="cores per node for the projection")
    add_arguments(parser)
    args = parser.parse_args()
    interaction = InteractionConfig(frames_per_period=args.frames_per_period)
    if args.quick:  # one short action: every phase, a few frames
        args.sizes = ["160x90"]
        interaction = InteractionConfig(
            periods=1, frames_per_period=4, approach_frames=2, retract_frames=2
        )
    machine = machine_line()
    print(machine)
    headlines = []
    runs = [(size, e) for size in args.sizes for e in args.camera_effects.split(",")]
    frame_cost: dict = {}
    for size, effects_name in runs:
        w, h = (int(x) for x in size.split("x"))
        size_label, size = size, f"{size} camera {effects_name}"
        if args.jobs == 1:
            results = [one_sequence(w, h, interaction, args.flow_every, 0, effects_name)]
            wall = results[0]["total"]
        else:
            t0 = time.perf_counter()
            with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn")) as pool:
                futures = [
                    pool.submit(
                        one_sequence,
                        *(w, h, interaction, args.flow_every, s, effects_name),
                    )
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
        per_sequence = wall / len(results)
        headlines.append(
            Headline(
                "simulation",
                f"one simulated sequence, {size}, {r['frames']} frames with ground truth, "
                f"{len(results)} process(es)",
                f"{per_sequence:.1f} s per sequence (CPU {r['cpu']:.1f} s)",
                60.0 / per_sequence,
                "under the 60 s budget",
                "<= 60 s at 1280x720 (an absolute budget: ratio >= 1x)"
                if size_label == "1280x720"
                else "none set (the budget is at 1280x720)",
                1.0 if size_label == "1280x720" else None,
            )
        )
        frame_cost[(size_label, effects_name)] = (r["render_write"], r["cpu"]) / np.float64(
            r["frames"]
        )
        if r["flow_files"]:
            mb = r["flow_megabytes"] / r["flow_files"]
            raw = w * h * 8 / 1e6
            print(
                f"{size}: ground-truth flow {mb * 1e3:.0f} kB per frame compressed ({raw:.1f} MB "
                f"as .flo, {raw / mb:.0f}x smaller); {mb * PAPER_FRAMES:.0f} MB of flow per "
                f"{PAPER_FRAMES}-image sequence; compression error max {r['flow_error']:.5f} px "
                f"for flow up to {r['flow_largest']:.1f} px"
            )
        core_s = (r["cpu"] - r["build_settle"]) / r["frames"] * PAPER_FRAMES + r["build_settle"]
        core_h = core_s * PAPER_SEQUENCES / 3600
        slots = args.nodes * args.cores
        print(
            f"{size}: {r['cpu'] / r['frames'] * 1e3:.0f} ms CPU per frame -> {core_s / 60:.1f} "
            f"core-minutes per {PAPER_FRAMES}-image sequence; the paper-scale benchmark "
            f"({PAPER_SEQUENCES} sequences) needs {core_h:.1f} core-hours: "
            f"{core_h / min(args.jobs, os.cpu_count() or 1):.1f} h here with --jobs {args.jobs}, "
            f"{math.ceil(PAPER_SEQUENCES / slots) * core_s / 60:.0f} min on {args.nodes} nodes x "
            f"{args.cores} cores (one sequence per core, {PAPER_SEQUENCES} tasks)"
        )
    for (size, effects_name), t in frame_cost.items():
        if effects_name != "none" and (size, "none") in frame_cost:
            wall, cpu = (t - frame_cost[(size, "none")]) * 1e3
            print(
                f"{size}: camera effects {effects_name} cost {cpu:.0f} ms CPU per frame "
                f"({wall:.0f} ms wall per frame at this run's load)"
            )
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
