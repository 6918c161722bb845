"""Rerun view of an exploration (``cablekit explore --out``): grasps in 3D over the scene, proposals.

Entities per explored cable ``C`` (timeline ``grasp`` = grasps executed so far)::

    world/C/camera                    the scene camera (pose + Pinhole), static
    world/C/camera/image              the first image of each grasp's sequence
    world/C/camera/votes              MCor votes of the grasps so far (class id = votes)
    world/C/camera/proposals          proposal pixels and segment boxes (2D)
    world/C/grasps                    executed grasps (TCP positions), labelled
    world/C/proposals                 proposal pose centres: green executed, blue
                                      reachable, red unreachable (label: reason, category)
    world/C/proposal_axes             proposal cable axes
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cablekit.errors import FormatError
from cablekit.explore import EXPLORATION_DIR, load_exploration
from cablekit.explore.records import action_mask_file
from cablekit.io import BUFFERS_DIR, read_mask, read_sequence
from cablekit.viz.recording import log_camera, rerun


def _proposal_colour(p: Any) -> tuple[int, int, int]:
    if p.executed:
        return (60, 200, 80)
    return (70, 120, 230) if p.reachable else (220, 60, 60)


def _votes(folder: Path, sequences: list[str], shape: tuple[int, int]) -> np.ndarray:
    votes = np.zeros(shape, np.uint16)
    for sequence in sequences:
        for action in range(8):
            path = folder / action_mask_file(sequence, action)
            if path.is_file():
                votes += read_mask(path)
    return votes


def log_exploration(rec: Any, root: Path) -> None:
    """Log every cable record of an exploration folder."""
    rr = rerun()
    root = Path(root)
    records = load_exploration(root)
    if not records:
        raise FormatError(f"{root / EXPLORATION_DIR}: no cable*.json records")
    for record in records:
        base = f"world/{record.name}"
        sequences = [g.sequence for g in record.grasps]
        first = read_sequence(root / BUFFERS_DIR / sequences[0]) if sequences else None
        if first is not None and first.camera is not None:
            log_camera(rec, f"{base}/camera", first.camera)
        for step in range(len(record.grasps) + 1):
            rec.set_time("grasp", sequence=step)
            done = record.grasps[:step]
            if done:
                rec.log(
                    f"{base}/grasps",
                    rr.Points3D(
                        [g.position for g in done],
                        labels=[f"{g.sequence} ({g.source})" for g in done],
                        colors=[(250, 200, 40)] * len(done),
                        radii=0.008,
                    ),
                )
                seq = read_sequence(root / BUFFERS_DIR / done[-1].sequence)
                rec.log(f"{base}/camera/image", rr.Image(seq[0].rgb))
                h, w = seq[0].rgb.shape[:2]
                votes = _votes(root / EXPLORATION_DIR / record.name, [g.sequence for g in done], (h, w))
                rec.log(f"{base}/camera/votes", rr.SegmentationImage(votes))
            proposals = [p for p in record.proposals if p.step <= step]
            if proposals:
                _log_proposals(rec, base, proposals)


def _log_proposals(rec: Any, base: str, proposals: list) -> None:
    rr = rerun()
    colours = [_proposal_colour(p) for p in proposals]
    labels = [f"step {p.step}: {p.reason}, {p.category}" for p in proposals]
    centres = np.array([p.center for p in proposals], dtype=np.float64)
    rec.log(f"{base}/proposals", rr.Points3D(centres, colors=colours, labels=labels, radii=0.006))
    axes = np.array([p.axis for p in proposals], dtype=np.float64) * 0.03
    rec.log(f"{base}/proposal_axes", rr.Arrows3D(origins=centres - axes / 2, vectors=axes, colors=colours))
    boxes = np.array([p.bbox for p in proposals], dtype=np.float64)
    rec.log(
        f"{base}/camera/proposals",
        rr.Boxes2D(mins=boxes[:, :2], sizes=boxes[:, 2:], colors=colours, labels=labels),
    )
