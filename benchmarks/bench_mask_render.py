"""Rendering rate of ``cablekit simulate masks`` at 512 x 512, measured in one run.

Target: at least 10 images/s at 512 x 512 on two cores (an absolute budget; the
headline ratio is the two-process rate over 10 images/s, and the rate two free cores
would sustain from the CPU time is printed beside it). Prints, for
``--jobs 1`` and ``--jobs 2``, the images per second of a whole
``write_mask_dataset`` run (files, process start and texture banks included)
and the CPU milliseconds per image of all its processes; two free cores can
render at most ``2000 / CPU ms`` images per second, a figure that other load
on the machine changes much less than the wall-clock rate. Then the CPU
milliseconds per image of each generator stage (one process, threaded
llvmpipe), and, with ``--baseline``, the same dataset run through the
scene geometry of the first pass (every capsule of the centre lines, no tubes)
for comparison in the same run.

``--quick``: 2 images at 128 x 128, stage times of 1.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_mask_render.py [--count 96] [--baseline]
        [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
from machine import Headline, add_arguments, machine_line, report

from cablekit.sim.masks import MaskDatasetConfig, write_mask_dataset
from cablekit.sim.masks.dataset import PNG_PARAMS


def cpu_seconds() -> float:
    """CPU seconds of this process and its finished children (user + system)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def render_rate(out: Path, config: MaskDatasetConfig, jobs: int) -> tuple[float, float]:
    """Images per second (wall clock) and CPU ms per image of ``write_mask_dataset``."""
    target = out / f"rate_jobs{jobs}"  # an earlier run's mask dataset is replaced
    cpu, start = cpu_seconds(), time.perf_counter()
    write_mask_dataset(target, config, jobs=jobs)
    wall = time.perf_counter() - start
    return config.count / wall, 1000.0 * (cpu_seconds() - cpu) / config.count


def render_stages(config: MaskDatasetConfig) -> dict[str, float]:
    """CPU milliseconds per image of each generator stage (one process, one texture bank)."""
    from cablekit.sim.masks.dataset import texture_bank
    from cablekit.sim.masks.layout import random_layout
    from cablekit.sim.masks.photo import photo_effects
    from cablekit.sim.masks.renderer import MaskRenderer

    w, h = config.width, config.height
    totals: dict[str, float] = {}

    def timed(name, fn, *args):
        start = time.process_time()
        result = fn(*args)
        totals[name] = totals.get(name, 0.0) + time.process_time() - start
        return result

    bank = timed("texture bank (per image of a chunk)", texture_bank, config, 0)
    totals["texture bank (per image of a chunk)"] *= config.count / config.chunk
    with MaskRenderer(w, h, config.render) as r:
        for i in range(config.count):
            rng = np.random.default_rng([config.seed, 1, i])
            layout = timed("layout", random_layout, rng, config.layout, w, h, bank)
            r._gl.make_current()
            timed("texture upload", r._upload_textures, layout)
            timed("scene fill", r._fill_geoms, layout)
            r._set_lights(layout.lights)
            r._set_camera(layout.camera)
            rgb = timed("RGB pass", r._draw_rgb, layout.shadows)
            ids = timed("label pass", r._draw_segments)
            photo = timed("photo effects", photo_effects, rgb, rng, config.photo)
            timed("PNG write (3 files)", encode_pngs, photo, ids)
    return {k: 1000.0 * v / config.count for k, v in totals.items()}


def encode_pngs(rgb: np.ndarray, ids: np.ndarray) -> None:
    """Encode the three PNGs of one image as the dataset writer does."""
    labels = (ids & 0xFF).astype(np.uint8)
    for image in (rgb, labels, labels):
        cv2.imencode(".png", image, PNG_PARAMS)


def baseline_config(config: MaskDatasetConfig) -> MaskDatasetConfig:
    """This generator with the first pass's scene geometry: every capsule of the centre lines,
    no chain simplification, no tube meshes."""
    layout = dataclasses.replace(config.layout, chain_tolerance_px=0.0, tubes=False)
    return dataclasses.replace(config, layout=layout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--count", type=int, default=96, help="images per run (default 96)")
    parser.add_argument("--size", type=int, default=512, help="square image side (default 512)")
    parser.add_argument("--stages", type=int, default=16, help="images for the stage times")
    parser.add_argument(
        "--baseline", action="store_true", help="also time the first-pass settings (slow)"
    )
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    if args.quick:
        args.count, args.size, args.stages = 2, 128, 1
    config = MaskDatasetConfig(count=args.count, width=args.size, height=args.size, seed=12345)
    configs = {"this generator": config}
    if args.baseline:
        configs["every capsule, no tubes"] = baseline_config(config)
    size = f"{args.size}x{args.size}"
    rates = {}
    with tempfile.TemporaryDirectory(prefix="bench_mask_render_") as tmp:
        for name, cfg in configs.items():
            for jobs in (1, 2):
                rate, cpu = render_rate(Path(tmp), cfg, jobs)
                rates[name, jobs] = rate, cpu
                print(
                    f"{name}: simulate masks {size}, {args.count} images, --jobs {jobs}: "
                    f"{rate:.2f} images/s, {cpu:.0f} CPU ms per image "
                    f"(two free cores: at most {2000 / cpu:.1f} images/s)",
                    flush=True,
                )
    stages = render_stages(dataclasses.replace(config, count=args.stages))
    print(
        f"generator stages, CPU ms per {size} image: "
        + ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
        + f"; sum {sum(stages.values()):.1f}"
    )
    rate, cpu = rates["this generator", 2]
    headline = Headline(
        "mask",
        f"`cablekit simulate masks`, {size}, {args.count} images, two processes",
        f"{rate:.2f} images/s (two free cores from CPU time: {2000 / cpu:.1f} images/s)",
        rate / 10.0,
        "the 10 images/s target",
        ">= 10 images/s at 512x512 on two cores (an absolute budget: ratio >= 1x)"
        if args.size == 512
        else "none set (the target is at 512x512)",
        1.0 if args.size == 512 else None,
    )
    report([headline], args, machine)


if __name__ == "__main__":
    main()
