"""The sequences an evaluation uses, checked before any work (paper 000, Sec. V protocol).

The protocol searches thresholds on the validation split and reports the test
split; a dataset that silently loses or mixes sequences gives wrong numbers
with exit 0. :func:`evaluation_splits` lists every sequence annotated under
``motion_correlation_annotations/{validation,test}/`` and refuses, with a
one-line :class:`~cablekit.errors.FormatError` naming the sequence:

- a sequence annotated in both splits;
- an annotated sequence without its folder or its ``actions_gripper.json``
  (before, it was dropped from the evaluation);
- a sequence whose ``action_buffer`` holds no action (nothing to segment);
- an annotation of another image than the target (the last) image.

Hidden entries and plain files in a split folder (``.DS_Store``) are not
sequences and are ignored.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError
from cablekit.io import ACTIONS_FILE, ANNOTATIONS_DIR, BUFFERS_DIR, parse_actions_file


@dataclass(frozen=True)
class EvaluationSplits:
    """The checked validation and test sequences of a dataset, sorted by name."""

    validation: list[str]
    test: list[str]


def annotated_names(root: Path, split: str) -> list[str]:
    """Names of the sequence folders under ``motion_correlation_annotations/<split>/``, sorted."""
    folder = Path(root) / ANNOTATIONS_DIR / split
    if not folder.is_dir():
        return []
    return sorted(n for n in os.listdir(folder) if not n.startswith(".") and (folder / n).is_dir())


def check_annotated_sequence(dataset, name: str, split: str) -> None:
    """Raise :class:`FormatError` naming ``name`` unless it can be evaluated (see module)."""
    seq_dir = dataset.sequence_dir(name)
    where = f"sequence {name} (annotated in {split})"
    if not seq_dir.is_dir():
        raise FormatError(f"{dataset.root}: {where} has no folder {BUFFERS_DIR}/{name}")
    actions_file = seq_dir / ACTIONS_FILE
    if not actions_file.is_file():
        raise FormatError(f"{seq_dir}: {where} has no {ACTIONS_FILE}")
    actions = parse_actions_file(actions_file).actions
    if not np.any(actions >= 0):
        raise FormatError(
            f"{actions_file}: {where} has no action (every action_buffer entry is -1)"
        )
    annotation = dataset.annotation(name)
    if annotation is None:  # pragma: no cover - the split folder exists
        raise FormatError(f"{dataset.root}: {where} has no cable_mask_DDDDDDDD.png")
    target = len(actions) - 1
    if annotation.index != target:
        raise FormatError(
            f"{dataset.root / ANNOTATIONS_DIR / split / name}: {where}: the annotation is of "
            f"image {annotation.index}, but the target (last) image is {target}"
        )


def evaluation_splits(dataset) -> EvaluationSplits:
    """The validation and test sequences of a :class:`~cablekit.io.CMCorDataset`, checked.

    Raises
    ------
    FormatError
        Naming the first sequence that is annotated in both splits, misses its
        folder or ``actions_gripper.json``, has no action, or is annotated on another
        image than its target image.
    """
    validation = annotated_names(dataset.root, "validation")
    test = annotated_names(dataset.root, "test")
    both = sorted(set(validation) & set(test))
    if both:
        raise FormatError(
            f"{dataset.root / ANNOTATIONS_DIR}: sequence {both[0]} is annotated in both "
            "validation and test; keep one of the two"
        )
    for split, names in (("validation", validation), ("test", test)):
        for name in names:
            check_annotated_sequence(dataset, name, split)
    return EvaluationSplits(validation, test)
