"""Import speed of ``cablekit import-bag`` on a 400-frame 1280x720 recording.

1. Writes a synthetic recording (textured colour ``Image`` rgb8, 16UC1 depth,
   ``CameraInfo``, TF gripper at the image rate, the camera in ``/tf_static``,
   an action topic) with :func:`cablekit.io.bags_write.write_sequence_bag`, as
   a ROS 2 MCAP bag (``--storage`` for sqlite3 or ROS 1);
2. times, in this one run: reading every message of the bag and deserialising
   it (the floor any importer pays), the first pass of the import (stamps,
   synchronisation, TF) and the whole import (both passes, PNG encoding and the
   atomic sequence folder);
3. prints seconds, frames/s and the import's cost relative to the bare read.

The headline figure is the import rate against the camera rate (15 frames/s).
``--quick``: 12 frames at 320x180.

Usage::

    .venv/bin/python benchmarks/bench_bags.py [--out /tmp/bench_bags] \
        [--frames 400 --width 1280 --height 720 --storage mcap] [--keep] [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import shutil
import time
from pathlib import Path

import numpy as np
from machine import FRAME_INTERVAL_MS, Headline, add_arguments, machine_line, report

from cablekit.camera import Camera
from cablekit.sequence import Frame, Sequence, SequenceMetadata

try:
    from cablekit.io.bags import open_bag
    from cablekit.io.bags_import import import_bag
    from cablekit.io.bags_read import BagTopics, ImportConfig, bag_connections, read_index
    from cablekit.io.bags_write import TOPICS, SequenceBagOptions, write_sequence_bag
except ImportError as exc:  # the [bags] extra (rosbags) is missing
    MISSING = str(exc)
else:
    MISSING = ""


def trajectory(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Approach, two back-and-forth actions along two directions, retreat; ids per frame."""
    pos = np.tile([0.5, 0.1, 0.3], (n, 1))
    actions = np.full(n, -1)
    q = n // 8
    pos[:q, 2] += np.linspace(0.2, 0.0, q)
    for k, axis in enumerate(([1.0, 0.0, 0.0], [0.0, 0.6, 0.8])):
        span = slice((2 + 2 * k) * q, (3 + 2 * k) * q + q // 2)
        m = span.stop - span.start
        pos[span] += 0.02 * np.sin(np.linspace(0, 6 * np.pi, m))[:, None] * np.asarray(axis)
        actions[span] = k
    pos[7 * q :, 2] += np.linspace(0.0, 0.2, n - 7 * q)
    return pos, actions


def synthetic_sequence(n: int, width: int, height: int) -> Sequence:
    """A lazily generated recording: a textured scene shifting by one pixel per frame."""
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:height, 0:width]
    base = np.stack([(xx * 0.2) % 255, (yy * 0.3) % 255, ((xx + yy) * 0.1) % 255], axis=2)
    base = (base + rng.normal(0, 12, base.shape)).clip(0, 255).astype(np.uint8)
    depth = (0.8 + 0.0002 * yy + rng.normal(0, 0.002, yy.shape)).astype(np.float32)
    pos, actions = trajectory(n)
    cam = Camera.cmcor_default(width, height)

    def load(i: int) -> Frame:
        return Frame(
            i, np.roll(base, i, axis=1), np.roll(depth, i, axis=1), None, pos[i], int(actions[i])
        )

    meta = SequenceMetadata((width, height), cam.K, np.eye(4))
    return Sequence("bench", actions, pos, meta, load)


def bare_read(bag: Path) -> int:
    """Read and deserialise every message; returns the message count."""
    count = 0
    with open_bag(bag) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            count += 1
    return count


def png_floor(sequence: Sequence, frames: int) -> float:
    """Seconds per frame to PNG-encode colour and depth (one thread): the CMCor format's own cost."""
    import cv2

    from cablekit.io.images import depth_to_millimetres

    t = time.perf_counter()
    for i in range(frames):
        f = sequence[i]
        cv2.imencode(".png", cv2.cvtColor(f.rgb, cv2.COLOR_RGB2BGR))
        cv2.imencode(".png", depth_to_millimetres(f.depth))
    return (time.perf_counter() - t) / frames


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--out", type=Path, help="scratch folder (default: a new temporary one, removed)"
    )
    p.add_argument("--frames", type=int, default=400)
    p.add_argument("--width", type=int, default=1280)
    p.add_argument("--height", type=int, default=720)
    p.add_argument("--storage", choices=("mcap", "sqlite3", "ros1"), default="mcap")
    p.add_argument("--keep", action="store_true", help="keep the bag and the sequence")
    add_arguments(p)
    args = p.parse_args()
    machine = machine_line()
    print(machine)
    if MISSING:
        print(f"note: the [bags] extra is not installed ({MISSING}): every row skipped")
        report([], args, machine)
        return
    if args.quick:
        args.frames, args.width, args.height = 12, 320, 180
    scratch = args.out is None
    if scratch:
        import tempfile

        args.out = Path(tempfile.mkdtemp(prefix="bench_bags_"))
    args.out.mkdir(parents=True, exist_ok=True)
    bag = args.out / ("bench.bag" if args.storage == "ros1" else "bench_bag")
    seq_dir = args.out / "bench_sequence"
    # an earlier run's bag and sequence are replaced by the writers themselves, which refuse
    # anything cablekit did not write (check_bag_target, the sequence's owner file)
    sequence = synthetic_sequence(args.frames, args.width, args.height)
    t = time.perf_counter()
    write_sequence_bag(sequence, bag, SequenceBagOptions(args.storage))
    size = sum(f.stat().st_size for f in ([bag] if bag.is_file() else bag.iterdir()))
    print(f"wrote {args.frames} frames {args.width}x{args.height} as {args.storage}: "
          f"{size / 1e9:.2f} GB in {time.perf_counter() - t:.1f} s")  # fmt: skip

    t = time.perf_counter()
    count = bare_read(bag)
    t_read = time.perf_counter() - t
    topics = BagTopics(
        TOPICS["colour"], TOPICS["camera_info"], TOPICS["depth"], actions=TOPICS["actions"]
    )
    config = ImportConfig(topics)
    t = time.perf_counter()
    with open_bag(bag) as reader:
        read_index(reader, bag_connections(reader, config), None)
    t_index = time.perf_counter() - t
    t = time.perf_counter()
    summary = import_bag(bag, seq_dir, config)
    t_import = time.perf_counter() - t
    n = summary.frames
    png = png_floor(sequence, min(20, args.frames))
    print(
        f"bare read + deserialise   {t_read:7.2f} s  {count} messages  {args.frames / t_read:7.1f} frames/s"
    )
    print(
        f"import, first pass        {t_index:7.2f} s                  {args.frames / t_index:7.1f} frames/s"
    )
    print(f"import-bag, whole         {t_import:7.2f} s  {n} frames     {n / t_import:7.1f} frames/s "
          f"({t_import / t_read:.1f}x the bare read; PNG encoding of colour + depth is the rest)")  # fmt: skip
    print(f"PNG encoding alone        {png * 1000:7.1f} ms per frame (colour + depth, one thread): "
          f"{png * n:.1f} s of the import's work; --threads {config.threads} spreads it")  # fmt: skip
    print(summary.summary())
    rate = n / t_import
    headlines = [
        Headline(
            "bags", f"`cablekit import-bag`, {n} frames {args.width}x{args.height} {args.storage}, "
            "whole import", f"{rate:.1f} frames/s ({t_import:.2f} s; bare read {t_read:.2f} s)",
            rate * FRAME_INTERVAL_MS / 1e3, "the camera rate (15 frames/s)",
        )
    ]  # fmt: skip
    if not args.keep:
        shutil.rmtree(seq_dir, ignore_errors=True)
        if bag.is_dir():
            shutil.rmtree(bag)
        else:
            bag.unlink()
        if scratch:
            shutil.rmtree(args.out, ignore_errors=True)
    report(headlines, args, machine)


if __name__ == "__main__":
    main()
