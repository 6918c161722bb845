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
signals and pipes run the real ``cablekit`` command in a subprocess.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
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

    def __post_init__(self) -> None:
        self.sequence = self.root / "seq"
        self.dataset = self.root / "dataset"
        self.multiview = self.root / "mv"
        self.long_sequence = self.root / "long_seq"


def make_bases(root: Path) -> Bases:
    """Simulate the base sequence and derive the dataset and multi-view inputs (~15 s)."""
    from cablekit.cli import main

    bases = Bases(Path(root))
    bases.root.mkdir(parents=True, exist_ok=True)
    tiny = ["--width", "64", "--height", "36", "--frames-per-period", "4", "--seed", "3"]
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        assert main(["simulate", "sequence", "--out", str(bases.sequence), *tiny]) == 0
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
    subprocesses with a time limit.
    """

    name: str
    build: Callable[[Bases, Path], list[str]]
    expect: int = 2
    warning: str | None = None
    keep: tuple[str, ...] = ()
    mode: str = "inprocess"
    nonroot: bool = False
    risky: bool = False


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
        ("evaluate-photometric-off", dataset(lambda r: None, "--photometric-max", "offf")),
        ("reconstruct-color-tolerance-words", mv(lambda d: d.update(color_tolerance="a lot"))),
        ("reconstruct-version-words", mv(lambda d: d.update(version="one"))),
        ("reconstruct-held-out-string", mv(held_out_string)),
        ("reconstruct-views-not-list", mv(lambda d: d.update(views=3))),
    ]  # fmt: skip
    return cases + [Case(name, build) for name, build in rows]


def all_cases() -> list[Case]:
    """Every case, in a stable order."""
    return [
        *_sequence_cases(),
        *_warning_cases(),
        *_option_cases(),
        *_output_cases(),
        *_signal_cases(),
        *_dataset_cases(),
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


def run_sigint(argv: list[str], cwd: Path, started: str, timeout: float = 120) -> Run:
    """Start the command, send SIGINT once stderr shows ``started`` (its progress bar)."""
    proc = subprocess.Popen(
        [*cablekit_command(), *argv],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=_environment(),
        preexec_fn=default_sigint,
    )
    chunks: list[bytes] = []

    def read() -> None:
        assert proc.stderr is not None
        while block := proc.stderr.read1(4096):  # type: ignore[attr-defined]
            chunks.append(block)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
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
SIGINT_STARTED = {"segment": "segment ", "flow": "flow ", "simulate": "render"}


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
    if case.expect != 0:
        for tmp in work.rglob(".*.tmp"):
            return "other", f"left a temporary {tmp.relative_to(work)}"
    if run.returncode == HUNG:
        return "hang", "killed after its time limit"
    if run.returncode in (134, -6) or "terminate called" in err:
        return "abort", f"exit {run.returncode}"
    if "Traceback" in err or "Exception ignored" in err:
        return "traceback", lines[-1][:160] if lines else "traceback"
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
