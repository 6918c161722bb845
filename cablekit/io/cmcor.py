"""The CMCor dataset layout: sequences, annotations and multi-grasp groups.

Layout (DESIGN.md), read and written exactly::

    CMCor/
      motion_correlation_buffers/<sequence>/
        actions_gripper.json
        rgb_00000000.png ...        8-bit colour (BGR inside the PNG, as OpenCV writes)
        depth_00000000.png ...      optional, uint16 millimetres
        arm_00000000.png ...        optional, robot arm mask (> 0 = arm)
        grasped_cable_00000000.png  optional, the initially grasped segment in image 0
      motion_correlation_annotations/{validation,test}/<sequence>/cable_mask_DDDDDDDD.png
      multigrasp_sequences.json

Reading validates the whole folder up front from the JSON and the PNG headers
(cheap), and loads frames lazily; writing goes to a hidden temporary folder
that is renamed into place only when complete.
"""

from __future__ import annotations

import json
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.actions_file import actions_file_dict, parse_actions_file
from cablekit.io.images import (
    move_into_place,
    read_depth,
    read_image_rgb,
    read_mask,
    read_png_header,
    temporary_folder,
    write_depth,
    write_image_rgb,
    write_mask,
)
from cablekit.io.jsonio import read_json, write_json
from cablekit.io.outputs import check_output_path, write_owner
from cablekit.sequence import Frame, Sequence, SequenceMetadata

ACTIONS_FILE = "actions_gripper.json"
GRASPED_SEGMENT_FILE = "grasped_cable_00000000.png"
BUFFERS_DIR = "motion_correlation_buffers"
ANNOTATIONS_DIR = "motion_correlation_annotations"
MULTIGRASP_FILE = "multigrasp_sequences.json"
SPLITS = ("validation", "test")
#: The kind recorded in the ownership file of a sequence folder cablekit writes.
SEQUENCE_KIND = "CMCor sequence"
_IMAGE_RE = re.compile(r"^(rgb|depth|arm)_(\d{8})\.png$")
_ANNOTATION_RE = re.compile(r"^cable_mask_(\d{8})\.png$")


# --- reading a sequence ---------------------------------------------------------------------


def _image_indices(directory: Path) -> dict[str, list[int]]:
    found: dict[str, list[int]] = {"rgb": [], "depth": [], "arm": []}
    for name in os.listdir(directory):
        m = _IMAGE_RE.match(name)
        if m:
            found[m.group(1)].append(int(m.group(2)))
    return {k: sorted(v) for k, v in found.items()}


def _check_numbering(directory: Path, kind: str, indices: list[int], n: int) -> None:
    if indices == list(range(n)):
        return
    missing = sorted(set(range(n)) - set(indices))
    if missing:
        raise FormatError(
            f"{directory}: {kind}_{missing[0]:08d}.png is missing (images must be numbered 0..{n - 1})"
        )
    extra = sorted(set(indices) - set(range(n)))
    raise FormatError(
        f"{directory}: {kind}_{extra[0]:08d}.png has no entry in {ACTIONS_FILE} ({n} entries)"
    )


def _check_headers(
    directory: Path, kind: str, n: int, size: tuple[int, int] | None
) -> tuple[int, int]:
    """Check every image of one kind has the same size (and depth is 16-bit); return the size."""
    for i in range(n):
        path = directory / f"{kind}_{i:08d}.png"
        header = read_png_header(path)
        if size is None:
            size = (header.width, header.height)
        if (header.width, header.height) != size:
            raise FormatError(
                f"{path}: image is {header.width}x{header.height}, expected {size[0]}x{size[1]}"
            )
        if kind == "depth" and (header.bit_depth != 16 or header.channels != 1):
            raise FormatError(
                f"{path}: depth must be 16-bit single-channel, got {header.bit_depth}-bit with {header.channels} channels"
            )
    assert size is not None
    return size


def _dataset_message(root: Path, shown: int = 5) -> str:
    """The error for a dataset root given where one sequence is expected: its sequences."""
    names = sorted(p.name for p in (root / BUFFERS_DIR).iterdir() if p.is_dir())
    if not names:
        return f"{root}: a dataset without sequences ({BUFFERS_DIR}/ is empty), not a sequence"
    listed = ", ".join(names[:shown]) + (f", ... ({len(names)} in all)" if len(names) > shown else "")
    return (
        f"{root}: a dataset, not a sequence; name one of its sequences, e.g. "
        f"{root / BUFFERS_DIR / names[0]} (sequences: {listed})"
    )


def read_sequence(directory: Path) -> Sequence:
    """Open a CMCor sequence folder, validate it and return a lazily loading :class:`Sequence`.

    Raises
    ------
    FormatError
        Naming the file and the problem: missing ``actions_gripper.json`` or keys,
        list lengths that differ from the image count, gaps in the numbering,
        unreadable or wrongly sized images, depth that is not 16-bit.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise FormatError(
            f"{directory}: not a sequence folder (does not exist or is not a directory)"
        )
    if not (directory / ACTIONS_FILE).exists() and (directory / BUFFERS_DIR).is_dir():
        raise FormatError(_dataset_message(directory))
    parsed = parse_actions_file(directory / ACTIONS_FILE)
    n = len(parsed.actions)
    if n == 0:
        raise FormatError(f"{directory / ACTIONS_FILE}: action_buffer is empty")
    indices = _image_indices(directory)
    if not indices["rgb"]:
        raise FormatError(f"{directory}: no rgb_DDDDDDDD.png images")
    _check_numbering(directory, "rgb", indices["rgb"], n)
    size = _check_headers(directory, "rgb", n, None)
    optional = []
    for kind in ("depth", "arm"):
        if indices[kind]:
            _check_numbering(directory, kind, indices[kind], n)
            _check_headers(directory, kind, n, size)
            optional.append(kind)
    grasped = None
    grasped_path = directory / GRASPED_SEGMENT_FILE
    if grasped_path.exists():
        _check_headers(directory, "grasped_cable", 1, size)
        grasped = read_mask(grasped_path)

    metadata = SequenceMetadata(
        image_size=size,
        camera_matrix=parsed.camera_matrix,
        robot_base_to_camera_transform=parsed.robot_base_to_camera_transform,
        gripper_depth=parsed.gripper_depth,
        focal_length=parsed.focal_length,
        crop=parsed.crop,
        poor_arm_masks=parsed.poor_arm_masks,
    )
    loader = _FrameLoader(directory, parsed.actions, parsed.gripper_positions, tuple(optional))
    return Sequence(
        directory.name, parsed.actions, parsed.gripper_positions, metadata, loader, grasped
    )


@dataclass(frozen=True)
class _FrameLoader:
    """Loads frame ``i`` of a sequence folder on demand (picklable, for worker processes)."""

    directory: Path
    actions: np.ndarray
    gripper_positions: np.ndarray
    optional: tuple[str, ...]

    def __call__(self, i: int) -> Frame:
        d = self.directory
        return Frame(
            index=i,
            rgb=read_image_rgb(d / f"rgb_{i:08d}.png"),
            depth=read_depth(d / f"depth_{i:08d}.png") if "depth" in self.optional else None,
            arm_mask=read_mask(d / f"arm_{i:08d}.png") if "arm" in self.optional else None,
            gripper_position=self.gripper_positions[i].copy(),
            action=int(self.actions[i]),
        )


def is_complete_sequence(directory: Path) -> bool:
    """Whether a folder is a finished sequence (the writer renames it into place last)."""
    return (Path(directory) / ACTIONS_FILE).is_file()


# --- writing a sequence ---------------------------------------------------------------------


class SequenceWriter:
    """Write a sequence folder frame by frame; it appears under its name only when complete.

    Use as a context manager::

        with SequenceWriter(path, metadata) as writer:
            for frame in frames:
                writer.add(frame)
            writer.set_grasped_segment(mask)
            write_extra(writer.directory / "ground_truth")

    Frames go to a hidden temporary folder beside ``path``; on a clean exit the
    ``actions_gripper.json`` is written and the folder renamed onto ``path``
    (replacing an older one); on an exception the temporary folder is removed.

    Parameters
    ----------
    path : Path
        The sequence folder to create.
    metadata : SequenceMetadata
        Camera, transforms, crop and the image size every frame must have.
    option : str
        The command-line option that named ``path``, for the messages.

    Raises
    ------
    InputError
        When ``path`` exists and is not a sequence cablekit wrote (checked first, and
        again before the rename), or cannot be written.
    """

    def __init__(self, path: Path, metadata: SequenceMetadata, option: str = "") -> None:
        self.path = Path(path)
        self.metadata = metadata
        self.option = option
        check_output_path(self.path, SEQUENCE_KIND, option)
        self._actions: list[int] = []
        self._positions: list[np.ndarray] = []

    def __enter__(self) -> SequenceWriter:
        # created here, not in __init__, so that no Ctrl-C falls between it and __exit__
        self.directory = temporary_folder(self.path)
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def _check_image(self, name: str, image: np.ndarray) -> None:
        w, h = self.metadata.image_size
        if image.shape[:2] != (h, w):
            raise InputError(
                f"{name}: expected {w}x{h} pixels, got {image.shape[1]}x{image.shape[0]}"
            )

    def add(self, frame: Frame) -> None:
        """Write the next frame (its index must equal the number of frames written so far)."""
        i = len(self._actions)
        if frame.index != i:
            raise InputError(
                f"frame index {frame.index}: expected {i} (frames are written in order)"
            )
        self._check_image(f"rgb_{i:08d}", frame.rgb)
        write_image_rgb(self.directory / f"rgb_{i:08d}.png", frame.rgb)
        if frame.depth is not None:
            self._check_image(f"depth_{i:08d}", frame.depth)
            write_depth(self.directory / f"depth_{i:08d}.png", frame.depth)
        if frame.arm_mask is not None:
            self._check_image(f"arm_{i:08d}", frame.arm_mask)
            write_mask(self.directory / f"arm_{i:08d}.png", frame.arm_mask)
        position = np.asarray(frame.gripper_position, dtype=np.float64).reshape(3)
        self._actions.append(int(frame.action))
        self._positions.append(position)

    def set_grasped_segment(self, mask: np.ndarray) -> None:
        """Write the mask of the initially grasped segment in image 0."""
        self._check_image(GRASPED_SEGMENT_FILE, mask)
        write_mask(self.directory / GRASPED_SEGMENT_FILE, mask)

    def close(self) -> None:
        """Write ``actions_gripper.json`` and move the finished folder into place."""
        if not self._actions:
            self.abort()
            raise InputError(f"{self.path}: a sequence needs at least one frame")
        data = actions_file_dict(self.metadata, np.array(self._actions), np.array(self._positions))
        try:
            (self.directory / ACTIONS_FILE).write_text(json.dumps(data))
            write_owner(self.directory, SEQUENCE_KIND)
            check_output_path(self.path, SEQUENCE_KIND, self.option)
            move_into_place(self.directory, self.path)
        except BaseException:
            self.abort()
            raise

    def abort(self) -> None:
        """Remove the temporary folder; nothing is left behind."""
        shutil.rmtree(self.directory, ignore_errors=True)


def write_sequence(path: Path, sequence: Sequence) -> None:
    """Write a whole :class:`Sequence` (e.g. one in memory) as a CMCor folder."""
    with SequenceWriter(path, sequence.metadata) as writer:
        for frame in sequence:
            writer.add(frame)
        if sequence.grasped_segment is not None:
            writer.set_grasped_segment(sequence.grasped_segment)


# --- dataset, annotations, multi-grasp groups -----------------------------------------------


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise InputError(f"split: expected one of {SPLITS}, got {split!r}")


def annotation_dir(root: Path, split: str, sequence: str) -> Path:
    """The folder of a sequence's annotation in ``split`` ('validation' or 'test')."""
    _check_split(split)
    return Path(root) / ANNOTATIONS_DIR / split / sequence


def annotation_path(root: Path, split: str, sequence: str, index: int) -> Path:
    """Path of the ground-truth mask of a sequence's target image."""
    return annotation_dir(root, split, sequence) / f"cable_mask_{index:08d}.png"


def _annotation_files(folder: Path) -> list[str]:
    """Names of the ``cable_mask_DDDDDDDD.png`` files in ``folder``, sorted ([] without it)."""
    if not folder.is_dir():
        return []
    return sorted(f for f in os.listdir(folder) if _ANNOTATION_RE.match(f))


def write_annotation(root: Path, split: str, sequence: str, index: int, mask: np.ndarray) -> Path:
    """Write the ground truth of the grasped cable in the target image ``index``; returns its path.

    Any other annotation of ``sequence`` (another index, or the other split) is
    removed, with its folder when that is left empty, so a sequence always has
    exactly one.
    """
    path = annotation_path(root, split, sequence, index)
    write_mask(path, mask)
    for other in SPLITS:
        folder = annotation_dir(root, other, sequence)
        stale = [folder / name for name in _annotation_files(folder) if folder / name != path]
        for old in stale:
            old.unlink()
        if stale and folder != path.parent and not any(folder.iterdir()):
            folder.rmdir()
    return path


@dataclass(frozen=True)
class Annotation:
    """Ground truth of one sequence: split, target image index and mask (H, W) bool."""

    split: str
    index: int
    mask: np.ndarray


def read_annotation(root: Path, sequence: str) -> Annotation | None:
    """The annotation of a sequence in either split, or None when it has none."""
    for split in SPLITS:
        folder = annotation_dir(root, split, sequence)
        if not folder.is_dir():
            continue
        files = _annotation_files(folder)
        if not files:
            raise FormatError(f"{folder}: no cable_mask_DDDDDDDD.png")
        if len(files) > 1:
            raise FormatError(f"{folder}: several annotations ({', '.join(files)}); expected one")
        m = _ANNOTATION_RE.match(files[0])
        assert m is not None
        return Annotation(split, int(m.group(1)), read_mask(folder / files[0]))
    return None


def read_multigrasp(path: Path) -> list[list[str]]:
    """Read ``multigrasp_sequences.json``: groups of sequence names recorded on one cable."""
    data = read_json(Path(path))
    if not isinstance(data, list) or not all(
        isinstance(g, list) and all(isinstance(s, str) for s in g) for g in data
    ):
        raise FormatError(f"{path}: expected a list of lists of sequence names")
    return data


def write_multigrasp(path: Path, groups: list[list[str]]) -> None:
    """Write ``multigrasp_sequences.json`` (atomically)."""
    write_json(path, [list(map(str, g)) for g in groups], indent=1)


class CMCorDataset:
    """A CMCor dataset folder: its sequences, their splits and annotations.

    Parameters
    ----------
    root : Path
        The folder holding ``motion_correlation_buffers/``.
    """

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.buffers = self.root / BUFFERS_DIR
        if not self.buffers.is_dir():
            raise FormatError(f"{self.root}: not a CMCor dataset (no {BUFFERS_DIR}/ folder)")

    def sequence_names(self) -> list[str]:
        """Names of the complete sequences, sorted (unfinished temporary folders are skipped)."""
        return sorted(
            name
            for name in os.listdir(self.buffers)
            if not name.startswith(".") and is_complete_sequence(self.buffers / name)
        )

    def sequence_dir(self, name: str) -> Path:
        return self.buffers / name

    def read(self, name: str) -> Sequence:
        return read_sequence(self.sequence_dir(name))

    def annotation(self, name: str) -> Annotation | None:
        return read_annotation(self.root, name)

    def split_names(self, split: str) -> list[str]:
        """Sequences annotated in ``split`` ('validation' or 'test'), sorted."""
        _check_split(split)
        folder = self.root / ANNOTATIONS_DIR / split
        if not folder.is_dir():
            return []
        present = set(self.sequence_names())
        return sorted(n for n in os.listdir(folder) if n in present)

    def multigrasp_groups(self) -> list[list[str]]:
        """The multi-grasp groups, or [] when the dataset has no such file."""
        path = self.root / MULTIGRASP_FILE
        return read_multigrasp(path) if path.exists() else []
