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

``--quick`` runs every table on tiny inputs (320x180 correlation frames, 320x240 and
640x360 sequences of 8 frames): the same code paths in seconds, figures not comparable.

Run: ``.venv/bin/python benchmarks/bench_mcor.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from machine import FRAME_INTERVAL_MS, Headline, add_arguments, machine_line, report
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
CAMERA_FPS = 1e3 / FRAME_INTERVAL_MS


@dataclass(frozen=True)
class Scale:
    """Input sizes and frame counts of one run (full, or ``--quick``: tiny, seconds)."""

    correlation_shape: tuple[int, int] = (720, 1280)
    frames: int = 61
    oracle_frames: int = 11
    original_frames: int = 8
    pipeline_sizes: tuple[tuple[int, int], ...] = ((640, 480), (1280, 720))
    sequence_frames: int | None = None  # None: the whole sequence
    roi_image: tuple[int, int] = (1280, 720)
    fused_sizes: tuple[tuple[int, int], ...] = ((1280, 720), (640, 360))
    all_flows: bool = True


FULL = Scale()
QUICK = Scale((180, 320), 6, 3, 3, ((320, 240),), 8, (640, 360), ((640, 360),), False)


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


def bench_correlation(scale: Scale) -> list[Headline]:
    cv2.setNumThreads(1)
    n = scale.frames
    flows, d_g = correlation_frames(n, scale.correlation_shape)
    shape = flows[0].shape[:2]
    moving = (np.linalg.norm(flows[5] - flows[0], axis=2) > 0.67).mean()
    print(
        f"\n== correlation stage, {shape[1]}x{shape[0]}, {100 * moving:.1f}% moving pixels, one core"
    )
    rows = [
        ("cablekit", lambda: ActionAccumulator(0, shape, SegmentationConfig()), n),
        ("oracle (plain numpy)", lambda: OracleAccumulator(shape), scale.oracle_frames),
        ("original online variant", lambda: OriginalOnlineMCor(shape), scale.original_frames),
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
    arm[shape[0] * 5 // 9 :, shape[1] * 2 // 5 : shape[1] * 5 // 8] = True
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
    oracle, original = results["oracle (plain numpy)"], results["original online variant"]
    print(f"speed-up vs oracle:                  {oracle / ours:6.1f}x")
    print(f"speed-up vs original online variant: {original / ours:6.1f}x")
    where = f"MCor correlation stage, {shape[1]}x{shape[0]} frame, one core"
    target = ">= 20x (DESIGN.md: <= 3.5 ms where the original takes ~70 ms)"
    value = f"{ours:.2f} ms/frame (oracle {oracle:.1f} ms, original {original:.0f} ms)"
    return [
        Headline("correlation", where, value, oracle / ours,
                 "faster than the plain-numpy oracle", target, 20.0),
        Headline("correlation", f"{where}, against the original online variant", f"{ours:.2f} ms/frame",
                 original / ours, "faster than the original online variant", target, 20.0),
    ]  # fmt: skip


def pipeline_sequence(size: tuple[int, int]):
    from synthetic import SyntheticSpec, synthetic_frames

    w, h = size
    spec = SyntheticSpec(size=size, focal=0.5 * w, thickness=max(8, w // 40), step=0.004, periods=2)
    frames, _, metadata = synthetic_frames(spec, with_flows=False)
    for f in frames:
        f.depth = None
    return in_memory_sequence(f"synthetic_{w}x{h}", frames, metadata), spec


def short_sequence(sequence, frames: int | None):
    """The first ``frames`` frames and the target, or the whole sequence with None."""
    if frames is None:
        return sequence
    frames = [sequence[i] for i in [*range(0, frames), len(sequence) - 1]]
    for i, f in enumerate(frames):
        f.index = i
    return in_memory_sequence(sequence.name, frames, sequence.metadata)


def time_pipeline(sequence, flow, metric, config, label: str) -> float:
    """Run the pipeline sequentially and in two threads; print both; return two-thread ms/frame."""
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
    return par_ms


def rate_headline(area: str, figure: str, ms: float, target: bool) -> Headline:
    """A pipeline rate against the camera's frame interval (15 frames/s)."""
    return Headline(
        area, figure, f"{1e3 / ms:.1f} frames/s ({ms:.1f} ms/frame)", FRAME_INTERVAL_MS / ms,
        f"the camera rate ({CAMERA_FPS:.0f} frames/s, {FRAME_INTERVAL_MS:.1f} ms/frame)",
        ">= 1x (DESIGN.md: sustained >= 15 frames/s at the paper's ROI, 2 cores)" if target
        else "none set (DESIGN.md's target is at the ROI)", 1.0 if target else None,
    )  # fmt: skip


def bench_pipeline(scale: Scale) -> list[Headline]:
    print("\n== whole pipeline: flow (DIS ultrafast, 1 OpenCV thread) || correlation, two threads")
    cv2.setNumThreads(1)
    sys.setswitchinterval(0.0005)  # as `cablekit segment` does: quick GIL hand-over
    default = "DIS finest scale 0 (cablekit default)"
    flows = {default: {"threads": 1}}
    if scale.all_flows:
        flows["DIS finest scale 2 (OpenCV preset)"] = {"threads": 1, "finest_scale": None}
    out = []
    for size in scale.pipeline_sizes:
        sequence, spec = pipeline_sequence(size)
        sequence = short_sequence(sequence, scale.sequence_frames)
        metric = MetricDepth(spec.focal, spec.depth)
        for label, options in flows.items():
            flow = make_flow_estimator("dis", **options)
            ms = time_pipeline(sequence, flow, metric, None, f"{size[0]}x{size[1]}, {label}")
            if label == default and size == scale.pipeline_sizes[-1]:
                figure = f"pipeline, full {size[0]}x{size[1]} frame, DIS default, two threads"
                out.append(rate_headline("pipeline, full frame", figure, ms, False))
    return out


def board_roi(width: int = 1280, height: int = 720, scale: float = 1.5) -> ImageCrop:
    """The simulated task board's crop (``cablekit simulate``'s camera, seed 0), scaled 1.5x."""
    from cablekit.sim.scene_layout import SceneConfig, board_crop, scene_camera

    camera = scene_camera(SceneConfig(width=width, height=height), np.random.default_rng(0))
    x, y, w, h = board_crop(camera)
    return ImageCrop((x, y), (w, h), scale)


def bench_roi_pipeline(scale: Scale) -> list[Headline]:
    """DESIGN.md's target: >= 15 frames/s at the paper's ROI (task board crop, scaled 1.5x)
    on two cores, run as ``cablekit segment`` runs it (photometric check on)."""
    width, height = scale.roi_image
    roi = board_roi(width, height)
    sw, sh = round(roi.size[0] * roi.scale_factor), round(roi.size[1] * roi.scale_factor)
    print(f"\n== pipeline at the paper's ROI: {width}x{height} images, board crop {roi.size[0]}x"
          f"{roi.size[1]} at {roi.origin} scaled {roi.scale_factor:g}x = {sw}x{sh} px of flow; "
          f"photometric check {PHOTOMETRIC_MAX:g}; two threads")  # fmt: skip
    sys.setswitchinterval(0.0005)
    sequence, spec = pipeline_sequence((width, height))
    sequence = short_sequence(sequence, scale.sequence_frames)
    metric = MetricDepth(spec.focal, spec.depth)
    config = SegmentationConfig.from_beta(0.4, photometric_max=PHOTOMETRIC_MAX)
    default = "DIS default, OpenCV threads 2"
    flows = {default: {"threads": 2}}
    if scale.all_flows:
        flows["DIS default, OpenCV threads 1"] = {"threads": 1}
        flows["DIS default with patch stride 6, OpenCV threads 2"] = {
            "threads": 2,
            "patch_stride": 6,
        }
    times = {}
    for label, options in flows.items():
        flow = CroppedFlow(make_flow_estimator("dis", **options), roi)
        times[label] = time_pipeline(sequence, flow, metric, config, f"ROI, {label}")
    best = min(times, key=times.get)
    print(f"fastest setting: {best}, {1e3 / times[best]:.1f} frames/s; the default flow "
          f"(cablekit segment, OpenCV's threads): {1e3 / times[default]:.1f} frames/s")  # fmt: skip
    figure = (f"pipeline at the paper's ROI ({width}x{height} images, board crop scaled "
              f"{roi.scale_factor:g}x = {sw}x{sh}), `cablekit segment`'s flow, two threads")  # fmt: skip
    return [rate_headline("pipeline, ROI", figure, times[default], True)]


def _seconds(fn) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


def bench_roi_fused(scale: Scale) -> list[Headline]:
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
    for size in scale.fused_sizes:
        roi = board_roi(*size)
        sw, sh = round(roi.size[0] * roi.scale_factor), round(roi.size[1] * roi.scale_factor)
        sequence, spec = pipeline_sequence(size)
        sequence = short_sequence(sequence, scale.sequence_frames)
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
    slowest = min(rows, key=lambda r: r[7])
    print(f"estimate for two free cores (CPU time of the slower stage per frame): slowest row "
          f"{min(r[8] for r in rows):.1f} frames/s")  # fmt: skip
    print(f"slowest row end to end: {slowest[7]:.1f} frames/s ({slowest[0]}, {slowest[1]}); the "
          f"once-per-target prior and masks are amortised over every frame of the sequence")  # fmt: skip
    figure = (f"end to end at the paper's ROI with the model prior and growing, slowest row "
              f"({slowest[0]}, {slowest[2]} frames, prior and masks once)")  # fmt: skip
    return [rate_headline("pipeline, ROI", figure, 1e3 / slowest[7], True)]


class WaitingFlow:
    """A GPU-like flow stage: waits ``seconds`` with the GIL released, returns stored flows."""

    name = "gpu-stand-in"

    def __init__(self, flows: list[np.ndarray], seconds: float) -> None:
        self.flows, self.seconds = flows, seconds

    def __call__(self, target, image, *, index=None):
        time.sleep(self.seconds)
        return self.flows[int(index) % len(self.flows)]


def bench_gpu_like_pipeline(scale: Scale) -> None:
    """The paper's set-up (Table VI): flow on a GPU, correlation on a CPU core."""
    print("\n== pipeline with a GPU-like flow stage (20 ms wait, GIL released) || correlation")
    sys.setswitchinterval(0.0005)
    w, h = scale.pipeline_sizes[-1]
    flows, _ = correlation_frames(8, (h, w))
    sequence, spec = pipeline_sequence((w, h))
    sequence = short_sequence(sequence, scale.sequence_frames)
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
    print(f"{w}x{h}, {n} frames: flow {flow_ms:5.1f} ms + correlation {corr_ms:4.2f} ms per frame; "
          f"sequential {1e3 * s.wall / n:5.1f} ms ({n / s.wall:4.1f} frames/s), two threads "
          f"{1e3 * p.wall / n:5.1f} ms ({n / p.wall:4.1f} frames/s): total ~ the slower stage")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    parser.add_argument("--skip-pipeline", action="store_true")
    parser.add_argument(
        "--roi-only", action="store_true", help="only the ROI table with and without the prior"
    )
    args = parser.parse_args()
    machine = machine_line()
    print(f"{machine} (other processes slow every figure alike; compare the ratios)")
    scale = QUICK if args.quick else FULL
    headlines = []
    if not args.roi_only:
        headlines += bench_correlation(scale)
    if not args.skip_pipeline:
        if not args.roi_only:
            bench_gpu_like_pipeline(scale)
            headlines += bench_pipeline(scale)
            headlines += bench_roi_pipeline(scale)
        headlines += bench_roi_fused(scale)
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
