"""Speed of grasp sampling (Algorithm 1 of the MCor paper) on a 1280 x 720 vote image.

Prints milliseconds per proposal (target <= 50 ms) for the default sampler and
for the literal Algorithm 1 loop (``retry_spacing_px=0``), and the speed-up of
the vectorised distance ordering over a per-pixel Python loop. ``--quick``
runs the same on a 320 x 180 vote image once.

    .venv/bin/python benchmarks/bench_grasp.py [--repeats 3] [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np
from machine import Headline, add_arguments, machine_line, report

from cablekit.camera import Camera
from cablekit.grasp.sampler import (
    GraspSampler,
    GraspSamplerConfig,
    candidate_points,
    pixels_by_grasp_distance,
)


def synthetic_scene(
    rng: np.random.Generator, scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray, Camera, np.ndarray]:
    """Vote image (0-4) of a partly segmented cable plus clutter, depth, camera, a previous grasp.

    ``scale`` 1 is the 1280 x 720 image; lengths in pixels scale with it.
    """
    cam = Camera.cmcor_default(round(1280 * scale), round(720 * scale))
    h, w = cam.height, cam.width
    votes = np.zeros((h, w), np.uint8)

    def px(x: float) -> int:
        return max(1, round(x * scale))

    # the explored cable: a smooth curve, 12 px wide, votes 1-4 along it
    t = np.linspace(0, 1, 400)
    u = scale * (100 + 1000 * t)
    v = scale * (360 + 200 * np.sin(2 * np.pi * t) + 40 * np.cos(5 * np.pi * t))
    pts = np.column_stack([u, v]).astype(np.int32)
    for k, level in enumerate([1, 2, 4, 3, 2, 1, 3, 2]):
        seg = pts[k * 50 : (k + 1) * 50 + 1]
        cv2.polylines(votes, [seg], False, int(level), px(12))
    # a neighbouring cable perturbed now and then (1 vote), specks, blobs
    shifted = np.column_stack([u, v + px(120)]).astype(np.int32)[100:300]
    cv2.polylines(votes, [shifted], False, 1, px(9))
    for _ in range(300):
        c = rng.integers([0, 0], [w, h])
        cv2.circle(votes, (int(c[0]), int(c[1])), px(rng.integers(1, 4)), 1, -1)
    for _ in range(6):
        c = rng.integers([px(50), px(50)], [w - px(50), h - px(50)])
        radius = px(rng.integers(15, 40))
        cv2.circle(votes, (int(c[0]), int(c[1])), radius, int(rng.integers(1, 3)), -1)
    depth = np.full((h, w), 0.75, np.float32)
    depth[votes > 0] = 0.74
    holes = rng.random((h, w)) < 0.05
    depth[holes] = 0.0
    grasp_uv = pts[120].astype(float)
    previous = cam.backproject(grasp_uv[None], np.array([0.74]))
    return votes, depth, cam, previous


def time_sampler(votes, depth, cam, previous, config, repeats):
    """Best of ``repeats`` runs: (first-proposal ms, slowest-proposal ms, total ms, proposals, tried).

    The run ends with the ``next_proposal()`` call that returns None.
    """
    best = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sampler = GraspSampler(votes, depth, cam, previous, config, np.random.default_rng(0))
        stamps = [t0]
        while sampler.next_proposal() is not None:
            stamps.append(time.perf_counter())
        stamps.append(time.perf_counter())
        gaps = np.diff(stamps) * 1e3
        n = len(stamps) - 2
        run = (gaps[0], gaps[:-1].max(), (stamps[-1] - t0) * 1e3, n, sampler.stats.tried)
        best = run if best is None or run[2] < best[2] else best
    return best


def loop_distance_order(points, previous, min_distance):
    """Straightforward reference: distance per pixel in a Python loop, then sort."""
    dist = []
    for p in points:
        dist.append(min(float(np.sqrt(((p - g) ** 2).sum())) for g in previous))
    dist = np.array(dist)
    keep = np.nonzero(dist >= min_distance)[0]
    return keep[np.argsort(-dist[keep], kind="stable")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    add_arguments(parser)
    args = parser.parse_args()
    machine = machine_line()
    print(machine)
    if args.quick:
        args.repeats = 1
    votes, depth, cam, previous = synthetic_scene(
        np.random.default_rng(0), 0.25 if args.quick else 1
    )
    print(
        f"vote image {votes.shape[1]}x{votes.shape[0]}, {int((votes > 0).sum())} voted pixels, "
        f"levels 1-{int(votes.max())}, 1 previous grasp"
    )
    per_proposal = {}
    for name, cfg in [
        ("default (retry_spacing_px=2)", GraspSamplerConfig()),
        ("literal Algorithm 1 (retry_spacing_px=0)", GraspSamplerConfig(retry_spacing_px=0)),
    ]:
        first, slowest, total, n, tried = time_sampler(
            votes, depth, cam, previous, cfg, args.repeats
        )
        per_proposal[name] = total / max(n, 1)
        print(
            f"{name}: {n} proposals, {tried} pixels tried; first {first:.1f} ms, "
            f"slowest {slowest:.1f} ms; all {total:.0f} ms = {total / max(n, 1):.1f} ms "
            f"per proposal (target <= 50: {50 / (total / max(n, 1)):.1f}x under)"
        )
    rows, cols = np.nonzero(votes > 0)
    pts = candidate_points(rows, cols, depth, cam)
    t0 = time.perf_counter()
    order_vec, _ = pixels_by_grasp_distance(pts, previous, 0.1)
    t1 = time.perf_counter()
    order_loop = loop_distance_order(pts, previous, 0.1)
    t2 = time.perf_counter()
    assert np.array_equal(order_vec, order_loop)
    print(
        f"distance ordering of {len(pts)} pixels: vectorised {1e3 * (t1 - t0):.1f} ms, "
        f"Python loop {1e3 * (t2 - t1):.0f} ms ({(t2 - t1) / (t1 - t0):.0f}x)"
    )
    ms = per_proposal["default (retry_spacing_px=2)"]
    literal = per_proposal["literal Algorithm 1 (retry_spacing_px=0)"]
    where = f"{votes.shape[1]}x{votes.shape[0]} vote image"
    headlines = [
        Headline("grasp", f"grasp sampling (Algorithm 1), default sampler, {where}",
                 f"{ms:.1f} ms per proposal", 50.0 / ms, "under the 50 ms budget",
                 "<= 50 ms per proposal (an absolute budget: ratio >= 1x)", 1.0),
        Headline("grasp", f"default sampler against the literal Algorithm 1 loop, {where}",
                 f"{ms:.1f} ms vs {literal:.1f} ms per proposal", literal / ms,
                 "faster than the literal loop"),
    ]  # fmt: skip
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
