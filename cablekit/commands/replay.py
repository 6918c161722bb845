"""``cablekit replay SEQUENCE|BAG --out DIR [--realtime]``: online segmentation, replayed.

The kept frames go to the online session (``segment --online``) as a robot
would deliver them: with ``--realtime`` at their recorded times (a bag's stamps,
an imported sequence's ``import_report.json``, else ``--frame-rate``), without
it as fast as possible. Prints whether stage 1 kept up during each action
(frames behind) and the latency after the target image, as tables, and writes
``segment``'s result folder with a ``replay`` block in ``result.json``.

The work is :mod:`cablekit.replay` (a bag is imported into a temporary folder
first); this module parses, calls, prints and exits.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from cablekit.commands.common import with_option_names
from cablekit.commands.import_bag import add_bag_arguments
from cablekit.commands.segment import (
    OPTION_NAMES,
    add_segment_arguments,
    advance_bar,
    options_from_args,
    print_summary,
)
from cablekit.errors import CablekitError, InputError

#: The options of the replay's own settings, for the messages.
REPLAY_NAMES = {**OPTION_NAMES, "speed": "--speed", "frame_rate": "--frame-rate"}


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the ``replay`` sub-command."""
    p = subparsers.add_parser(
        "replay",
        help="replay a sequence or bag into online segmentation at its recorded times",
        description="Feed the frames of a CMCor sequence folder or a bag (read as import-bag "
        "does) to the online segmentation (segment --online): with --realtime at their "
        "recorded times, else as fast as possible. Prints per action whether stage 1 kept up "
        "with the motion (frames queued but not yet flowed at each delivery) and the latency "
        "from the target image to the result; writes segment's result folder, with a replay "
        "block in result.json.",
        epilog="Example: cablekit replay run.mcap --out seg --realtime",
    )
    p.add_argument(
        "source",
        type=Path,
        metavar="SEQUENCE|BAG",
        help="a CMCor sequence folder, a .mcap / .db3 / .bag file or a rosbag2 folder",
    )
    add_segment_arguments(p)
    r = p.add_argument_group("replay")
    r.add_argument(
        "--realtime",
        action="store_true",
        help="give each frame at its recorded time (default: as fast as possible, the target "
        "once both stages caught up)",
    )
    r.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="X",
        help="with --realtime, replay X times faster than recorded (default: 1)",
    )
    r.add_argument(
        "--frame-rate",
        type=float,
        default=15.0,
        metavar="HZ",
        help="frames per second of a sequence without recorded stamps (default: 15)",
    )
    before = set(p._actions)
    add_bag_arguments(p, segment_names=True)
    bag_options = {a.dest: (a.option_strings[0], a.default) for a in p._actions if a not in before}
    p.set_defaults(func=run, online=True, bag_options=bag_options)


def run(args: argparse.Namespace) -> int:
    """Replay one sequence or bag and write its result folder; returns the exit status."""
    from cablekit.interactive.result_folder import check_result_directory
    from cablekit.replay import ReplayOptions, replay_folder, replay_input, write_folder_replay

    check_result_directory(args.out)
    if args.speed != 1.0 and not args.realtime:
        raise InputError(
            "--speed: applies with --realtime (without it, frames go as fast as possible)"
        )
    bars: list[tqdm] = []
    try:
        options = options_from_args(args)
        replay = ReplayOptions(realtime=args.realtime, speed=args.speed, frame_rate=args.frame_rate)
        with replay_input(args.source, args.out, _import_config(args), _import_bar(bars)) as seq:
            done = replay_folder(
                seq,
                options,
                replay,
                progress=lambda n, total: _advance(bars, args.source.name, n, total),
                warn=lambda line: print(f"cablekit replay: warning: {line}", file=sys.stderr),
            )
            _close(bars)
            write_folder_replay(args.out, done, args.source)
    except CablekitError as exc:
        exc = with_option_names(exc, REPLAY_NAMES)
        text = str(exc).replace("(see --list)", f"(see cablekit import-bag {args.source} --list)")
        raise type(exc)(text) from None
    finally:
        _close(bars)
    print_summary(done.segmentation, args.out)
    print(f"replay: {_mode(done)}")
    for line in backlog_table(done.report) + latency_table(done.report):
        print(line)
    return 0


def _import_config(args: argparse.Namespace):
    """How to read a bag source (None for a sequence folder, which takes no bag option)."""
    from cablekit.commands.import_bag import import_config
    from cablekit.replay import source_kind

    if source_kind(args.source) == "bag":
        return import_config(args, args.source, threads=2)
    for dest, (option, default) in args.bag_options.items():
        if getattr(args, dest) != default:
            raise InputError(f"{option}: applies to a bag; {args.source} is a sequence folder")
    return None


def _mode(done) -> str:
    report = done.report
    if not report.realtime:
        return f"{len(report.deliveries)} frames as fast as possible (recorded times: {done.times})"
    return (
        f"{len(report.deliveries)} frames at their recorded times ({done.times}, x{report.speed:g}; "
        f"camera interval {1e3 * report.camera_interval_s:.1f} ms)"
    )


def backlog_table(report) -> list[str]:
    """Per action: frames, kept-frame interval, stage 1 per frame, frames behind, kept up."""
    lines = [
        "| action | frames | kept-frame interval | stage 1 per frame | max frames behind "
        "| behind at end | given late by | kept up |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for a in report.actions:
        kept_up = ("yes" if a.kept_up else "no") if report.realtime else "- (not timed)"
        late = f"{a.late_s:.3f} s" if report.realtime else "-"
        lines.append(
            f"| {a.action} | {len(a.frames_behind)} | {1e3 * a.kept_interval_s:.1f} ms "
            f"| {1e3 * a.stage1_s_per_frame:.1f} ms | {max(a.frames_behind, default=0)} "
            f"| {a.behind_at_end} | {late} | {kept_up} |"
        )
    return lines


def latency_table(report) -> list[str]:
    """The latency after the target image and what it was spent on, seconds."""
    t = report.latency()
    rows = [
        ("target image -> result", t["result_s"]),
        (f"  target -> reference flows ({t['target_flows']})", t["target_flow_s"]),
        ("  mapping into the target frame", t["mapping_s"]),
        ("cable prior of the target image", t["prior_s"]),
        ("target image -> result and prior", t["with_prior_s"]),
    ]
    if not report.realtime:
        rows.insert(0, ("waited for stage 1 before the target", t["caught_up_s"]))
    elif t["target_late_s"] > 0.0005:  # a full queue held the frames back
        rows.insert(0, ("target image given later than recorded by", t["target_late_s"]))
        rows.append(("recorded target time -> result and prior", t["from_recorded_s"]))
    return ["", "| latency | s |", "|---|---|", *(f"| {k} | {v:.3f} |" for k, v in rows)]


def _advance(bars: list[tqdm], name: str, done: int, total: int) -> None:
    if bars and bars[0].desc != f"replay {name}":
        _close(bars)
    advance_bar(bars, f"replay {name}", done, total)


def _import_bar(bars: list[tqdm]):
    """``progress(stage, done, total)`` of the bag import: one bar per stage."""

    def progress(stage: str, done: int, total: int) -> None:
        desc = "read bag" if stage == "index" else "import frames"
        if bars and bars[0].desc != desc:
            _close(bars)
        if not bars:
            bars.append(tqdm(desc=desc, total=total, unit="msg", file=sys.stderr))
        bars[0].update(done - bars[0].n)

    return progress


def _close(bars: list[tqdm]) -> None:
    for bar in bars:
        bar.close()
    bars.clear()
