"""Speed of grasp sampling (Algorithm 1 of the MCor paper) on a 1280 x 720 vote image.

Prints milliseconds per proposal (target <= 50 ms) for the default sampler and
for the literal Algorithm 1 loop (``retry_spacing_px=0``), and the speed-up of
the vectorised distance ordering over a per-pixel Python loop.

    .venv/bin/python benchmarks/bench_grasp.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from cablekit.camera import Camera
from cablekit.grasp.sampler import (
    GraspSampler,
    GraspSamplerConfig,
    candidate_points,
    pixels_by_grasp_distance,
)


def synthetic_scene(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, Camera, np.ndarray]:
    """Vote image (0-4) of a partly segmented cable plus clutter, depth, camera, a previous grasp."""
    cam = Camera.cmcor_default()
    h, w = cam.height, cam.width
    votes = np.zeros((h, w), np.uint8)
    # the explored cable: a smooth curve, 12 px wide, votes 1-4 along it
    t = np.linspace(0, 1, 400)
    u = 100 + 1000 * t
    v = 360 + 200 * np.sin(2 * np.pi * t) + 40 * np.cos(5 * np.pi * t)
    pts = np.column_stack([u, v]).astype(np.int32)
    for k, level in enumerate([1, 2, 4, 3, 2, 1, 3, 2]):
        seg = pts[k * 50 : (k + 1) * 50 + 1]
        cv2.polylines(votes, [seg], False, int(level), 12)
    # a neighbouring cable perturbed now and then (1 vote), specks, blobs
    cv2.polylines(votes, [np.column_stack([u, v + 120]).astype(np.int32)[100:300]], False, 1, 9)
    for _ in range(300):
        c = rng.integers([0, 0], [w, h])
        cv2.circle(votes, (int(c[0]), int(c[1])), int(rng.integers(1, 4)), 1, -1)
    for _ in range(6):
        c = rng.integers([50, 50], [w - 50, h - 50])
        cv2.circle(
            votes, (int(c[0]), int(c[1])), int(rng.integers(15, 40)), int(rng.integers(1, 3)), -1
        )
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
    args = parser.parse_args()
    votes, depth, cam, previous = synthetic_scene(np.random.default_rng(0))
    print(
        f"vote image {votes.shape[1]}x{votes.shape[0]}, {int((votes > 0).sum())} voted pixels, "
        f"levels 1-{int(votes.max())}, 1 previous grasp"
    )
    for name, cfg in [
        ("default (retry_spacing_px=2)", GraspSamplerConfig()),
        ("literal Algorithm 1 (retry_spacing_px=0)", GraspSamplerConfig(retry_spacing_px=0)),
    ]:
        first, slowest, total, n, tried = time_sampler(
            votes, depth, cam, previous, cfg, args.repeats
        )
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


if __name__ == "__main__":
    main()
