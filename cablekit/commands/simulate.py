"""``cablekit simulate {dataset,sequence,preview,masks}``: simulated CMCor data from MuJoCo scenes."""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cablekit.commands.common import add_executor_arguments, executor_from_args
from cablekit.errors import FormatError, InputError


def _add_image_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--width", type=int, default=1280, help="image width (default: 1280, the real dataset's)"
    )
    p.add_argument(
        "--height", type=int, default=720, help="image height; intrinsics rescaled (default: 720)"
    )
    p.add_argument(
        "--frames-per-period",
        type=int,
        default=60,
        help="camera frames per motion period at 15 fps (default: 60, ~400 images a sequence)",
    )


def _add_scene_options(p: argparse.ArgumentParser) -> None:
    from cablekit.sim.textures import BACKGROUNDS, MOUNTS

    p.add_argument("--seed", type=int, default=0, help="random seed of the scene (default: 0)")
    p.add_argument(
        "--background",
        choices=BACKGROUNDS,
        default="wood",
        help="board texture, one of the four backgrounds of the paper's Table I (default: wood)",
    )
    p.add_argument(
        "--mount",
        choices=MOUNTS,
        default="board",
        help="board (hoses) or frame (ropes) (default: board)",
    )
    p.add_argument("--cables", type=int, default=3, help="number of cables, 1-6 (default: 3)")
    p.add_argument("--entangled", action="store_true", help="a tightly entangled hard case")
    p.add_argument("--cable", type=int, default=0, help="the cable to grasp (default: 0)")
    p.add_argument(
        "--vertex", type=int, default=None, help="cable vertex to grasp (default: the middle)"
    )
    _add_image_options(p)


def _add_camera_option(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--camera-effects",
        choices=("none", "realistic"),
        default="none",
        help="what a real camera adds to the RGB images: realistic = shadows, motion blur at "
        "the gripper's speed (1/60 s exposure), exposure and white-balance drift, sensor noise, "
        "JPEG quality 90, seeded (default none: clean renders)",
    )


def _camera_effects(args: argparse.Namespace, seed: int):
    from cablekit.sim.camera_effects import camera_effects

    return camera_effects(args.camera_effects, seed)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate cable interaction sequences (CMCor format, with ground truth)",
        description="MuJoCo task-board scenes: a gripper grasps a cable and moves it along and "
        "across its axis (3 periods of +-0.02 m each); RGB-D at 15 fps, ground truth flow, masks "
        "and centre lines.",
    )
    sub = p.add_subparsers(dest="simulate_command", metavar="WHAT")

    d = sub.add_parser(
        "dataset",
        help="a whole dataset with validation/test splits (Table I mix)",
        description="Writes DIR/motion_correlation_buffers/<seq>, the annotations and "
        "multigrasp_sequences.json. Resumable: finished sequences are skipped.",
    )
    d.add_argument("--out", type=Path, required=True, metavar="DIR", help="dataset root folder")
    d.add_argument("--validation", type=int, default=8, help="validation sequences (default: 8)")
    d.add_argument("--test", type=int, default=66, help="test sequences (default: 66)")
    d.add_argument("--seed", type=int, default=0, help="dataset seed (default: 0)")
    add_executor_arguments(d)
    _add_camera_option(d)
    d.add_argument(
        "--flow-every",
        type=int,
        default=1,
        help="write ground-truth flow for every n-th image; 0 = no flow files (default: 1); "
        "stored compressed (.npz, error <= 1/1024 px below 64 px of flow)",
    )
    _add_image_options(d)
    d.set_defaults(func=run_dataset)

    s = sub.add_parser(
        "sequence",
        help="one sequence",
        description="Writes one CMCor sequence folder OUT (with OUT/ground_truth/); with "
        "--split, OUT is a dataset root and the annotation is written too.",
    )
    s.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="sequence folder (or dataset root)"
    )
    s.add_argument(
        "--split",
        choices=("validation", "test"),
        default=None,
        help="write OUT as a one-sequence dataset, annotated in this split (default: a plain "
        "sequence folder)",
    )
    s.add_argument(
        "--name", default="sim_0000", metavar="NAME", help="sequence name with --split (default: sim_0000)"
    )
    s.add_argument(
        "--flow-every",
        type=int,
        default=1,
        help="ground-truth flow for every n-th image; 0 = no flow files (default: 1)",
    )
    _add_camera_option(s)
    _add_scene_options(s)
    s.set_defaults(func=run_sequence)

    v = sub.add_parser(
        "preview",
        help="a PNG of the first and target images with the grasp marked",
        description="From a written sequence (--sequence) or by simulating a scene.",
    )
    v.add_argument("--out", type=Path, required=True, metavar="FILE", help="PNG file to write")
    v.add_argument(
        "--sequence",
        type=Path,
        default=None,
        metavar="SEQUENCE",
        help="a simulated sequence folder",
    )
    _add_scene_options(v)
    v.set_defaults(func=run_preview)
    from cablekit.commands.simulate_masks import add_masks_parser

    add_masks_parser(sub)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


# --- helpers ------------------------------------------------------------------------------


def _check_positive(name: str, value: int, minimum: int = 1) -> None:
    if value < minimum:
        raise InputError(f"--{name}: expected >= {minimum}, got {value}")


def _texture_size(width: int) -> tuple[int, int]:
    """Background texture size for an image width (no finer than the board appears)."""
    w = min(1024, max(256, 2 * width))
    return w, w * 3 // 4


def _image_scene(width: int, height: int):
    """The default :class:`~cablekit.sim.scene.SceneConfig` for ``--width`` x ``--height`` images."""
    from cablekit.sim.scene import SceneConfig

    _check_positive("width", width, 16)
    _check_positive("height", height, 16)
    return SceneConfig(width=width, height=height, texture_size=_texture_size(width))


#: Option of each scene-configuration field, for the messages.
SCENE_OPTIONS = {"cable_count": "--cables", "mount": "--mount", "background": "--background"}


def _scene_config(args: argparse.Namespace):
    """The :class:`~cablekit.sim.scene.SceneConfig` the image and scene options describe."""
    from cablekit.commands.common import with_option_names
    from cablekit.errors import CablekitError

    try:
        return dataclasses.replace(
            _image_scene(args.width, args.height),
            background=args.background,
            mount=args.mount,
            cable_count=args.cables,
            entangled=args.entangled,
        )
    except CablekitError as exc:
        raise with_option_names(exc, SCENE_OPTIONS) from None


def _interaction(args: argparse.Namespace):
    from cablekit.sim.interaction import InteractionConfig

    _check_positive("frames-per-period", args.frames_per_period, 4)
    return InteractionConfig(frames_per_period=args.frames_per_period)


def _ground_truth(flow_every: int):
    from cablekit.sim.writer import GroundTruthConfig

    _check_positive("flow-every", flow_every, 0)
    return GroundTruthConfig(flow=flow_every > 0, flow_every=max(flow_every, 1))


def _simulate_scene(args: argparse.Namespace, effects=None):
    """Build, settle and record the scene the options describe; returns (scene, recording)."""
    from cablekit.sim.camera_effects import render_settings
    from cablekit.sim.interaction import make_grasp, record_interaction
    from cablekit.sim.scene import build_scene

    rng = np.random.default_rng(args.seed)
    scene = build_scene(_scene_config(args), rng, render_settings(effects))
    if not 0 <= args.cable < len(scene.cables):
        raise InputError(f"--cable: expected 0..{len(scene.cables) - 1}, got {args.cable}")
    vertex = scene.config.segments // 2 if args.vertex is None else args.vertex
    scene.settle()
    grasp = make_grasp(scene, args.cable, vertex)
    return scene, record_interaction(scene, grasp, _interaction(args))


def estimated_bytes(config, sequences: int) -> float:
    """Rough disk use of ``sequences`` simulated sequences (PNGs ~1 byte/pixel; flow 8 bytes
    a pixel as .flo, at most ~0.3 compressed)."""
    frames = config.interaction.frame_count
    pixels = config.scene.width * config.scene.height
    gt = config.ground_truth
    flows = frames / gt.flow_every if gt.flow else 0
    return sequences * pixels * (1.0 * frames + (0.3 if gt.compress_flow else 8.0) * flows)


def _check_disk_space(out: Path, sequences: int, config) -> None:
    need = estimated_bytes(config, sequences)
    probe = out
    while not probe.exists():
        probe = probe.parent
    free = shutil.disk_usage(probe).free
    if need > 0.95 * free:
        raise InputError(
            f"--out {out}: {sequences} sequences need about {need / 1e9:.0f} GB, only "
            f"{free / 1e9:.0f} GB free; write fewer flow files (--flow-every 10 or 0) or "
            "smaller images (--width/--height)"
        )


def _sequence_config(args: argparse.Namespace, ground_truth):
    """A one-sequence :class:`~cablekit.sim.dataset.DatasetConfig`, for the disk estimate."""
    from cablekit.sim.dataset import DatasetConfig

    return DatasetConfig(
        validation=1,
        test=0,
        scene=_image_scene(args.width, args.height),
        interaction=_interaction(args),
        ground_truth=ground_truth,
    )


# --- sub-commands -------------------------------------------------------------------------


def run_dataset(args: argparse.Namespace) -> int:
    from cablekit.io.outputs import check_output_root
    from cablekit.sim.dataset import DatasetConfig, plan_dataset, simulate_dataset

    check_output_root(args.out)
    executor = executor_from_args(args)
    config = DatasetConfig(
        validation=args.validation,
        test=args.test,
        seed=args.seed,
        scene=_image_scene(args.width, args.height),
        interaction=_interaction(args),
        ground_truth=_ground_truth(args.flow_every),
        camera=_camera_effects(args, args.seed),
    )
    jobs, todo = plan_dataset(args.out, config)
    _check_disk_space(args.out, len(todo), config)
    skipped = len(jobs) - len(todo)
    if skipped:
        print(f"{skipped} of {len(jobs)} sequences already complete, skipped", file=sys.stderr)
    with tqdm(total=len(jobs), initial=skipped, unit="seq", desc="simulate") as bar:
        simulate_dataset(args.out, config, executor, bar.update)
    print(f"wrote {len(jobs)} sequences to {args.out} ({executor.describe()})")
    return 0


def run_sequence(args: argparse.Namespace) -> int:
    from cablekit.io.cmcor import BUFFERS_DIR, SEQUENCE_KIND
    from cablekit.io.outputs import check_output_path, check_output_root
    from cablekit.sim.writer import write_recording

    ground_truth = _ground_truth(args.flow_every)
    if args.split is None:
        path, annotation = args.out, None
    else:
        check_output_root(args.out)
        path = args.out / BUFFERS_DIR / args.name
        annotation = (args.out, args.split)
    check_output_path(path, SEQUENCE_KIND, "--out" if args.split is None else "")
    _check_disk_space(path, 1, _sequence_config(args, ground_truth))
    effects = _camera_effects(args, args.seed)
    scene, recording = _simulate_scene(args, effects)
    try:
        with tqdm(total=len(recording), unit="img", desc="render") as bar:
            write_recording(
                path,
                scene,
                recording,
                ground_truth,
                annotation,
                progress=lambda n: bar.update(n - bar.n),
                effects=effects,
            )
    finally:
        scene.close()
    print(f"wrote {len(recording)} images to {path}")
    return 0


def run_preview(args: argparse.Namespace) -> int:
    from cablekit.flow.oracle import GROUND_TRUTH_DIR
    from cablekit.io import read_json, read_sequence, write_image_rgb
    from cablekit.io.outputs import check_output_path
    from cablekit.sim.preview import preview_image
    from cablekit.sim.writer import CABLES_FILE

    check_output_path(args.out, "preview", folder=False)
    if args.sequence is not None:
        sequence = read_sequence(args.sequence)
        report = args.sequence / GROUND_TRUTH_DIR / CABLES_FILE
        if not report.is_file():
            raise InputError(f"--sequence: {report} is missing (not a simulated sequence?)")
        try:
            grasp_point = np.asarray(read_json(report)["grasp"]["position"], float)  # type: ignore[index]
        except (KeyError, TypeError, ValueError):
            raise FormatError(f"{report}: expected grasp.position, a 3-vector") from None
        image = preview_image(
            sequence[0].rgb, sequence.target_frame().rgb, sequence.camera, grasp_point
        )
    else:
        args.frames_per_period = min(args.frames_per_period, 8)
        scene, recording = _simulate_scene(args)
        try:
            scene.set_state(recording.states[0])
            first = scene.render(segmentation=False).rgb
            scene.set_state(recording.states[-1])
            target = scene.render(segmentation=False).rgb
            image = preview_image(first, target, scene.camera, recording.grasp.position)
        finally:
            scene.close()
    write_image_rgb(args.out, image)
    print(f"wrote {args.out}")
    return 0
