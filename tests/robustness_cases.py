"""The robustness case table: malformed inputs, bad options, existing outputs, interrupts.

Shared by ``tests/test_robustness.py`` (asserts every case) and
``tools/robustness_report.py`` (prints the counts). Each :class:`Case` builds its
input in its own folder from small base inputs made once (:class:`Bases`: a
simulated 64x36 sequence, a two-sequence dataset made from it, a multi-view
capture of drawn tubes, a longer synthetic sequence for Ctrl-C), runs one
``cablekit`` command line and is judged by :func:`judge`: the expected exit
status (2 for bad input, 130 for SIGINT, 0 with a warning for unusable but
well-formed input), at most 2 lines on stderr, no traceback, no abort and no
lost user file.

Most cases run in-process (``cablekit.cli.main``); those about aborts,
signals, pipes and C libraries' own stderr lines (libpng) run the real
``cablekit`` command in a subprocess. Cases marked ``slow`` (signals to
``simulate dataset``, SIGKILL and a rerun) are run by the report and skipped
by ``tests/test_robustness.py`` unless ``CABLEKIT_SLOW_CASES=1``.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import traceback
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from executor_tasks import default_sigint

#: Outcome classes, in the order the report prints them.
OUTCOMES = ("clean", "traceback", "abort", "silent", "lost data", "hang", "other")

#: Branches that fix a case listed in the harness but outside this branch's files.


@dataclass
class Bases:
    """The base inputs every case copies from (made once per session)."""

    root: Path
    sequence: Path = field(init=False)
    dataset: Path = field(init=False)
    multiview: Path = field(init=False)
    long_sequence: Path = field(init=False)
    bag: Path = field(init=False)
    result: Path = field(init=False)
    mask_data: Path = field(init=False)

    def __post_init__(self) -> None:
        self.sequence = self.root / "seq"
        self.dataset = self.root / "dataset"
        self.multiview = self.root / "mv"
        self.long_sequence = self.root / "long_seq"
        self.bag = self.root / "seq.mcap"
        self.result = self.root / "result"
        self.mask_data = self.root / "mask_data"


def make_bases(root: Path) -> Bases:
    """Simulate the base sequence and derive the dataset, multi-view, bag, result and
    mask-dataset inputs (~20 s)."""
    from cablekit.cli import main

    bases = Bases(Path(root))
    bases.root.mkdir(parents=True, exist_ok=True)
    tiny = ["--width", "64", "--height", "36", "--frames-per-period", "4", "--seed", "3"]
    masks = ["--count", "2", "--width", "64", "--height", "64"]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "sequence", "--out", str(bases.sequence), *tiny]) == 0
        assert main(["export-bag", str(bases.sequence), "--out", str(bases.bag)]) == 0
        assert main(["segment", str(bases.sequence), "--out", str(bases.result)]) == 0
        assert main(["simulate", "masks", "--out", str(bases.mask_data), *masks]) == 0
    _write_dataset(bases.sequence, bases.dataset)
    _write_multiview(bases.multiview)
    _write_long_sequence(bases.long_sequence)
    return bases


def _write_dataset(sequence: Path, root: Path) -> None:
    """A CMCor dataset of two copies of ``sequence`` (validation sim_v, test sim_t)."""
    from cablekit.io import (
        MULTIGRASP_FILE,
        read_json,
        read_mask,
        write_annotation,
        write_multigrasp,
    )

    report = read_json(sequence / "ground_truth" / "cables.json")
    target = int(report["target_index"])  # type: ignore[index]
    cable = int(report["grasp"]["cable"])  # type: ignore[index]
    mask = read_mask(sequence / "ground_truth" / f"instance_mask_{cable:02d}.png")
    for name, split in (("sim_v", "validation"), ("sim_t", "test")):
        shutil.copytree(sequence, root / "motion_correlation_buffers" / name)
        write_annotation(root, split, name, target, mask)
    write_multigrasp(root / MULTIGRASP_FILE, [["sim_v"], ["sim_t"]])


def _write_multiview(path: Path) -> None:
    """A 5-view linear capture (160x120) of a red tube, one held-out view."""
    import cv2

    from cablekit.camera import Camera
    from cablekit.io.multiview import MultiviewCapture, write_multiview
    from cablekit.multiview.trajectory import LinearTrajectory, look_at

    cam = Camera.from_intrinsics(150.0, 150.0, 79.5, 59.5, 160, 120)
    s = np.linspace(-0.1, 0.1, 300)
    truth = np.column_stack(
        [s, 0.02 * np.cos(np.pi * s / 0.2), 0.2 - 0.03 * np.cos(np.pi * s / 0.2)]
    )
    ref = look_at([0, 0, 0.48], [0, 0, 0.18], [0, 1, 0])
    cams = [cam.with_pose(T) for T in LinearTrajectory(ref).poses(5)]
    masks, images = [], []
    for c in cams:
        uv, _ = c.project(truth)
        m = np.zeros((c.height, c.width), np.uint8)
        pts = np.round(uv * 16).astype(np.int32)
        for a, b in itertools.pairwise(pts):
            cv2.line(m, tuple(a), tuple(b), 1, thickness=3, shift=4)
        masks.append(m.astype(bool))
        images.append(np.where(m[..., None] > 0, np.uint8([190, 40, 35]), np.uint8(215)))
    held = np.zeros(len(cams), dtype=bool)
    held[-1] = True
    capture = MultiviewCapture(
        cameras=cams,
        images=[im.astype(np.uint8) for im in images],
        masks=masks,
        held_out=held,
        cable_color=(190, 40, 35),
        ground_truth=truth,
    )
    write_multiview(path, capture)


def _write_long_sequence(path: Path, repeats: int = 12) -> None:
    """A synthetic 320x240 sequence whose action images repeat ``repeats`` times (~480 samples).

    The few distinct images are written once and hard-linked, so the sequence is
    cheap to make but takes seconds to segment: long enough to be interrupted.
    """
    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic import SyntheticSpec, write_synthetic_sequence

    short = path.with_name(path.name + "_short")
    spec = SyntheticSpec(size=(320, 240), step=0.004, periods=1)
    write_synthetic_sequence(short, spec)
    data = json.loads((short / "actions_gripper.json").read_text())
    actions, points = data["action_buffer"], data["ee_point_buffer"]
    active = [i for i, a in enumerate(actions) if a >= 0]
    order = [i for i in range(active[0])]
    for a in dict.fromkeys(actions[i] for i in active):
        block = [i for i in active if actions[i] == a]
        order += block * repeats
    order += [i for i in range(active[-1] + 1, len(actions))]
    path.mkdir()
    for new, old in enumerate(order):
        os.link(short / f"rgb_{old:08d}.png", path / f"rgb_{new:08d}.png")
    shutil.copy(short / "grasped_cable_00000000.png", path)
    data["action_buffer"] = [actions[i] for i in order]
    data["ee_point_buffer"] = [points[i] for i in order]
    (path / "actions_gripper.json").write_text(json.dumps(data))


# --- input edits ---------------------------------------------------------------------------


def copy_sequence(bases: Bases, work: Path, name: str = "seq") -> Path:
    dst = work / name
    shutil.copytree(bases.sequence, dst)
    return dst


def edit_actions(seq: Path, edit: Callable[[dict], object]) -> Path:
    """Apply ``edit`` to the sequence's actions_gripper.json (in place)."""
    path = seq / "actions_gripper.json"
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    return seq


def truncate(path: Path, keep: int = 60) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:keep])


def first_action_frame(seq: Path) -> int:
    actions = json.loads((seq / "actions_gripper.json").read_text())["action_buffer"]
    return next(i for i, a in enumerate(actions) if a is not None and a >= 0)


def _set_action(index: int, value: object) -> Callable[[dict], None]:
    def edit(d: dict) -> None:
        i = first_action_frame_from(d) + index
        d["action_buffer"][i] = value

    return edit


def first_action_frame_from(d: dict) -> int:
    return next(i for i, a in enumerate(d["action_buffer"]) if a is not None and a >= 0)


# --- the case table ------------------------------------------------------------------------


@dataclass
class Case:
    """One robustness case.

    ``build(bases, work)`` makes the input under ``work`` and returns the command
    line (without ``cablekit``); ``expect`` is the exit status a correct cablekit
    gives; ``warning`` a text stderr must hold (exit-0 cases that must not be
    silent); ``keep`` files (relative to ``work``) that must survive with their
    content; ``mode`` "inprocess", "subprocess", "sigint" or "pipe"; ``risky`` cases may
    exhaust memory or hang on an unfixed cablekit, so the report runs them as
    subprocesses with a time limit. Modes ``signal`` (send ``signal``, a
    ``(name, "parent" | "group")`` pair, once a temporary folder exists) and
    ``kill-rerun`` (SIGKILL once a temporary folder exists, then the same command
    again, judged together) test the temporaries a stopped run leaves; ``gone``
    are paths (relative to ``work``) that must not exist afterwards, and
    ``no_temporaries`` checks for ``.*.tmp`` left-overs even when ``expect`` is 0.
    ``slow`` cases are skipped by the default pytest run.
    """

    name: str
    build: Callable[[Bases, Path], list[str]]
    expect: int = 2
    warning: str | None = None
    keep: tuple[str, ...] = ()
    mode: str = "inprocess"
    nonroot: bool = False
    risky: bool = False
    gone: tuple[str, ...] = ()
    no_temporaries: bool = False
    signal: tuple[str, str] | None = None
    slow: bool = False


def _seq_case(name: str, command: str, edit: Callable[[Path], None], **kw) -> Case:
    """A case running ``command`` on a copy of the base sequence changed by ``edit``."""

    def build(bases: Bases, work: Path) -> list[str]:
        seq = copy_sequence(bases, work)
        edit(seq)
        return _command_line(command, seq, work)

    return Case(f"{command}-{name}", build, **kw)


def _command_line(command: str, seq: Path, work: Path) -> list[str]:
    if command == "info":
        return ["info", str(seq)]
    if command == "segment":
        return ["segment", str(seq), "--out", str(work / "result")]
    if command == "flow":
        return ["flow", str(seq), "--out", str(work / "flows"), "--every", "3"]
    raise ValueError(command)


def _actions_edit(edit: Callable[[dict], object]) -> Callable[[Path], None]:
    return lambda seq: edit_actions(seq, edit)


def _bad_json(seq: Path) -> None:
    (seq / "actions_gripper.json").write_text("{not json")


def _remove(rel: str) -> Callable[[Path], None]:
    return lambda seq: (seq / rel).unlink()


def _truncate_kept(kind: str) -> Callable[[Path], None]:
    def edit(seq: Path) -> None:
        truncate(seq / f"{kind}_{first_action_frame(seq):08d}.png")

    return edit


def _garbage_png(seq: Path) -> None:
    (seq / f"rgb_{first_action_frame(seq):08d}.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"x" * 200)


def _non_rigid(d: dict) -> None:
    T = np.asarray(d["robot_base_to_camera_transform"])
    T[:3, :3] *= 600.0
    d["robot_base_to_camera_transform"] = T.tolist()


def _behind_camera(d: dict) -> None:
    d["gripper_depth"] = -0.5


def _huge_gripper(d: dict) -> None:
    i = first_action_frame_from(d)
    d["ee_point_buffer"][i] = [1e308, 0.0, 0.0]


def _nan_gripper(d: dict) -> None:
    d["ee_point_buffer"][first_action_frame_from(d)] = [None, 0.0, 0.0]


def _short_points(d: dict) -> None:
    d["ee_point_buffer"] = d["ee_point_buffer"][:-3]


def _fx_zero(d: dict) -> None:
    d["camera_matrix"][0][0] = 0.0
    d.pop("focal_length", None)


def _infinity(d: dict) -> None:
    d["action_buffer"][first_action_frame_from(d)] = float("inf")


def _crop_outside(d: dict) -> None:
    d["crop_origin"] = [60, 30]


#: actions_gripper.json edits every sequence command must refuse (exit 2).
ACTIONS_EDITS: dict[str, Callable[[dict], object]] = {
    "action-1e20": _set_action(0, 1e20),
    "action-infinity": _infinity,
    "action-0.7": _set_action(0, 0.7),
    "action-string": _set_action(0, "0"),
    "action-true": _set_action(0, True),
    "action-below-minus-one": _set_action(0, -5),
    "scale-factor-1000": lambda d: d.update(scale_factor=1000),
    "scale-factor-zero": lambda d: d.update(scale_factor=0),
    "poor-arm-masks-string": lambda d: d.update(poor_arm_masks="false"),
    "non-rigid-transform": _non_rigid,
    "gripper-depth-negative": _behind_camera,
    "gripper-1e308": _huge_gripper,
    "focal-zero": lambda d: d.update(focal_length=0),
    "fx-zero": _fx_zero,
    "camera-matrix-shape": lambda d: d.update(camera_matrix=[[1, 0], [0, 1]]),
    "crop-size-strings": lambda d: d.update(crop_size=["a", "b"]),
    "action-buffer-not-list": lambda d: d.update(action_buffer=5),
    "points-length-mismatch": _short_points,
    "gripper-missing-during-action": _nan_gripper,
}


def _top_level_list(seq: Path) -> None:
    (seq / "actions_gripper.json").write_text("[1, 2, 3]")


#: Whole-sequence breakages every sequence command must refuse.
SEQUENCE_EDITS: dict[str, Callable[[Path], None]] = {
    "actions-missing": _remove("actions_gripper.json"),
    "actions-not-json": _bad_json,
    "actions-a-list": _top_level_list,
    "rgb-missing": _remove("rgb_00000005.png"),
    "rgb-first-truncated": lambda seq: truncate(seq / "rgb_00000000.png"),
    "rgb-target-truncated": lambda seq: truncate(seq / "rgb_00000067.png"),
}


def _empty_dir(bases: Bases, work: Path, command: str) -> list[str]:
    (work / "empty").mkdir()
    return _command_line(command, work / "empty", work)


def _missing_dir(bases: Bases, work: Path, command: str) -> list[str]:
    return _command_line(command, work / "nope", work)


def _file_as_sequence(bases: Bases, work: Path, command: str) -> list[str]:
    (work / "file").write_text("x")
    return _command_line(command, work / "file", work)


def _sequence_cases() -> list[Case]:
    cases = []
    for command in ("info", "segment", "flow"):
        for name, edit in ACTIONS_EDITS.items():
            risky = name == "scale-factor-1000"
            cases.append(_seq_case(name, command, _actions_edit(edit), risky=risky))
        for name, sedit in SEQUENCE_EDITS.items():
            # info reads image 0 and the headers; segment and flow read the target, not image 0.
            if name == ("rgb-target-truncated" if command == "info" else "rgb-first-truncated"):
                continue
            cases.append(_seq_case(name, command, sedit))
        for name, build in (
            ("empty-folder", _empty_dir),
            ("missing-folder", _missing_dir),
            ("file-not-folder", _file_as_sequence),
        ):
            cases.append(Case(f"{command}-{name}", lambda b, w, c=command, f=build: f(b, w, c)))
    cases.append(_seq_case("crop-outside-image", "segment", _actions_edit(_crop_outside)))
    cases.append(_seq_case("crop-outside-image", "flow", _actions_edit(_crop_outside)))
    # A corrupt kept frame: the worker threads must be stopped (exit 2, not abort 134).
    for kind in ("rgb", "depth", "arm"):
        cases.append(_seq_case(f"{kind}-kept-truncated", "segment", _truncate_kept(kind),
                               mode="subprocess"))  # fmt: skip
    cases.append(_seq_case("rgb-kept-garbage", "segment", _garbage_png, mode="subprocess"))
    cases.append(_seq_case("rgb-kept-truncated", "flow", _truncate_kept("rgb"),
                           mode="subprocess"))  # fmt: skip
    return cases


def _warning_cases() -> list[Case]:
    """Well-formed but unusable actions: exit 0, with a warning on stderr."""

    def target_in_action(d: dict) -> None:
        d["action_buffer"][-1] = d["action_buffer"][first_action_frame_from(d)]

    def one_sample(d: dict) -> None:
        i = first_action_frame_from(d)
        a = d["action_buffer"][i]
        d["action_buffer"] = [
            x if (x != a or j == i) else -1 for j, x in enumerate(d["action_buffer"])
        ]

    def no_motion(d: dict) -> None:
        i = first_action_frame_from(d)
        a = d["action_buffer"][i]
        for j, x in enumerate(d["action_buffer"]):
            if x == a:
                d["ee_point_buffer"][j] = d["ee_point_buffer"][i]

    cases = []
    for name, edit, text in (
        ("target-in-action", target_in_action, "target image"),
        ("one-sample-action", one_sample, "sample"),
        ("no-gripper-motion", no_motion, "does not move"),
    ):
        for command in ("info", "segment"):
            cases.append(_seq_case(name, command, _actions_edit(edit), expect=0, warning=text))
    return cases


def _option_cases() -> list[Case]:
    def with_seq(*extra: str, command: str = "segment") -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            return [*_command_line(command, bases.sequence, work), *extra]

        return build

    rows = [
        ("info-delta-g-negative", with_seq("--delta-g", "-1", command="info")),
        ("info-delta-g-zero", with_seq("--delta-g", "0", command="info")),
        ("info-delta-g-nan", with_seq("--delta-g", "nan", command="info")),
        ("segment-delta-g-zero", with_seq("--delta-g", "0")),
        ("segment-delta-g-nan", with_seq("--delta-g", "nan")),
        ("segment-tau-s-2", with_seq("--tau-s", "2")),
        ("segment-beta-unknown", with_seq("--beta", "0.7")),
        ("segment-flow-unknown", with_seq("--flow", "foo")),
        ("segment-photometric-word", with_seq("--photometric-max", "lots")),
        ("segment-option-gripper-depth-negative", with_seq("--gripper-depth", "-1")),
        ("segment-arm-masks-on-without", with_seq("--arm-masks", "maybe")),
        ("segment-preset-with-farneback", with_seq("--flow", "farneback", "--preset", "fast")),
        ("segment-unknown-option", with_seq("--bogus")),
        ("flow-every-zero", with_seq("--every", "0", command="flow")),
        ("flow-frames-outside", with_seq("--frames", "999", command="flow")),
        ("flow-frames-words", with_seq("--frames", "a,b", command="flow")),
        ("flow-max-magnitude-zero", with_seq("--max-magnitude", "0", command="flow")),
        ("simulate-width-tiny", lambda b, w: ["simulate", "sequence", "--out", str(w / "s"),
                                              "--width", "4"]),
        ("simulate-cables-zero", lambda b, w: ["simulate", "sequence", "--out", str(w / "s"),
                                               "--cables", "0", "--width", "32", "--height",
                                               "18", "--frames-per-period", "4"]),
        ("simulate-frames-per-period-1", lambda b, w: ["simulate", "sequence", "--out",
                                                       str(w / "s"), "--frames-per-period",
                                                       "1"]),
        ("simulate-flow-every-negative", lambda b, w: ["simulate", "dataset", "--out",
                                                       str(w / "d"), "--flow-every", "-1"]),
        ("simulate-jobs-zero", lambda b, w: ["simulate", "dataset", "--out", str(w / "d"),
                                             "--jobs", "0"]),
        ("demo-steps-unknown", lambda b, w: ["demo", "--out", str(w / "demo"), "--steps",
                                             "everything"]),
        ("explore-sampler-unknown", lambda b, w: ["explore", "--out", str(w / "e"), "--sampler",
                                                  "greedy"]),
        ("explore-sampler-missing", lambda b, w: ["explore", "--out", str(w / "e"),
                                                  "--sampler"]),
        ("evaluate-online-oracle", lambda b, w: ["evaluate", str(b.dataset), "--out",
                                                 str(w / "ev"), "--online", "--flow", "oracle"]),
        ("no-command-option", lambda b, w: ["--bogus"]),
    ]  # fmt: skip
    return [Case(name, build) for name, build in rows]


# --- outputs -------------------------------------------------------------------------------

#: Command lines that write to ``OUT`` (a placeholder replaced by the case's output path).
WRITERS: dict[str, Callable[[Bases], list[str]]] = {
    "segment": lambda b: ["segment", str(b.sequence), "--out", "OUT"],
    "flow": lambda b: ["flow", str(b.sequence), "--out", "OUT", "--every", "5"],
    "simulate-sequence": lambda b: ["simulate", "sequence", "--out", "OUT", "--width", "64",
                                    "--height", "36", "--frames-per-period", "4"],
    "simulate-preview": lambda b: ["simulate", "preview", "--out", "OUT", "--sequence",
                                   str(b.sequence)],
    "simulate-dataset": lambda b: ["simulate", "dataset", "--out", "OUT", "--validation", "1",
                                   "--test", "0", "--width", "32", "--height", "18",
                                   "--frames-per-period", "4"],
    "demo": lambda b: ["demo", "--out", "OUT", "--steps", "multiview"],
    "evaluate": lambda b: ["evaluate", str(b.dataset), "--out", "OUT"],
    "reconstruct": lambda b: ["reconstruct", str(b.multiview), "--out", "OUT", "--no-figures"],
    "mask": lambda b: ["mask", str(b.sequence / "rgb_00000000.png"), "--out", "OUT"],
    "view": lambda b: ["view", str(b.sequence), "--save", "OUT"],
    "export-bag": lambda b: ["export-bag", str(b.sequence), "--out", "OUT"],
    "replay": lambda b: ["replay", str(b.sequence), "--out", "OUT", "--prior", "none"],
}  # fmt: skip

#: Which writer produces a single file (the others write folders).
FILE_WRITERS = ("simulate-preview", "view", "export-bag")
#: Writers that add files to an existing folder (never deleting one): no user-folder case.
ADDING_WRITERS = ("demo", "simulate-dataset", "mask")


def _out_case(writer: str, name: str, prepare: Callable[[Path], Path], **kw) -> Case:
    def build(bases: Bases, work: Path) -> list[str]:
        out = prepare(work)
        return [str(out) if a == "OUT" else a for a in WRITERS[writer](bases)]

    return Case(f"{writer}-out-{name}", build, **kw)


def _below_file(work: Path) -> Path:
    (work / "afile").write_text("user data")
    return work / "afile" / "out"


def _symlink_loop(work: Path) -> Path:
    os.symlink(work / "loop_b", work / "loop_a")
    os.symlink(work / "loop_a", work / "loop_b")
    return work / "loop_a" / "out"


def _existing_file(work: Path) -> Path:
    (work / "out").write_text("user data")
    return work / "out"


def _user_folder(work: Path) -> Path:
    (work / "out").mkdir()
    (work / "out" / "precious.txt").write_text("user data")
    return work / "out"


def _read_only_parent(work: Path) -> Path:
    (work / "ro").mkdir()
    os.chmod(work / "ro", 0o555)
    return work / "ro" / "out"


def _output_cases() -> list[Case]:
    cases = []
    for writer in WRITERS:
        kinds = [
            ("below-a-file", _below_file, ("afile",)),
            ("symlink-loop", _symlink_loop, ()),
            ("existing-file", _existing_file, ("out",)),
        ]
        if writer not in FILE_WRITERS and writer not in ADDING_WRITERS:
            kinds.append(("user-folder", _user_folder, ("out/precious.txt",)))
        if writer in FILE_WRITERS:
            kinds.append(("user-folder", _user_folder, ("out/precious.txt",)))
        for name, prepare, keep in kinds:
            cases.append(_out_case(writer, name, prepare, keep=keep))
        cases.append(_out_case(writer, "read-only-parent", _read_only_parent, nonroot=True))

    # simulate sequence pointed at a dataset root (forgetting --split) must not delete it.
    def dataset_root(bases: Bases, work: Path) -> list[str]:
        shutil.copytree(bases.dataset, work / "data")
        return ["simulate", "sequence", "--out", str(work / "data"), "--width", "64",
                "--height", "36", "--frames-per-period", "4"]  # fmt: skip

    cases.append(
        Case("simulate-sequence-out-dataset-root", dataset_root,
             keep=("data/multigrasp_sequences.json",
                   "data/motion_correlation_buffers/sim_v/actions_gripper.json"))
    )  # fmt: skip

    # A user's file put into an earlier segment result must survive a rerun.
    def result_with_notes(bases: Bases, work: Path) -> list[str]:
        from cablekit.cli import main

        out = work / "result"
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            main(["segment", str(bases.sequence), "--out", str(out)])
        (out / "notes.txt").write_text("user data")
        return ["segment", str(bases.sequence), "--out", str(out)]

    cases.append(Case("segment-out-result-with-user-file", result_with_notes,
                      keep=("result/notes.txt",)))  # fmt: skip
    return cases


# --- interrupts, pipes, other commands -----------------------------------------------------


def _signal_cases() -> list[Case]:
    def long_segment(bases: Bases, work: Path) -> list[str]:
        return ["segment", str(bases.long_sequence), "--out", str(work / "result")]

    def long_segment_sequential(bases: Bases, work: Path) -> list[str]:
        return [*long_segment(bases, work), "--sequential"]

    def long_flow(bases: Bases, work: Path) -> list[str]:
        return ["flow", str(bases.long_sequence), "--out", str(work / "flows"), "--every", "1"]

    def simulate(bases: Bases, work: Path) -> list[str]:
        return ["simulate", "sequence", "--out", str(work / "s"), "--width", "64",
                "--height", "36", "--frames-per-period", "4"]  # fmt: skip

    def info_pipe(bases: Bases, work: Path) -> list[str]:
        return ["info", str(bases.sequence)]

    def info_json_pipe(bases: Bases, work: Path) -> list[str]:
        return ["info", str(bases.sequence), "--json"]

    return [
        Case("segment-sigint-threaded", long_segment, expect=130, mode="sigint"),
        Case("segment-sigint-sequential", long_segment_sequential, expect=130, mode="sigint"),
        Case("flow-sigint", long_flow, expect=130, mode="sigint"),
        Case("simulate-sequence-sigint", simulate, expect=130, mode="sigint"),
        Case("info-broken-pipe", info_pipe, expect=141, mode="pipe"),
        Case("info-json-broken-pipe", info_json_pipe, expect=141, mode="pipe"),
    ]


def _dataset_cases() -> list[Case]:
    """Broken datasets and multi-view inputs (the evaluate and reconstruct branches)."""

    def dataset(edit: Callable[[Path], None], *extra: str) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            root = work / "data"
            shutil.copytree(bases.dataset, root)
            edit(root)
            return ["evaluate", str(root), "--out", str(work / "eval"), *extra]

        return build

    def no_actions(root: Path) -> None:
        (root / "motion_correlation_buffers" / "sim_t" / "actions_gripper.json").unlink()

    def both_splits(root: Path) -> None:
        ann = root / "motion_correlation_annotations"
        shutil.copytree(ann / "validation" / "sim_v", ann / "test" / "sim_v")

    def wrong_index(root: Path) -> None:
        folder = root / "motion_correlation_annotations" / "test" / "sim_t"
        mask = next(folder.glob("cable_mask_*.png"))
        mask.rename(folder / "cable_mask_00000003.png")

    def not_a_dataset(root: Path) -> None:
        shutil.rmtree(root / "motion_correlation_buffers")

    def small_instance_mask(root: Path) -> None:
        import cv2

        truth = root / "motion_correlation_buffers" / "sim_t" / "ground_truth"
        cv2.imwrite(str(sorted(truth.glob("instance_mask_*.png"))[0]), np.zeros((10, 10), np.uint8))

    def mv(edit: Callable[[dict], None]) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            from cablekit.io.multiview import CAMERAS_FILE

            dst = work / "mv"
            shutil.copytree(bases.multiview, dst)
            data = json.loads((dst / CAMERAS_FILE).read_text())
            edit(data)
            (dst / CAMERAS_FILE).write_text(json.dumps(data))
            return ["reconstruct", str(dst), "--out", str(work / "rec"), "--no-figures"]

        return build

    def rotate_180(d: dict) -> None:
        flip = np.diag([1.0, -1.0, -1.0, 1.0])
        for v in d["views"]:
            v["world_T_camera"] = (np.asarray(v["world_T_camera"]) @ flip).tolist()

    def permute(d: dict) -> None:
        poses = [v["world_T_camera"] for v in d["views"]]
        for v, p in zip(d["views"], poses[::-1], strict=True):
            v["world_T_camera"] = p

    def held_out_string(d: dict) -> None:
        for v in d["views"]:
            if "held_out" in v:
                v["held_out"] = "false"

    def truncated_kept(root: Path) -> None:
        seq = root / "motion_correlation_buffers" / "sim_t"
        truncate(seq / f"rgb_{first_action_frame(seq):08d}.png")

    def broken_cache(bases: Bases, work: Path) -> list[str]:
        from cablekit.cli import main

        argv = ["evaluate", str(bases.dataset), "--out", str(work / "eval"), "--jobs", "1"]
        with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
            main(argv)
        for cached in (work / "eval").rglob("action_*.npz"):
            truncate(cached, 100)
            break
        return argv

    cases = [
        Case("evaluate-kept-truncated", dataset(truncated_kept, "--jobs", "1"), mode="subprocess"),
        Case("evaluate-broken-cache-entry", broken_cache, expect=0),
        # wrong poses give a result the self-check flags: exit 0 with its warnings
        Case("reconstruct-rotated-180", mv(rotate_180), expect=0, warning="views disagree"),
        Case("reconstruct-poses-permuted", mv(permute), expect=0, warning="views disagree"),
    ]
    rows = [
        ("evaluate-missing-actions", dataset(no_actions)),
        ("evaluate-sequence-in-both-splits", dataset(both_splits)),
        ("evaluate-annotation-index-differs", dataset(wrong_index)),
        ("evaluate-not-a-dataset", dataset(not_a_dataset)),
        ("evaluate-instance-mask-wrong-size", dataset(small_instance_mask)),
        ("evaluate-photometric-off", dataset(lambda r: None, "--photometric-max", "offf")),
        ("reconstruct-color-tolerance-words", mv(lambda d: d.update(color_tolerance="a lot"))),
        ("reconstruct-version-words", mv(lambda d: d.update(version="one"))),
        ("reconstruct-held-out-string", mv(held_out_string)),
        ("reconstruct-views-not-list", mv(lambda d: d.update(views=3))),
    ]  # fmt: skip
    return cases + [Case(name, build) for name, build in rows]


# --- newer commands: bags, view, mask, train mask, bounded work, left-overs ----------------

#: The colour topic of the bags ``export-bag`` writes.
COLOUR_TOPIC = "/camera/color/image_raw"


def _png_header_only(path: Path, width: int, height: int) -> Path:
    """A PNG whose chunks are valid but whose image data is a few bytes (a forged size)."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 64))
    path.write_bytes(data + chunk(b"IEND", b""))
    return path


def cut_end(path: Path, drop: int = 12) -> None:
    """Drop the last ``drop`` bytes (a PNG's IEND chunk: libpng then prints its own line)."""
    data = path.read_bytes()
    path.write_bytes(data[:-drop])


def _last_rgb(seq: Path) -> Path:
    return sorted(seq.glob("rgb_*.png"))[-1]


def _dead_pid() -> int:
    """The id of a process that has ended."""
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def abandoned_temporary(target: Path) -> Path:
    """What a SIGKILL leaves beside ``target``: ``.<name>.XXXX.tmp`` marked by a dead cablekit."""
    from cablekit.io.outputs import TEMPORARY_KIND, TEMPORARY_OWNER_FILE

    folder = target.parent / f".{target.name}.k1ll3d.tmp"
    folder.mkdir(parents=True)
    mark = {"kind": TEMPORARY_KIND, "pid": _dead_pid(), "host": socket.gethostname()}
    (folder / TEMPORARY_OWNER_FILE).write_text(json.dumps(mark))
    (folder / "rgb_00000000.png").write_bytes(b"half written")
    return folder


def foreign_temporary(target: Path) -> Path:
    """A folder of the same name pattern that cablekit did not make (no mark): kept."""
    folder = target.parent / f".{target.name}.user.tmp"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("user data")
    return folder


def _import_bag_cases() -> list[Case]:
    def bag(*extra: str, out: bool = True) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            target = ["--out", str(work / "imported"), "--color", COLOUR_TOPIC] if out else []
            return ["import-bag", str(bases.bag), *target, *extra]

        return build

    def folder(content: str | None, listing: bool) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            (work / "bagdir").mkdir()
            if content is not None:
                (work / "bagdir" / "readme.txt").write_text(content)
            tail = ["--list"] if listing else ["--out", str(work / "o"), "--color", COLOUR_TOPIC]
            return ["import-bag", str(work / "bagdir"), *tail]

        return build

    def damaged(write: Callable[[Bases, Path], None]) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            write(bases, work / "broken.mcap")
            return ["import-bag", str(work / "broken.mcap"), "--out", str(work / "o"),
                    "--color", COLOUR_TOPIC]  # fmt: skip

        return build

    def abandoned(bases: Bases, work: Path) -> list[str]:
        abandoned_temporary(work / "imported")
        foreign_temporary(work / "imported")
        return bag()(bases, work)

    rows = [
        ("empty-folder-list", folder(None, True)),
        ("text-folder-list", folder("notes", True)),
        ("empty-folder-out", folder(None, False)),
        ("text-folder-out", folder("notes", False)),
        ("target-time-1e12", bag("--target-time", "1e12")),
        ("target-time-before-first", bag("--target-time=-5")),
        ("target-time-nan", bag("--target-time", "nan")),
        ("target-time-inf", bag("--target-time", "inf")),
        ("rest-speed-1e308", bag("--rest-speed", "1e308")),
        ("scale-factor-1e308", bag("--scale-factor", "1e308")),
        ("threads-million", bag("--threads", "1000000")),
        ("tolerance-nan", bag("--tolerance", "nan")),
        ("crop-outside-image", bag("--crop", "60,30,100,100")),
        ("color-topic-missing", bag("--color", "/nope")),
        ("truncated", damaged(lambda b, p: p.write_bytes(b.bag.read_bytes()[:1000]))),
        ("garbage", damaged(lambda b, p: p.write_bytes(b"not a bag at all"))),
        ("empty-file", damaged(lambda b, p: p.write_bytes(b""))),
    ]
    cases = [Case(f"import-bag-{name}", build) for name, build in rows]
    cases.append(Case("import-bag-abandoned-temporary", abandoned, expect=0,
                      gone=(".imported.k1ll3d.tmp",), keep=(".imported.user.tmp/notes.txt",),
                      no_temporaries=True))  # fmt: skip
    return cases


def _export_bag_cases() -> list[Case]:
    def export(source: str, *extra: str, out: str = "x.mcap") -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            src = bases.result if source == "result" else bases.sequence
            return ["export-bag", str(src), "--out", str(work / out), *extra]

        return build

    def abandoned(bases: Bases, work: Path) -> list[str]:
        abandoned_temporary(work / "x.mcap")
        foreign_temporary(work / "x.mcap")
        return export("sequence")(bases, work)

    def cut_image(bases: Bases, work: Path) -> list[str]:
        seq = copy_sequence(bases, work)
        cut_end(seq / "rgb_00000000.png")
        return ["export-bag", str(seq), "--out", str(work / "x.mcap")]

    rows = [
        *((f"result-stamp-{v}", export("result", f"--stamp={v}")) for v in ("nan", "inf", "-1", "1e20")),
        ("sequence-stamp-1e20", export("sequence", "--stamp=1e20")),
        ("sequence-stamp-negative", export("sequence", "--stamp=-1")),
        ("bag-name-mcap-storage", export("sequence", "--storage", "mcap", out="x.bag")),
        ("ros1-storage-mcap-name", export("sequence", "--storage", "ros1", out="x.mcap")),
        ("result-bag-name", export("result", out="x.bag")),
        ("result-frame-empty", export("result", "--frame=")),
        ("result-frame-spaces", export("result", "--frame", "base link")),
    ]  # fmt: skip
    cases = [Case(f"export-bag-{name}", build) for name, build in rows]
    cases.append(Case("export-bag-rgb-cut-end", cut_image, mode="subprocess"))
    cases.append(Case("export-bag-abandoned-temporary", abandoned, expect=0,
                      gone=(".x.mcap.k1ll3d.tmp",), keep=(".x.mcap.user.tmp/notes.txt",),
                      no_temporaries=True))  # fmt: skip
    return cases


def _view_cases() -> list[Case]:
    def save(content: bytes | None, name: str = "user.rrd") -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            if content is not None:
                (work / name).write_bytes(content)
            return ["view", str(bases.sequence), "--save", str(work / name)]

        return build

    def abandoned(bases: Bases, work: Path) -> list[str]:
        abandoned_temporary(work / "v.rrd")
        foreign_temporary(work / "v.rrd")
        return save(None, "v.rrd")(bases, work)

    def cut_image(bases: Bases, work: Path) -> list[str]:
        seq = copy_sequence(bases, work)
        cut_end(seq / "rgb_00000000.png")
        return ["view", str(seq), "--save", str(work / "v.rrd")]

    def save_folder(bases: Bases, work: Path) -> list[str]:
        (work / "d.rrd").mkdir()
        return ["view", str(bases.sequence), "--save", str(work / "d.rrd")]

    return [
        Case("view-save-user-rrd", save(b"my notes, not a recording"), keep=("user.rrd",)),
        # a Rerun recording of another application (the magic, not cablekit's store info)
        Case("view-save-foreign-recording", save(b"RRF2" + bytes(200)), keep=("user.rrd",)),
        Case("view-save-rrd-folder", save_folder),
        Case("view-rgb-cut-end", cut_image, mode="subprocess"),
        Case(
            "view-abandoned-temporary",
            abandoned,
            expect=0,
            gone=(".v.rrd.k1ll3d.tmp",),
            keep=(".v.rrd.user.tmp/notes.txt",),
            no_temporaries=True,
        ),
    ]


def _mask_cases() -> list[Case]:
    def image(
        make: Callable[[Bases, Path], Path], *extra: str
    ) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            return ["mask", str(make(bases, work)), "--out", str(work / "masks"), *extra]

        return build

    def base_image(bases: Bases, work: Path) -> Path:
        return bases.sequence / "rgb_00000000.png"

    def cut_png(bases: Bases, work: Path) -> Path:
        shutil.copy(bases.sequence / "rgb_00000000.png", work / "cut.png")
        cut_end(work / "cut.png")
        return work / "cut.png"

    def cut_jpeg(bases: Bases, work: Path) -> Path:
        import cv2

        cv2.imwrite(str(work / "photo.jpg"), cv2.imread(str(bases.sequence / "rgb_00000000.png")))
        data = (work / "photo.jpg").read_bytes()
        (work / "photo.jpg").write_bytes(data[: len(data) // 2])
        return work / "photo.jpg"

    def folder_with_huge(bases: Bases, work: Path) -> Path:
        (work / "photos").mkdir()
        shutil.copy(bases.sequence / "rgb_00000000.png", work / "photos" / "a.png")
        _png_header_only(work / "photos" / "b.png", 30000, 30000)
        return work / "photos"

    rows = [
        ("png-header-30000x30000", image(lambda b, w: _png_header_only(w / "big.png", 30000, 30000))),
        ("png-over-size-limit", image(lambda b, w: _png_header_only(w / "big.png", 7100, 7100))),
        ("png-forged-size", image(lambda b, w: _png_header_only(w / "big.png", 4000, 3000))),
        ("png-zero-width", image(lambda b, w: _png_header_only(w / "empty.png", 0, 10))),
        ("folder-with-huge-image", image(folder_with_huge)),
        ("threads-100000", image(base_image, "--threads", "100000")),
        ("threads-1e20", image(base_image, "--threads", "99999999999999999999")),
    ]  # fmt: skip
    cases = [Case(f"mask-{name}", build) for name, build in rows]
    cases.append(Case("mask-png-cut-end", image(cut_png), mode="subprocess"))
    cases.append(Case("mask-jpeg-truncated", image(cut_jpeg), mode="subprocess"))
    return cases


def _train_cases() -> list[Case]:
    def train(*extra: str) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            return ["train", "mask", "--data", str(bases.mask_data), "--out",
                    str(work / "m.onnx"), "--steps", "2", *extra]  # fmt: skip

        return build

    rows = [
        ("lr-nan", train("--lr", "nan")),
        ("lr-1e308", train("--lr", "1e308")),
        ("batch-100000", train("--batch", "100000")),
        ("crop-100000", train("--crop", "100000")),
        ("crop-not-multiple", train("--crop", "65")),
        ("seed-negative", train("--seed=-1")),
        ("seed-huge", train("--seed", "99999999999999999999")),
        ("holdout-1", train("--holdout", "1")),
        ("threads-100000", train("--threads", "100000")),
        ("widths-huge", train("--widths", "100000,1,1,1,1")),
        ("boundary-weight-inf", train("--boundary-weight", "inf")),
        ("out-not-onnx", lambda b, w: ["train", "mask", "--data", str(b.mask_data), "--out",
                                       str(w / "m.txt")]),
        ("data-not-a-dataset", lambda b, w: ["train", "mask", "--data", str(b.sequence),
                                             "--out", str(w / "m.onnx")]),
    ]  # fmt: skip
    return [Case(f"train-mask-{name}", build) for name, build in rows]


def _segment_option_cases() -> list[Case]:
    def seg(*extra: str) -> Callable[[Bases, Path], list[str]]:
        return lambda b, w: ["segment", str(b.sequence), "--out", str(w / "result"), *extra]

    def huge_prior(bases: Bases, work: Path) -> list[str]:
        prior = _png_header_only(work / "prior.png", 30000, 30000)
        return seg("--prior", str(prior))(bases, work)

    rows = [
        ("gripper-depth-1e9", seg("--gripper-depth", "1e9")),
        ("gripper-depth-inf", seg("--gripper-depth", "inf")),
        ("threads-100000", seg("--threads", "100000")),
        ("threads-1e20", seg("--threads", "99999999999999999999")),
        ("arm-margin-1e9", seg("--arm-margin", "1e9")),
        ("upscale-100", seg("--upscale", "100")),
        ("upscale-1e308", seg("--upscale", "1e308")),
        ("r2-min-2", seg("--r2-min", "2")),
        ("tau-n-1e308", seg("--tau-n", "1e308")),
        ("delta-g-1e308", seg("--delta-g", "1e308")),
        ("fb-max-1e308", seg("--fb-max", "1e308")),
        ("prior-header-30000x30000", huge_prior),
    ]
    return [Case(f"segment-option-{name}", build) for name, build in rows]


def _cut_png_cases() -> list[Case]:
    """A PNG without its end: libpng's own ``libpng error`` line must not reach stderr."""

    def cut_target(command: str) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            seq = copy_sequence(bases, work)
            cut_end(_last_rgb(seq))
            if command == "simulate-preview":
                return ["simulate", "preview", "--out", str(work / "p.png"), "--sequence", str(seq)]
            return _command_line(command, seq, work)

        return build

    def cut_view(bases: Bases, work: Path) -> list[str]:
        dst = work / "mv"
        shutil.copytree(bases.multiview, dst)
        cut_end(dst / "images" / "view_001.png")
        return ["reconstruct", str(dst), "--out", str(work / "rec"), "--no-figures"]

    cases = [
        Case(f"{c}-rgb-target-cut-end", cut_target(c), mode="subprocess")
        for c in ("segment", "flow", "simulate-preview")
    ]
    return [*cases, Case("reconstruct-image-cut-end", cut_view, mode="subprocess")]


def _mv_case(name: str, edit: Callable[[dict], None] | None = None,
             folder: Callable[[Path], None] | None = None, **kw) -> Case:  # fmt: skip
    """``reconstruct`` on a copy of the base capture, its cameras.json and files edited."""

    def build(bases: Bases, work: Path) -> list[str]:
        from cablekit.io.multiview import CAMERAS_FILE

        dst = work / "mv"
        shutil.copytree(bases.multiview, dst)
        if edit is not None:
            data = json.loads((dst / CAMERAS_FILE).read_text())
            edit(data)
            (dst / CAMERAS_FILE).write_text(json.dumps(data))
        if folder is not None:
            folder(dst)
        return ["reconstruct", str(dst), "--out", str(work / "rec"), "--no-figures"]

    return Case(f"reconstruct-{name}", build, **kw)


def _edit_masks(make: Callable[[np.ndarray], np.ndarray]) -> Callable[[Path], None]:
    def edit(folder: Path) -> None:
        import cv2

        for path in sorted((folder / "masks").glob("*.png")):
            mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            cv2.imwrite(str(path), make(mask).astype(np.uint8))

    return edit


def _set(*keys: object, value: object) -> Callable[[dict], None]:
    """An edit setting ``d[k0][k1]...`` to ``value`` (integer keys index lists)."""

    def edit(d: dict) -> None:
        node = d
        for k in keys[:-1]:
            node = node[k]  # type: ignore[index]
        node[keys[-1]] = value  # type: ignore[index]

    return edit


def _reconstruct_cases() -> list[Case]:
    """Values out of range in cameras.json, and masks or lenses that made the work explode."""
    big = 10**30
    rows = [
        ("version-1e30", _set("version", value=big)),
        ("version-minus-1e30", _set("version", value=-big)),
        ("width-1e30", _set("intrinsics", "width", value=big)),
        ("width-1e12", _set("intrinsics", "width", value=10**12)),
        ("focal-1e30", _set("intrinsics", "camera_matrix", 0, 0, value=big)),
        ("focal-1e-30", _set("intrinsics", "camera_matrix", 0, 0, value=1e-30)),
        ("principal-point-1e9", _set("intrinsics", "camera_matrix", 0, 2, value=1e9)),
        ("skew-1e6", _set("intrinsics", "camera_matrix", 0, 1, value=1e6)),
        ("distortion-k1-1e6", _set("intrinsics", "distortion", value=[1e6, 0, 0, 0, 0])),
        ("distortion-k2-1e6", _set("intrinsics", "distortion", value=[0, 1e6, 0, 0, 0])),
        ("distortion-k3-minus-1e6", _set("intrinsics", "distortion", value=[0, 0, 0, 0, -1e6])),
        ("distortion-k3-1e30", _set("intrinsics", "distortion", value=[0, 0, 0, 0, big])),
        ("distortion-tangential-1", _set("intrinsics", "distortion", value=[0, 0, 1, 0, 0])),
        ("position-1e30", _set("views", 0, "world_T_camera", 0, 3, value=big)),
        ("position-1e12", _set("views", 0, "world_T_camera", 0, 3, value=1e12)),
        ("views-205", lambda d: d.update(views=d["views"] * 41)),
        ("color-tolerance-1e30", _set("color_tolerance", value=big)),
        ("cable-color-1e30", _set("cable_color", value=[big, 0, 0])),
        ("ground-truth-1e30", _set("ground_truth_centerline", value=[[big, 0, 0], [0, 0, 0]])),
        ("held-out-1e30", _set("views", 0, "held_out", value=big)),
    ]
    cases = [_mv_case(name, edit, risky=True) for name, edit in rows]
    masks = [
        ("masks-all-255", lambda m: np.full_like(m, 255)),
        ("masks-half-image", lambda m: np.where(np.arange(m.shape[1]) < m.shape[1] // 2, 255, 0)
         * np.ones_like(m)),
        ("masks-checkerboard", lambda m: (np.indices(m.shape).sum(axis=0) % 2) * 255),
    ]  # fmt: skip
    cases += [_mv_case(name, folder=_edit_masks(make), risky=True) for name, make in masks]
    # a grid of lines passes the mask checks; the views then disagree, and say so
    grid = _edit_masks(lambda m: ((np.indices(m.shape) % 12) < 3).any(axis=0) * 255)
    cases.append(_mv_case("masks-grid", folder=grid, expect=0, warning="disagree", risky=True))
    # hundreds of parallel stripes: bounded work (the 16 largest pieces), a result with warnings
    stripes = _edit_masks(
        lambda m: (np.arange(m.shape[0]) % 3 == 0)[:, None] * np.full_like(m, 255)
    )
    cases.append(_mv_case("masks-stripes", folder=stripes, expect=0, warning="warning:",
                          risky=True))  # fmt: skip
    return cases


def _leftover_cases() -> list[Case]:
    """Runs stopped by SIGINT, SIGTERM or SIGKILL: their temporaries are cleaned (slow)."""

    def dataset(bases: Bases, work: Path) -> list[str]:
        return ["simulate", "dataset", "--out", str(work / "d"), "--validation", "2", "--test",
                "2", "--jobs", "2", "--width", "64", "--height", "36", "--frames-per-period",
                "4"]  # fmt: skip

    def sequence(bases: Bases, work: Path) -> list[str]:
        return ["simulate", "sequence", "--out", str(work / "s"), "--width", "96", "--height",
                "54", "--frames-per-period", "6"]  # fmt: skip

    cases = [
        Case(f"simulate-dataset-sig{sig.lower()}-{to}", dataset, expect=130 if sig == "INT" else 143,
             mode="signal", signal=(sig, to), slow=True)
        for sig in ("INT", "TERM") for to in ("parent", "group")
    ]  # fmt: skip
    cases += [
        Case("simulate-dataset-sigkill-rerun", dataset, expect=0, mode="kill-rerun",
             no_temporaries=True, slow=True),
        Case("simulate-sequence-sigkill-rerun", sequence, expect=0, mode="kill-rerun",
             no_temporaries=True, slow=True),
    ]  # fmt: skip
    # the same left-over, made without a kill (cheap): removed by the next run, a user's kept
    for writer, target in (("simulate-sequence", "s"), ("segment", "result"),
                           ("reconstruct", "rec")):  # fmt: skip

        def build(
            bases: Bases, work: Path, writer: str = writer, target: str = target
        ) -> list[str]:
            abandoned_temporary(work / target)
            foreign_temporary(work / target)
            return [str(work / target) if a == "OUT" else a for a in WRITERS[writer](bases)]

        cases.append(Case(f"{writer}-abandoned-temporary", build, expect=0,
                          gone=(f".{target}.k1ll3d.tmp",), keep=(f".{target}.user.tmp/notes.txt",),
                          no_temporaries=True))  # fmt: skip
    return cases


def _instances_cases() -> list[Case]:
    """``cablekit instances``: bad images and masks, mismatched sizes, a user's file at --out."""

    def run(make: Callable[[Bases, Path], list[str]]) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            return ["instances", *make(bases, work), "--out", str(work / "inst")]

        return build

    def image(bases: Bases, work: Path) -> Path:
        shutil.copy(bases.sequence / "rgb_00000000.png", work / "a.png")
        return work / "a.png"

    def mask(work: Path, shape: tuple[int, int], value: int = 255) -> Path:
        import cv2

        (work / "m").mkdir(exist_ok=True)
        cv2.imwrite(str(work / "m" / "a.png"), np.full(shape, value, np.uint8))
        return work / "m" / "a.png"

    def text_image(bases: Bases, work: Path) -> list[str]:
        (work / "a.png").write_text("not an image")
        return [str(work / "a.png")]

    def cut_mask(bases: Bases, work: Path) -> list[str]:
        path = mask(work, (36, 64))
        cut_end(path)
        return [str(image(bases, work)), "--mask", str(path)]

    def user_file(bases: Bases, work: Path) -> list[str]:
        (work / "inst").mkdir()
        (work / "inst" / "a_cables.json").write_text('{"mine": true}')
        return [str(image(bases, work)), "--mask", str(mask(work, (36, 64), 0))]

    rows = [
        ("missing-input", run(lambda b, w: [str(w / "nothing.png")])),
        ("text-as-image", run(text_image)),
        ("mask-other-size", run(lambda b, w: [str(image(b, w)), "--mask", str(mask(w, (10, 10)))])),
        ("mask-missing", run(lambda b, w: [str(image(b, w)), "--mask", str(w / "none.png")])),
        ("image-header-30000x30000",
         run(lambda b, w: [str(_png_header_only(w / "big.png", 30000, 30000))])),
    ]  # fmt: skip
    cases = [Case(f"instances-{name}", build) for name, build in rows]
    cases.append(Case("instances-mask-truncated", run(cut_mask), mode="subprocess"))
    cases.append(Case("instances-user-json", run(user_file), keep=("inst/a_cables.json",)))
    return cases


def _online_cases() -> list[Case]:
    """``cablekit segment --online``: options it cannot take, and bad sequences."""

    def seg(edit: Callable[[Path], None] | None, *extra: str) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            seq = copy_sequence(bases, work)
            if edit is not None:
                edit(seq)
            return ["segment", str(seq), "--out", str(work / "o"), "--online", *extra]

        return build

    rows = [
        ("oracle-flow", seg(None, "--flow", "oracle")),
        ("bad-json", seg(_bad_json)),
        ("threads-100000", seg(None, "--threads", "100000")),
    ]
    cases = [Case(f"segment-online-{name}", build) for name, build in rows]
    cases.append(Case("segment-online-truncated-image", seg(_truncate_kept("rgb")), mode="subprocess"))
    return cases


def _replay_cases() -> list[Case]:
    """``cablekit replay``: bad sources and options, broken bags, import reports, interrupts."""

    def replay(source: Callable[[Bases, Path], Path], *extra: str) -> Callable[[Bases, Path], list[str]]:
        def build(bases: Bases, work: Path) -> list[str]:
            return ["replay", str(source(bases, work)), "--out", str(work / "o"), "--prior",
                    "none", *extra]  # fmt: skip

        return build

    def seq(edit: Callable[[Path], None] | None = None) -> Callable[[Bases, Path], Path]:
        def make(bases: Bases, work: Path) -> Path:
            path = copy_sequence(bases, work)
            if edit is not None:
                edit(path)
            return path

        return make

    def bag(bases: Bases, work: Path) -> Path:
        shutil.copy(bases.bag, work / "seq.mcap")
        return work / "seq.mcap"

    def written(name: str, data: bytes) -> Callable[[Bases, Path], Path]:
        def make(bases: Bases, work: Path) -> Path:
            (work / name).write_bytes(data(bases) if callable(data) else data)
            return work / name

        return make

    def empty(bases: Bases, work: Path) -> Path:
        (work / "empty").mkdir()
        return work / "empty"

    def report(text: str) -> Callable[[Path], None]:
        return lambda path: (path / "import_report.json").write_text(text)

    def user_out(bases: Bases, work: Path) -> list[str]:
        (work / "o").mkdir()
        (work / "o" / "mine.txt").write_text("user data")
        return replay(seq())(bases, work)

    def abandoned(bases: Bases, work: Path) -> list[str]:
        abandoned_temporary(work / "o")
        foreign_temporary(work / "o")
        return replay(bag)(bases, work)

    def long_seq(bases: Bases, work: Path) -> Path:
        return bases.long_sequence

    rows = [
        ("missing-source", replay(lambda b, w: w / "nothing")),
        ("empty-folder", replay(empty)),
        ("text-file", replay(written("notes.txt", b"not a bag"))),
        ("bag-truncated", replay(written("cut.mcap", lambda b: b.bag.read_bytes()[:1000]))),
        ("bag-garbage", replay(written("junk.mcap", b"not a bag at all"))),
        ("bag-empty-file", replay(written("empty.mcap", b""))),
        ("bag-color-missing", replay(bag, "--color", "/nope")),
        ("bag-target-time-nan", replay(bag, "--target-time", "nan")),
        ("bag-option-on-sequence", replay(seq(), "--color", "/camera/color")),
        ("bad-json", replay(seq(_bad_json))),
        ("oracle-flow", replay(seq(), "--flow", "oracle")),
        ("speed-zero", replay(seq(), "--realtime", "--speed", "0")),
        ("speed-without-realtime", replay(seq(), "--speed", "2")),
        ("speed-nan", replay(seq(), "--realtime", "--speed", "nan")),
        ("speed-1e308", replay(seq(), "--realtime", "--speed", "1e308")),
        ("frame-rate-zero", replay(seq(), "--frame-rate", "0")),
        ("frame-rate-inf", replay(seq(), "--frame-rate", "inf")),
        ("threads-100000", replay(seq(), "--threads", "100000")),
    ]  # fmt: skip
    cases = [Case(f"replay-{name}", build) for name, build in rows]
    warned = [
        ("import-report-not-json", report("{not json"), "import_report.json"),
        ("import-report-short", report('{"stamps_ns": [0, 1]}'), "2 stamps for 68 images"),
        ("import-report-backwards", report('{"stamps_ns": [5, 1]}'), "back in time"),
    ]
    cases += [Case(f"replay-{name}", replay(seq(edit)), expect=0, warning=text)
              for name, edit, text in warned]  # fmt: skip
    cases += [
        Case("replay-out-user-file", user_out, keep=("o/mine.txt",)),
        Case("replay-truncated-image", replay(seq(_truncate_kept("rgb"))), mode="subprocess"),
        Case("replay-sigint-realtime", replay(long_seq, "--realtime"), expect=130, mode="sigint"),
        Case("replay-bag-sigint", replay(bag, "--realtime"), expect=130, mode="signal",
             signal=("INT", "parent")),
        Case("replay-bag-abandoned-temporary", abandoned, expect=0, gone=(".o.k1ll3d.tmp",),
             keep=(".o.user.tmp/notes.txt",), no_temporaries=True),
        Case("replay-bag-sigkill-rerun", replay(bag, "--realtime"), expect=0, mode="kill-rerun",
             no_temporaries=True, slow=True),
    ]  # fmt: skip
    return cases


def _newer_command_cases() -> list[Case]:
    """The cases above; all risky: on a version without the bounds they start 100000
    threads, decode 30000x30000 images or fill the memory (the report runs them as
    subprocesses with a time limit)."""
    cases = [
        *_import_bag_cases(),
        *_export_bag_cases(),
        *_view_cases(),
        *_mask_cases(),
        *_train_cases(),
        *_segment_option_cases(),
        *_cut_png_cases(),
        *_reconstruct_cases(),
        *_leftover_cases(),
        *_instances_cases(),
        *_online_cases(),
        *_replay_cases(),
    ]
    for case in cases:
        case.risky = True
    return cases


def all_cases() -> list[Case]:
    """Every case, in a stable order."""
    return [
        *_sequence_cases(),
        *_warning_cases(),
        *_option_cases(),
        *_output_cases(),
        *_signal_cases(),
        *_dataset_cases(),
        *_newer_command_cases(),
    ]


# --- running and judging -------------------------------------------------------------------


@dataclass
class Run:
    """What one command line did."""

    returncode: int
    stderr: str
    stdout: str = ""


def cablekit_command() -> list[str]:
    """The real ``cablekit`` command of this interpreter's environment."""
    script = Path(sys.executable).with_name("cablekit")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from cablekit.cli import main; sys.exit(main())"]


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def run_inprocess(argv: list[str]) -> Run:
    from cablekit.cli import main

    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            rc = main(argv)
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc(file=err)
            rc = 1
    return Run(int(rc), err.getvalue(), out.getvalue())


#: Exit status recorded for a command that had to be killed after its time limit.
HUNG = -999


def run_subprocess(argv: list[str], cwd: Path, timeout: float = 120) -> Run:
    try:
        proc = subprocess.run(
            [*cablekit_command(), *argv],
            cwd=cwd,
            capture_output=True,
            timeout=timeout,
            env=_environment(),
        )  # bytes: text mode would turn the progress bar's \r into line breaks
    except subprocess.TimeoutExpired as exc:
        return Run(HUNG, _text(exc.stderr) + f"\n(killed after {timeout:.0f} s)")
    return Run(proc.returncode, _text(proc.stderr), _text(proc.stdout))


def _text(data: bytes | None) -> str:
    return (data or b"").decode(errors="replace")


def _spawn_reading_stderr(argv: list[str], cwd: Path, stdout, preexec):
    """Start the command; a thread collects its stderr as it comes. Returns the process, the
    list of stderr chunks (growing) and the reader thread."""
    proc = subprocess.Popen(
        [*cablekit_command(), *argv],
        cwd=cwd,
        stdout=stdout,
        stderr=subprocess.PIPE,
        env=_environment(),
        preexec_fn=preexec,
    )
    chunks: list[bytes] = []

    def read() -> None:
        assert proc.stderr is not None
        while block := proc.stderr.read1(4096):  # type: ignore[attr-defined]
            chunks.append(block)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    return proc, chunks, reader


def run_sigint(argv: list[str], cwd: Path, started: str, timeout: float = 120) -> Run:
    """Start the command, send SIGINT once stderr shows ``started`` (its progress bar)."""
    proc, chunks, reader = _spawn_reading_stderr(argv, cwd, subprocess.PIPE, default_sigint)
    deadline = time.monotonic() + timeout
    sent = False
    while proc.poll() is None and time.monotonic() < deadline:
        text = b"".join(chunks).decode(errors="replace")
        if not sent and started in text:
            time.sleep(0.3)
            proc.send_signal(signal.SIGINT)
            sent = True
        time.sleep(0.02)
    if proc.poll() is None:
        proc.kill()
    proc.wait()
    reader.join(5)
    out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    return Run(proc.returncode if sent else -999, b"".join(chunks).decode(errors="replace"), out)


def run_pipe(argv: list[str], cwd: Path, timeout: float = 60) -> Run:
    """Run with stdout into a pipe that is closed before the first byte is read (``| true``)."""
    read_fd, write_fd = os.pipe()
    os.close(read_fd)  # the reader has gone: every write raises EPIPE
    try:
        proc = subprocess.run(
            [*cablekit_command(), *argv],
            cwd=cwd,
            stdout=write_fd,
            stderr=subprocess.PIPE,
            timeout=timeout,
            env=_environment(),
        )
    finally:
        os.close(write_fd)
    return Run(proc.returncode, _text(proc.stderr))


#: What the progress bar of each interruptible command prints when it starts its work.
SIGINT_STARTED = {"segment": "segment ", "flow": "flow ", "simulate": "render", "replay": "replay "}


def _temporaries(work: Path) -> list[Path]:
    return sorted(work.rglob(".*.tmp"))


def _start_when_temporary(argv: list[str], cwd: Path, timeout: float, group: bool):
    """Start the command and wait until a temporary folder appears under ``cwd``.

    Returns the process, a function joining its stderr (all of it, once every process
    holding the pipe, the workers included, has ended) and whether one appeared.
    """

    def setup() -> None:
        default_sigint()
        if group:
            os.setsid()

    proc, chunks, reader = _spawn_reading_stderr(argv, cwd, subprocess.DEVNULL, setup)
    deadline = time.monotonic() + timeout
    seen = False
    while proc.poll() is None and time.monotonic() < deadline:
        if _temporaries(cwd):
            seen = True
            break
        time.sleep(0.01)

    def finish() -> str:
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        reader.join(timeout)
        return b"".join(chunks).decode(errors="replace")

    return proc, finish, seen


def run_signal(argv: list[str], cwd: Path, sig: str, to: str, timeout: float = 120) -> Run:
    """Send ``SIG<sig>`` to the command (``to``: its process or its process group) while it
    works in a temporary folder; the run's exit status and stderr."""
    proc, finish, seen = _start_when_temporary(argv, cwd, timeout, group=to == "group")
    if not seen:
        proc.kill()
        return Run(HUNG, finish() + "\n(no temporary folder appeared)")
    time.sleep(0.5)
    number = getattr(signal, f"SIG{sig}")
    if to == "group":
        os.killpg(proc.pid, number)
    else:
        proc.send_signal(number)
    err = finish()
    time.sleep(0.5)  # a worker's clean-up after the pipe closed
    return Run(proc.returncode, err)


def run_kill_rerun(argv: list[str], cwd: Path, timeout: float = 120) -> Run:
    """SIGKILL the command once it has a temporary folder, then run it again to the end.

    The rerun's exit status; both runs' stderr (a warning after the kill counts too).
    """
    proc, finish, seen = _start_when_temporary(argv, cwd, timeout, group=False)
    if not seen:
        proc.kill()
        return Run(HUNG, finish() + "\n(no temporary folder appeared)")
    time.sleep(0.3)
    proc.kill()
    first = finish()
    if not _temporaries(cwd):
        return Run(-998, first + "\n(the killed run left no temporary to clean: case not tested)")
    rerun = run_subprocess(argv, cwd, timeout)
    return Run(rerun.returncode, first + rerun.stderr, rerun.stdout)


def execute(
    case: Case, bases: Bases, work: Path, always_subprocess: bool = False, timeout: float = 120
) -> tuple[Run, dict[str, bytes]]:
    """Build the case under ``work``, run it; returns the run and the kept files' content.

    ``always_subprocess`` runs the risky in-process cases as subprocesses, each with
    ``timeout`` seconds (for versions of cablekit that may hang or exhaust memory).
    """
    work.mkdir(parents=True, exist_ok=True)
    argv = case.build(bases, work)
    kept = {rel: (work / rel).read_bytes() for rel in case.keep if (work / rel).is_file()}
    if case.mode == "inprocess" and not (always_subprocess and case.risky):
        run = run_inprocess(argv)
    elif case.mode in ("inprocess", "subprocess"):
        run = run_subprocess(argv, work, timeout)
    elif case.mode == "sigint":
        run = run_sigint(argv, work, SIGINT_STARTED[argv[0]])
    elif case.mode == "pipe":
        run = run_pipe(argv, work)
    elif case.mode == "signal":
        assert case.signal is not None
        run = run_signal(argv, work, *case.signal, timeout=timeout)
    elif case.mode == "kill-rerun":
        run = run_kill_rerun(argv, work, timeout)
    else:
        raise ValueError(case.mode)
    return run, kept


def judge(case: Case, run: Run, work: Path, kept: dict[str, bytes]) -> tuple[str, str]:
    """The outcome class (one of :data:`OUTCOMES`) and a short reason."""
    err = run.stderr
    lines = [line for line in err.split("\n") if line.strip()]
    for rel, content in kept.items():
        path = work / rel
        if not path.is_file() or path.read_bytes() != content:
            return "lost data", f"{rel} was deleted or changed"
    if run.returncode == HUNG:
        return "hang", "killed after its time limit"
    if case.expect != 0 or case.no_temporaries:
        users = {(work / rel).parents[0] for rel in case.keep}  # a user's look-alike folders
        for tmp in _temporaries(work):
            if tmp not in users:
                return "other", f"left a temporary {tmp.relative_to(work)}"
    for rel in case.gone:
        if (work / rel).exists():
            return "other", f"left {rel}"
    if run.returncode in (134, -6) or "terminate called" in err:
        return "abort", f"exit {run.returncode}"
    if "Traceback" in err or "Exception ignored" in err:
        return "traceback", lines[-1][:160] if lines else "traceback"
    if "leaked semaphore" in err or "libpng" in err or "RuntimeWarning" in err:
        return "other", f"a library's message on stderr: {lines[0][:120] if lines else ''}"
    if case.expect != 0 and run.returncode == 0:
        return "silent", "exit 0 on bad input"
    if case.warning is not None and case.warning not in err:
        return "silent", f"exit {run.returncode} without a warning ({case.warning!r})"
    if run.returncode != case.expect:
        return "other", f"exit {run.returncode}, expected {case.expect}: {lines[-1:]}"
    if case.expect == 2 and len(lines) > 2:
        return "other", f"{len(lines)} lines on stderr"
    return "clean", ""


def is_root() -> bool:
    return hasattr(os, "geteuid") and os.geteuid() == 0
