"""Rerun view of a CMCor sequence: images over time, depth, arm masks, gripper, camera, actions.

Entities (timeline ``frame`` = image index)::

    world/camera                    pose + Pinhole (static), when the camera is known
    world/camera/image              colour image per frame
    world/camera/depth              depth per frame (metres)
    world/camera/arm_mask           arm mask per frame
    world/camera/grasped_segment    the initially grasped segment (frame 0)
    world/gripper                   gripper position per frame
    world/gripper_trajectory        the whole trajectory, one strip per action (static)
    action                          action id per frame (a scalar plot)
    events                          a text line at every action start and end
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from cablekit.camera import Camera
from cablekit.sequence import Sequence
from cablekit.viz.recording import log_camera, rerun

#: Colours of actions 0, 1, ... in the trajectory (RGB); -1 is grey.
ACTION_COLOURS = ((230, 80, 60), (60, 140, 230), (90, 190, 90), (220, 170, 40))


def action_colour(action: int) -> tuple[int, int, int]:
    return (150, 150, 150) if action < 0 else ACTION_COLOURS[action % len(ACTION_COLOURS)]


def action_segments(actions: np.ndarray) -> list[tuple[int, int, int]]:
    """``(action, first, last)`` of each run of equal action ids."""
    out = []
    start = 0
    for i in range(1, len(actions) + 1):
        if i == len(actions) or actions[i] != actions[start]:
            out.append((int(actions[start]), start, i - 1))
            start = i
    return out


def log_trajectory(rec: Any, sequence: Sequence) -> None:
    """The gripper trajectory as line strips, one per run of one action id (static)."""
    rr = rerun()
    segments = action_segments(sequence.actions)
    strips, colours, labels = [], [], []
    for a, first, last in segments:
        lo = max(first - 1, 0)  # join the strips
        strips.append(sequence.gripper_positions[lo : last + 1])
        colours.append(action_colour(a))
        labels.append("no action" if a < 0 else f"action {a}")
    rec.log(
        "world/gripper_trajectory",
        rr.LineStrips3D(strips, colors=colours, labels=labels, radii=0.001),
        static=True,
    )


def log_action_events(rec: Any, sequence: Sequence) -> None:
    """A text event at the first and last image of every action (timeline ``frame``)."""
    rr = rerun()
    for a, first, last in action_segments(sequence.actions):
        if a < 0:
            continue
        for index, what in ((first, "starts"), (last, "ends")):
            rec.set_time("frame", sequence=index)
            rec.log("events", rr.TextLog(f"action {a} {what} (image {index})", level="INFO"))


def log_sequence(
    rec: Any, sequence: Sequence, progress: Callable[[int], None] | None = None
) -> None:
    """Log a whole sequence (see the module docstring for the entities)."""
    rr = rerun()
    camera: Camera | None = sequence.camera
    if camera is not None:
        log_camera(rec, "world/camera", camera)
    log_trajectory(rec, sequence)
    for frame in sequence:
        rec.set_time("frame", sequence=frame.index)
        rec.log("world/camera/image", rr.Image(frame.rgb))
        if frame.depth is not None:
            rec.log("world/camera/depth", rr.DepthImage(frame.depth, meter=1.0))
        if frame.arm_mask is not None:
            rec.log("world/camera/arm_mask", rr.SegmentationImage(frame.arm_mask.astype(np.uint8)))
        if frame.index == 0 and sequence.grasped_segment is not None:
            rec.log(
                "world/camera/grasped_segment",
                rr.SegmentationImage(sequence.grasped_segment.astype(np.uint8)),
            )
        if np.all(np.isfinite(frame.gripper_position)):
            rec.log(
                "world/gripper",
                rr.Points3D([frame.gripper_position], colors=[action_colour(frame.action)], radii=0.006),
            )
        rec.log("action", rr.Scalars(float(frame.action)))
        if progress is not None:
            progress(frame.index + 1)
    log_action_events(rec, sequence)
