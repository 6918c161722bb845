"""Benchmark: latency from the target image to the result, online against the offline order.

Paper 000 flows every kept image from the target, so nothing starts before the
last image exists (Sec. V, after Table VI). A synthetic sequence of ~260 kept
frames (delta_g 1 mm; two actions of 2 periods at +-2 cm, tests/synthetic.py)
runs, in one process, through

* the offline order: :class:`~cablekit.interactive.SegmentationSession`
  given the kept frames as they arrive (it buffers them) and then the target,
  which starts every flow;
* the online order: :class:`~cablekit.interactive.OnlineSegmentationSession`
  (:mod:`cablekit.interactive.online`) flowing each kept frame as it arrives
  against its action's first kept image; the target then adds one flow per action.

Frames are given as fast as the stages take them (faster than a camera); the
target is given once both stages have caught up, as it is when stage 1 keeps up
with the camera. Printed per setting: stage 1 and stage 2 per frame during the
motion against the 15 frames/s interval, the latency after the target in each
order, and the mask agreement (IoU of the MCor masks per action: 1.0 here, where
each action's first image is the target image). Two settings: the paper's ROI
(1280x720 images, flow on the simulated board's crop scaled 1.5x, photometric
check on, as ``cablekit segment`` runs it) and the full 1280x720 frame.

``--quick`` runs both orders on 320x180 images with short actions: the same code
path in seconds, figures not comparable.

Run: ``MUJOCO_GL=egl .venv/bin/python benchmarks/bench_online.py [--quick] [--json FILE]``
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from machine import FRAME_INTERVAL_MS, Headline, add_arguments, machine_line, report
from synthetic import SyntheticSpec, synthetic_frames

from cablekit.flow import CroppedFlow, make_flow_estimator
from cablekit.interactive import (
    PHOTOMETRIC_MAX,
    MetricDepth,
    OnlineSegmentationSession,
    SegmentationConfig,
    SegmentationSession,
)
from cablekit.sequence import ImageCrop, in_memory_sequence, split_actions

#: The issue's budget after the target image, s, and the offline order it compares with, s.
BUDGET_S, OFFLINE_PAPER_S = 0.5, 10.0


@dataclass(frozen=True)
class Run:
    """One order's figures: latency after the target (s), stage ms per frame, masks."""

    latency: float
    flow_ms: float
    correlation_ms: float
    motion_s: float
    frames: int
    masks: list


def board_roi(width: int, height: int, scale: float = 1.5) -> ImageCrop:
    """The simulated task board's crop (``cablekit simulate``'s camera, seed 0), scaled 1.5x."""
    from cablekit.sim.scene_layout import SceneConfig, board_crop, scene_camera

    camera = scene_camera(SceneConfig(width=width, height=height), np.random.default_rng(0))
    x, y, w, h = board_crop(camera)
    return ImageCrop((x, y), (w, h), scale)


def kept_frames(size: tuple[int, int], quick: bool):
    """The kept frames of a synthetic sequence, its target, plan and metric depth."""
    w, _ = size
    step, periods = (0.004, 1) if quick else (0.00125, 2)
    spec = SyntheticSpec(size=size, focal=0.5 * w, thickness=max(8, w // 40), step=step,
                         periods=periods)  # fmt: skip
    frames, _, metadata = synthetic_frames(spec, with_flows=False)
    for f in frames:
        f.depth = None
    sequence = in_memory_sequence(f"synthetic_{size[0]}x{size[1]}", frames, metadata)
    plan = split_actions(sequence, 0.001)
    kept = [frames[int(i)] for p in plan for i in p.indices.tolist()]
    return kept, frames[-1], plan, MetricDepth(spec.focal, spec.depth)


def run_order(session, kept, target, online: bool) -> Run:
    """Feed the kept frames, wait for the stages when online, give the target, time it."""
    t0 = time.perf_counter()
    for frame in kept:
        session.add_frame(frame)
    if online:
        session.wait_caught_up()
    motion = time.perf_counter() - t0
    session.set_target(target)
    result = session.result()
    t = result.timings
    flowed = max(t.frames - (len(result.actions) if online else 0), 1)
    return Run(t.latency, 1e3 * t.flow / flowed, 1e3 * t.correlation / max(t.frames, 1), motion,
               t.frames, result.masks("mcor"))  # fmt: skip


def iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def bench_setting(label: str, size, crop: bool, quick: bool) -> tuple[Run, Run]:
    kept, target, plan, metric = kept_frames(size, quick)
    flow = make_flow_estimator("dis", threads=2)
    if crop:
        flow = CroppedFlow(flow, board_roi(*size))
    config = SegmentationConfig.from_beta(0.4, photometric_max=PHOTOMETRIC_MAX)
    offline = run_order(SegmentationSession(flow, metric, config, plan=plan), kept, target, False)
    online = run_order(
        OnlineSegmentationSession(flow, metric, config, plan=plan), kept, target, True
    )
    agreement = [iou(a, b) for a, b in zip(online.masks, offline.masks, strict=True)]
    print(f"\n== {label}: {len(kept)} kept frames, 2 actions, two threads")
    print("| order | stage 1 ms/frame | stage 2 ms/frame | frames/s during the motion "
          "| latency after the target |")  # fmt: skip
    print("| --- | --- | --- | --- | --- |")
    print(f"| offline (flows wait for the target) | {offline.flow_ms:.1f} | "
          f"{offline.correlation_ms:.1f} | (buffered) | {offline.latency:.2f} s |")  # fmt: skip
    print(f"| online (against each action's first image) | {online.flow_ms:.1f} | "
          f"{online.correlation_ms:.1f} | {online.frames / online.motion_s:.1f} "
          f"(camera {1e3 / FRAME_INTERVAL_MS:.0f}) | {online.latency:.3f} s |")  # fmt: skip
    print("MCor mask IoU online vs offline per action: "
          + ", ".join(f"{x:.3f}" for x in agreement))  # fmt: skip
    return offline, online


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    sys.setswitchinterval(0.0005)  # as `cablekit segment` does
    size = (320, 180) if args.quick else (1280, 720)
    roi = board_roi(*size)
    where = f"{size[0]}x{size[1]} images, board crop {roi.size[0]}x{roi.size[1]} scaled 1.5x"
    off_roi, on_roi = bench_setting(f"paper's ROI ({where})", size, True, args.quick)
    off_full, on_full = bench_setting(f"full {size[0]}x{size[1]} frame", size, False, args.quick)
    motion_ms = max(on_roi.flow_ms, on_roi.correlation_ms)
    headlines = [
        Headline("online latency", f"latency from the target image to the result, paper's ROI "
                 f"({where}), 2 cores", f"{on_roi.latency:.3f} s (offline order "
                 f"{off_roi.latency:.1f} s)", off_roi.latency / on_roi.latency,
                 "shorter than the offline order, same run",
                 f"<= {BUDGET_S:g} s where the offline order takes ~{OFFLINE_PAPER_S:g} s",
                 OFFLINE_PAPER_S / BUDGET_S),
        Headline("online latency", f"online stage 1 during the motion, paper's ROI ({where}), "
                 "2 cores", f"{motion_ms:.1f} ms/frame (slower stage)",
                 FRAME_INTERVAL_MS / motion_ms, "the camera rate (15 frames/s)",
                 ">= 1x: keeps up with 15 frames/s", 1.0),
        Headline("online latency", f"latency from the target image to the result, full "
                 f"{size[0]}x{size[1]} frame, 2 cores", f"{on_full.latency:.3f} s (offline "
                 f"order {off_full.latency:.1f} s)", off_full.latency / on_full.latency,
                 "shorter than the offline order, same run"),
    ]  # fmt: skip
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
