"""Benchmark of the MCor correlation stage and of the two-stage pipeline (MCor paper, Table VI).

1. Correlation stage alone, one 1280 x 720 flow per frame with ~5% moving
   pixels (in step with the gripper) plus sub-pixel noise everywhere, one core:
   ms per frame of cablekit, of the clarity-first oracle (tests/mcor_oracle.py)
   and of a re-implementation of the original online variant (psi re-estimated
   per frame, full-image sums; DESIGN.md's ~70 ms reference), the ratios, and
   the peak memory of each (tracemalloc); and cablekit with arm masks (an arm
   blob covering ~8% of the image moving with the gripper: samples excluded
   there, per-pixel corrections), plus the cost of dilating one arm mask
   (done in the flow stage).
2. Whole pipeline (DIS flow + correlation) on synthetic cable sequences at
   640 x 480 and 1280 x 720: frames/s of each stage alone and of the pipeline
   run sequentially and with the two stages in two threads (two cores).
3. The pipeline at the paper's ROI, as ``cablekit segment`` runs it: 1280 x 720
   images, flow on the simulated task board's crop scaled 1.5x, photometric
   check on, against DESIGN.md's target of >= 15 frames/s on two cores.
4. One table at the ROI with and without the cable prior (and with seed
   growing): the pipeline plus the model prior once per target image and the
   masks once per result, end to end (``--roi-only`` runs just this).

The correlation stage is also timed with the photometric consistency check
(:mod:`cablekit.interactive.photometric`), where the moving samples pass and
where they all fail.

Run: ``.venv/bin/python benchmarks/bench_mcor.py [--quick]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import tracemalloc
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from mcor_oracle import OracleAccumulator, OriginalOnlineMCor

from cablekit.flow import CroppedFlow, make_flow_estimator
from cablekit.interactive import (
    PHOTOMETRIC_MAX,
    ActionAccumulator,
    MetricDepth,
    SegmentationConfig,
    SessionOptions,
    segment_sequence,
)
from cablekit.interactive.accumulator import arm_invalid_mask
from cablekit.sequence import ImageCrop, in_memory_sequence

F, Z = 644.86, 1.0  # CMCor focal length (px) and gripper depth (m)


def correlation_frames(n: int, shape=(720, 1280), moving=0.05, seed=0):
    """``n`` flows with a band of ``moving`` of the pixels in step with a triangle gripper wave."""
    rng = np.random.default_rng(seed)
    h, w = shape
    t = np.linspace(0, 3, n)
    d_g = 0.02 * np.interp(t % 1, [0, 0.25, 0.5, 0.75, 1], [0, 1, 0, -1, 0])
    d_g[1:] = np.where(np.abs(d_g[1:]) < 0.004, 0.004, d_g[1:])  # every frame moves > tau_n
    rows = round(float(moving * h))
    top = (h - rows) // 2
    flows = []
    for k in range(n):
        flow = rng.normal(0.0, 0.1, (h, w, 2)).astype(np.float32)
        flow[top : top + rows, :, 0] += np.float32(0.6 * d_g[k] * F / Z)
        flow[top : top + rows, :, 1] -= np.float32(0.3 * d_g[k] * F / Z)
        flows.append(flow)
    return flows, d_g


def arm_masks(n: int, d_g: np.ndarray, shape=(720, 1280), cover=0.08) -> list[np.ndarray]:
    """Invalid-sample masks of an arm: a ``cover`` share of the image, moving with ``d_g``."""
    h, w = shape
    side = round(float(np.sqrt(cover * h * w)))
    out = []
    for k in range(n):
        x0 = int(w // 2 - side // 2 + d_g[k] * F / Z)
        arm = np.zeros(shape, bool)
        arm[h - side :, x0 : x0 + side] = True
        out.append(arm_invalid_mask(arm, 4))
    return out


def photometric_targets(shape=(720, 1280)) -> dict[str, np.ndarray]:
    """Target images for the photometric check (image k = the target): a smooth ramp, where
    the moving samples pass, and random texture, where they all fail (worst case)."""
    h, w = shape
    ramp = np.broadcast_to((np.arange(w) // 5 % 256).astype(np.uint8)[None, :, None], (h, w, 3))
    noise = np.random.default_rng(1).integers(0, 256, (h, w, 3), np.uint8)
    return {"smooth image, samples pass": np.ascontiguousarray(ramp), "texture, all fail": noise}


def time_accumulator(
    make, flows, d_g, frames: int, per_frame: dict[str, list] | None = None
) -> tuple[float, float, float, float]:
    """(median ms/frame, mean ms/frame, finish ms, peak MiB) over the first ``frames`` frames.

    ``per_frame``: keyword arguments of ``add`` with one value per frame (``invalid``, ``image``).
    """
    tracemalloc.start()
    acc = make()
    per_frame = per_frame or {}
    acc.add(flows[0], d_g[0], Z / F, **{k: v[0] for k, v in per_frame.items()})
    times = []
    for k in range(1, frames):
        extra = {name: values[k] for name, values in per_frame.items()}
        t0 = time.perf_counter()
        acc.add(flows[k], d_g[k], Z / F, **extra)
        times.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    acc.result() if hasattr(acc, "result") else acc.finish()
    finish = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return 1e3 * float(np.median(times)), 1e3 * float(np.mean(times)), 1e3 * finish, peak / 2**20


def bench_correlation(quick: bool) -> None:
    cv2.setNumThreads(1)
    n = 31 if quick else 61
    flows, d_g = correlation_frames(n)
    shape = flows[0].shape[:2]
    moving = (np.linalg.norm(flows[5] - flows[0], axis=2) > 0.67).mean()
    print(
        f"\n== correlation stage, {shape[1]}x{shape[0]}, {100 * moving:.1f}% moving pixels, one core"
    )
    rows = [
        ("cablekit", lambda: ActionAccumulator(0, shape, SegmentationConfig()), n),
        ("oracle (plain numpy)", lambda: OracleAccumulator(shape), 6 if quick else 11),
        ("original online variant", lambda: OriginalOnlineMCor(shape), 4 if quick else 8),
    ]
    results = {}
    for name, make, frames in rows:
        med, mean, finish, peak = time_accumulator(make, flows, d_g, frames)
        results[name] = med
        print(f"{name:26s} {med:8.2f} ms/frame (mean {mean:7.2f}), finish {finish:7.1f} ms, "
              f"peak {peak:7.1f} MiB ({frames - 1} frames)")  # fmt: skip
    ours = results["cablekit"]
    invalid = arm_masks(n, d_g, shape)
    arm_cfg = SegmentationConfig(use_arm_masks=True)
    med, mean, finish, peak = time_accumulator(
        lambda: ActionAccumulator(0, shape, arm_cfg), flows, d_g, n, {"invalid": invalid}
    )
    print(f"{'cablekit + arm masks':26s} {med:8.2f} ms/frame (mean {mean:7.2f}), finish {finish:7.1f} ms, "
          f"peak {peak:7.1f} MiB ({n - 1} frames; arm {100 * invalid[1].mean():.1f}% of the image "
          f"after 4 px dilation)")  # fmt: skip
    arm = np.zeros(shape, bool)
    arm[400:, 500:800] = True
    t0 = time.perf_counter()
    for _ in range(20):
        arm_invalid_mask(arm, 4)
    dilate_ms = 1e3 * (time.perf_counter() - t0) / 20
    print(f"  arm masks / without: {med / ours:5.2f}x; dilating one arm mask (flow stage): "
          f"{dilate_ms:.2f} ms")  # fmt: skip
    photometric = SegmentationConfig(photometric_max=PHOTOMETRIC_MAX)
    for label, target in photometric_targets(shape).items():
        images = {"image": [target] * n}
        med_p, mean_p, finish_p, peak_p = time_accumulator(
            lambda t=target: ActionAccumulator(0, shape, photometric, t), flows, d_g, n, images
        )
        print(f"{'cablekit + photometric':26s} {med_p:8.2f} ms/frame (mean {mean_p:7.2f}), finish "
              f"{finish_p:7.1f} ms, peak {peak_p:7.1f} MiB ({label}; {med_p / ours:4.2f}x)")  # fmt: skip
    cov = np.tile(np.array([[2.0, 0.5], [0.5, 1.0]]), (*shape, 1, 1))
    t0 = time.perf_counter()
    np.linalg.eigh(cov)
    eigh_ms = 1e3 * (time.perf_counter() - t0)
    print(
        f"  (of the original variant's time, one batched np.linalg.eigh of all pixels: {eigh_ms:.0f} ms)"
    )
    print(f"speed-up vs oracle:                  {results['oracle (plain numpy)'] / ours:6.1f}x")
    print(f"speed-up vs original online variant: {results['original online variant'] / ours:6.1f}x")
    print(f"speed-up vs DESIGN.md's ~70 ms for the original on this machine: {70.0 / ours:6.1f}x")
    print(f"target <= 3.5 ms/frame: {'met' if ours <= 3.5 else 'NOT met'} ({ours:.2f} ms)")


def pipeline_sequence(size: tuple[int, int]):
    from synthetic import SyntheticSpec, synthetic_frames

    w, h = size
    spec = SyntheticSpec(size=size, focal=0.5 * w, thickness=max(8, w // 40), step=0.004, periods=2)
    frames, _, metadata = synthetic_frames(spec, with_flows=False)
    for f in frames:
        f.depth = None
    return in_memory_sequence(f"synthetic_{w}x{h}", frames, metadata), spec


def short_sequence(sequence, quick: bool):
    """The first 40 frames and the target with ``quick``, else the whole sequence."""
    if not quick:
        return sequence
    frames = [sequence[i] for i in [*range(0, 40), len(sequence) - 1]]
    for i, f in enumerate(frames):
        f.index = i
    return in_memory_sequence(sequence.name, frames, sequence.metadata)


def time_pipeline(sequence, flow, metric, config, label: str) -> float:
    """Run the pipeline sequentially and in two threads; print both; return two-thread frames/s."""
    cpu0 = time.process_time()
    seq_run = segment_sequence(
        sequence, flow, config, metric, options=SessionOptions(threaded=False)
    )
    cpu1 = time.process_time()
    par_run = segment_sequence(
        sequence, flow, config, metric, options=SessionOptions(threaded=True)
    )
    cpu2 = time.process_time()
    s, p = seq_run.timings, par_run.timings
    n = s.frames
    flow_ms, corr_ms = 1e3 * s.flow / n, 1e3 * s.correlation / n
    seq_ms, par_ms = 1e3 * s.wall / n, 1e3 * p.wall / n
    hidden = (seq_ms - par_ms) / max(min(flow_ms, corr_ms), 1e-9)
    print(f"{label}, {n} frames:")
    print(f"   stages alone: flow {flow_ms:6.1f} ms, correlation {corr_ms:5.2f} ms per frame "
          f"(slower stage {1e3 / max(flow_ms, corr_ms):5.1f} frames/s, "
          f"sum {1e3 / (flow_ms + corr_ms):5.1f} frames/s)")  # fmt: skip
    print(f"   sequential {seq_ms:6.1f} ms = {1e3 / seq_ms:5.1f} frames/s; two threads "
          f"{par_ms:6.1f} ms = {1e3 / par_ms:5.1f} frames/s; share of the faster stage "
          f"hidden by the overlap: {100 * hidden:4.0f}%")  # fmt: skip
    print(f"   cores busy on average (process CPU time / wall): sequential "
          f"{(cpu1 - cpu0) / s.wall:4.2f}, two threads {(cpu2 - cpu1) / p.wall:4.2f}")  # fmt: skip
    return 1e3 / par_ms


def bench_pipeline(quick: bool) -> None:
    print("\n== whole pipeline: flow (DIS ultrafast, 1 OpenCV thread) || correlation, two threads")
    cv2.setNumThreads(1)
    sys.setswitchinterval(0.0005)  # as `cablekit segment` does: quick GIL hand-over
    flows = {
        "DIS finest scale 0 (cablekit default)": {"threads": 1},
        "DIS finest scale 2 (OpenCV preset)": {"threads": 1, "finest_scale": None},
    }
    for size in [(640, 480), (1280, 720)]:
        sequence, spec = pipeline_sequence(size)
        sequence = short_sequence(sequence, quick)
        metric = MetricDepth(spec.focal, spec.depth)
        for label, options in flows.items():
            flow = make_flow_estimator("dis", **options)
            time_pipeline(sequence, flow, metric, None, f"{size[0]}x{size[1]}, {label}")


def board_roi(width: int = 1280, height: int = 720, scale: float = 1.5) -> ImageCrop:
    """The simulated task board's crop (``cablekit simulate``'s camera, seed 0), scaled 1.5x."""
    from cablekit.sim.scene import SceneConfig, board_crop, scene_camera

    camera = scene_camera(SceneConfig(width=width, height=height), np.random.default_rng(0))
    x, y, w, h = board_crop(camera)
    return ImageCrop((x, y), (w, h), scale)


def bench_roi_pipeline(quick: bool) -> None:
    """DESIGN.md's target: >= 15 frames/s at the paper's ROI (task board crop, scaled 1.5x)
    on two cores, run as ``cablekit segment`` runs it (photometric check on)."""
    roi = board_roi()
    sw, sh = round(roi.size[0] * roi.scale_factor), round(roi.size[1] * roi.scale_factor)
    print(f"\n== pipeline at the paper's ROI: 1280x720 images, board crop {roi.size[0]}x"
          f"{roi.size[1]} at {roi.origin} scaled {roi.scale_factor:g}x = {sw}x{sh} px of flow; "
          f"photometric check {PHOTOMETRIC_MAX:g}; two threads")  # fmt: skip
    sys.setswitchinterval(0.0005)
    sequence, spec = pipeline_sequence((1280, 720))
    sequence = short_sequence(sequence, quick)
    metric = MetricDepth(spec.focal, spec.depth)
    config = SegmentationConfig.from_beta(0.4, photometric_max=PHOTOMETRIC_MAX)
    flows = {
        "DIS default, OpenCV threads 2": {"threads": 2},
        "DIS default, OpenCV threads 1": {"threads": 1},
        "DIS default with patch stride 6, OpenCV threads 2": {"threads": 2, "patch_stride": 6},
    }
    rates = {}
    for label, options in flows.items():
        flow = CroppedFlow(make_flow_estimator("dis", **options), roi)
        rates[label] = time_pipeline(sequence, flow, metric, config, f"ROI, {label}")
    best = max(rates, key=rates.get)
    print(f"target >= 15 frames/s at the ROI: {'met' if rates[best] >= 15 else 'NOT met'} "
          f"({rates[best]:.1f} frames/s, {best}); the default flow (cablekit segment, OpenCV's "
          f"threads): {rates['DIS default, OpenCV threads 2']:.1f} frames/s")  # fmt: skip


def _seconds(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bench_roi_fused(quick: bool) -> None:
    """One table at the paper's ROI: MCor without the prior, with the model prior
    (``mcor_prior``) and with growing, end to end on two cores: the two-thread pipeline
    (DIS with its default preset for the input size, photometric check), plus the
    prior once per target image and the masks (growing: once per action). Rows for
    1280x720 and 640x360 images, each with the simulated board's crop scaled 1.5x."""
    from cablekit.detect.prior import model_prior
    from cablekit.flow import dis_preset_for

    print("\n== with and without the cable prior at the paper's ROI (board crop scaled 1.5x), "
          "two threads, end to end")  # fmt: skip
    sys.setswitchinterval(0.0005)
    fused = SegmentationConfig.fused()  # the fused defaults: growing with the colour check
    plain = SegmentationConfig.dis_mcor()
    rows = []
    for size in ((1280, 720), (640, 360)):
        roi = board_roi(*size)
        sw, sh = round(roi.size[0] * roi.scale_factor), round(roi.size[1] * roi.scale_factor)
        sequence, spec = pipeline_sequence(size)
        sequence = short_sequence(sequence, quick)
        metric = MetricDepth(spec.focal, spec.depth)
        target = sequence.target_frame().rgb
        model_prior(target)  # load the model once (a robot keeps it loaded)
        where = f"{size[0]}x{size[1]}, ROI {sw}x{sh} ({dis_preset_for(sw, sh)})"
        for label, method, config in (
            ("MCor, no prior", "mcor", plain),
            (
                "MCor + model prior",
                "mcor_prior",
                replace(fused, grow_c0_min=None, grow_occluded=None),
            ),
            ("MCor + model prior + growing (defaults)", "mcor_prior", fused),
        ):
            flow = CroppedFlow(make_flow_estimator("dis"), roi)
            result = segment_sequence(
                sequence, flow, config, metric, options=SessionOptions(threaded=True)
            )
            prior_s = 0.0
            if method == "mcor_prior":
                prior_s, result.prior = _seconds(lambda t=target: model_prior(t))
            masks_s, _ = _seconds(lambda r=result, m=method, c=config: r.masks(m, c))
            n, wall = result.timings.frames, result.timings.wall
            total = wall + prior_s + masks_s
            # CPU seconds of a one-thread sequential run, split by its stage times: what two
            # free cores would sustain with one stage per core (the load of other processes
            # inflates wall times, hardly CPU times)
            one = CroppedFlow(make_flow_estimator("dis", threads=1), roi)
            cpu0 = time.process_time()
            seq_run = segment_sequence(
                sequence, one, config, metric, options=SessionOptions(threaded=False)
            )
            cpu = time.process_time() - cpu0
            t = seq_run.timings
            slower = max(t.flow, t.correlation) / max(t.flow + t.correlation, 1e-9)
            free = n / (cpu * slower + prior_s + masks_s)
            rows.append((where, label, n, wall, prior_s, masks_s, n / wall, n / total, free))
    print("| images, flow input (preset) | variant | frames | pipeline s | prior s (once) | "
          "masks s (once) | pipeline frames/s | end-to-end frames/s | two free cores, from "
          "CPU time |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for where, label, n, wall, prior_s, masks_s, fps, fps_total, free in rows:
        print(f"| {where} | {label} | {n} | {wall:.2f} | {prior_s:.3f} | {masks_s:.3f} | "
              f"{fps:.1f} | {fps_total:.1f} | {free:.1f} |")  # fmt: skip
    worst = min(r[7] for r in rows)
    print(f"estimate for two free cores (CPU time of the slower stage per frame): slowest row "
          f"{min(r[8] for r in rows):.1f} frames/s")  # fmt: skip
    print(f"target >= 15 frames/s end to end at the ROI: {'met' if worst >= 15 else 'NOT met'} "
          f"(slowest row {worst:.1f} frames/s; the once-per-target prior and masks are amortised "
          f"over every frame of the sequence: ~400 images, ~10x the frames of --quick)")  # fmt: skip


class WaitingFlow:
    """A GPU-like flow stage: waits ``seconds`` with the GIL released, returns stored flows."""

    name = "gpu-stand-in"

    def __init__(self, flows: list[np.ndarray], seconds: float) -> None:
        self.flows, self.seconds = flows, seconds

    def __call__(self, target, image, *, index=None):
        time.sleep(self.seconds)
        return self.flows[int(index) % len(self.flows)]


def bench_gpu_like_pipeline(quick: bool) -> None:
    """The paper's set-up (Table VI): flow on a GPU, correlation on a CPU core."""
    print("\n== pipeline with a GPU-like flow stage (20 ms wait, GIL released) || correlation")
    sys.setswitchinterval(0.0005)
    flows, _ = correlation_frames(8)
    sequence, spec = pipeline_sequence((1280, 720))
    sequence = short_sequence(sequence, quick)
    flow = WaitingFlow(flows, 0.020)
    metric = MetricDepth(spec.focal, spec.depth)
    runs = {}
    for threaded in (False, True):
        result = segment_sequence(
            sequence, flow, None, metric, options=SessionOptions(threaded=threaded)
        )
        runs[threaded] = result.timings
    s, p = runs[False], runs[True]
    n = s.frames
    flow_ms, corr_ms = 1e3 * s.flow / n, 1e3 * s.correlation / n
    print(f"1280x720, {n} frames: flow {flow_ms:5.1f} ms + correlation {corr_ms:4.2f} ms per frame; "
          f"sequential {1e3 * s.wall / n:5.1f} ms ({n / s.wall:4.1f} frames/s), two threads "
          f"{1e3 * p.wall / n:5.1f} ms ({n / p.wall:4.1f} frames/s): total ~ the slower stage")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames")
    parser.add_argument("--skip-pipeline", action="store_true")
    parser.add_argument(
        "--roi-only", action="store_true", help="only the ROI table with and without the prior"
    )
    args = parser.parse_args()
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(f"cores available: {os.cpu_count()} (load average {load}: other processes slow "
          f"every figure alike; compare the ratios), numpy {np.__version__}, OpenCV {cv2.__version__}")  # fmt: skip
    if args.roi_only:
        bench_roi_fused(args.quick)
        return
    bench_correlation(args.quick)
    if not args.skip_pipeline:
        bench_gpu_like_pipeline(args.quick)
        bench_pipeline(args.quick)
        bench_roi_pipeline(args.quick)
        bench_roi_fused(args.quick)


if __name__ == "__main__":
    main()
