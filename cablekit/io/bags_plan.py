"""Planning an import: which colour images become frames, with which partners and actions.

From the :class:`~cablekit.io.bags_read.BagIndex` of the first pass:
depth and arm masks are paired with every colour image (approximate time
synchronisation), the gripper position is interpolated at its stamp, the
actions come from the action topic or are detected on the whole gripper
stream, and the target image is chosen (``--target-time``, the last arm-free
image, or the last image of an export).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.action_detection import detect_actions
from cablekit.errors import FormatError, InputError
from cablekit.io.bags_read import BagIndex, ImportConfig
from cablekit.io.bags_sync import match_nearest, step_values


@dataclass
class FramePlan:
    colour_ns: np.ndarray  # stamps of the colour messages kept, in message order
    keep: np.ndarray  # colour message ordinal -> frame index or -1
    depth_of: dict[int, int]  # depth message ordinal -> frame index
    mask_of: dict[int, int]
    positions: np.ndarray
    actions: np.ndarray
    dropped: dict[str, int]


def _gripper_positions(index: BagIndex, config: ImportConfig, stamps: np.ndarray) -> np.ndarray:
    tol = int(config.tolerance * 1e9)
    if config.topics.gripper_pose is not None:
        return index.pose.at(stamps, tol)[:, :3, 3]
    try:
        return index.tf.lookup(config.frames.base, config.frames.tool, stamps, tol)[:, :3, 3]
    except InputError as exc:
        raise FormatError(f"topic /tf: {exc} (set --base-frame / --tool-frame)") from None


#: ``--target-time`` from this many seconds on is a Unix time, below it seconds into the recording.
UNIX_TIME_FROM_S = 1e8


def target_stamp_ns(config: ImportConfig, colour_ns: np.ndarray) -> int:
    """The stamp ``--target-time`` names, counted from the first colour image.

    Raises
    ------
    InputError
        When it lies before the first or after the last colour image (by more
        than the synchronisation tolerance).
    """
    t = float(config.target_time)  # type: ignore[arg-type]
    first, last = int(colour_ns.min()), int(colour_ns.max())
    span = f"the colour images span 0..{(last - first) / 1e9:.3f} s, Unix {first / 1e9:.3f}..{last / 1e9:.3f}"
    relative = t < UNIX_TIME_FROM_S
    target = first + t * 1e9 if relative else t * 1e9
    tol = config.tolerance * 1e9
    if (relative and t < 0) or target < first - tol:
        raise InputError(f"--target-time {t:g}: before the first colour image ({span})")
    if target > last + tol:
        raise InputError(f"--target-time {t:g}: after the last colour image ({span})")
    return min(max(round(target), first), last)


def _target_cut(config: ImportConfig, colour_ns: np.ndarray, stamps: np.ndarray, actions) -> int:
    """Index of the last kept frame when ``--target-time`` is given (else the last).

    ``colour_ns`` are the stamps of every colour image (the time origin),
    ``stamps`` those of the kept frames.
    """
    if config.target_time is None:
        return len(stamps) - 1
    target_ns = target_stamp_ns(config, colour_ns)
    i = int(np.argmin(np.abs(stamps - target_ns)))
    if actions[i] >= 0:
        raise InputError(f"--target-time {config.target_time:g}: falls inside action {actions[i]}")
    return i


def _target_from_arm(actions: np.ndarray, arm_empty: np.ndarray) -> int:
    """Last frame after the actions whose arm mask is empty (the last frame when none is)."""
    acted = np.flatnonzero(actions >= 0)
    start = int(acted[-1]) + 1 if acted.size else 0
    clear = np.flatnonzero(arm_empty[start:])
    return start + int(clear[-1]) if clear.size else len(actions) - 1


def gripper_stream(index: BagIndex, config: ImportConfig) -> tuple[np.ndarray, np.ndarray]:
    """Stamps and positions of every gripper sample: the pose messages, or the TF messages of
    the moving edges between base and tool (the chain evaluated at each); ``(N,)``, ``(N, 3)``."""
    if config.topics.gripper_pose is not None:
        stamps = np.unique(np.asarray(index.pose.stamps_ns, dtype=np.int64))
    else:
        try:
            chain = index.tf.chain(config.frames.base, config.frames.tool)
        except InputError as exc:
            raise FormatError(f"topic /tf: {exc} (set --base-frame / --tool-frame)") from None
        moving = [index.tf.edges[edge] for edge, _ in chain if not index.tf.edges[edge].static]
        stamps = np.unique(np.asarray([t for track in moving for t in track.stamps_ns], np.int64))
    positions = _gripper_positions(index, config, stamps)
    ok = np.isfinite(positions).all(axis=1)
    return stamps[ok], positions[ok]


def detected_actions(index: BagIndex, config: ImportConfig, frame_ns: np.ndarray) -> np.ndarray:
    """Action id of each frame stamp, detected on the whole gripper stream.

    Detection sees every gripper sample, so a frame dropped for a lost depth
    message cannot merge two actions; a frame takes the id of the action
    whose first and last samples enclose its stamp (-1 outside every action).
    """
    stamps, positions = gripper_stream(index, config)
    out = np.full(len(frame_ns), -1, dtype=np.int64)
    if len(stamps) == 0:
        return out
    labels = detect_actions(positions, (stamps - stamps[0]) / 1e9, config.detection)
    for action in np.unique(labels[labels >= 0]):
        samples = stamps[labels == action]
        out[(frame_ns >= samples[0]) & (frame_ns <= samples[-1])] = action
    return out


def plan_frames(index: BagIndex, config: ImportConfig) -> FramePlan:
    tol = int(config.tolerance * 1e9)
    colour = np.asarray(index.colour_ns, dtype=np.int64)
    ok = np.ones(len(colour), bool)
    dropped: dict[str, int] = {}
    partners: dict[str, np.ndarray] = {}
    for role, stamps in (("depth", index.depth_ns), ("arm_mask", index.mask_ns)):
        if getattr(config.topics, role) is None:
            continue
        match = match_nearest(colour, np.asarray(stamps, dtype=np.int64), tol)
        dropped[f"without {role.replace('_', ' ')} within {config.tolerance * 1000:g} ms"] = int(
            np.count_nonzero(ok & (match < 0))
        )
        ok &= match >= 0
        partners[role] = match
    positions = _gripper_positions(index, config, colour)
    no_pose = ok & ~np.isfinite(positions).all(axis=1)
    dropped["without a gripper position"] = int(np.count_nonzero(no_pose))
    ok &= ~no_pose
    kept = np.flatnonzero(ok)
    if kept.size == 0:
        raise FormatError(f"topic {config.topics.colour}: no colour image has all its partners")
    stamps = colour[kept]
    if config.topics.actions is not None:
        actions = step_values(index.action_ns, np.asarray(index.action_values), stamps, -1)
    else:
        actions = detected_actions(index, config, stamps)
    actions = np.asarray(actions, dtype=np.int64)
    last = _target_cut(config, colour, stamps, actions)
    if config.target_time is None and "arm_mask" in partners and config.export is None:
        empty = np.asarray(index.mask_empty, bool)[partners["arm_mask"][kept]]
        last = _target_from_arm(actions, empty)
    dropped["after the target image"] = len(kept) - 1 - last
    kept, actions = kept[: last + 1], actions[: last + 1]
    keep = np.full(len(colour), -1, dtype=np.int64)
    keep[kept] = np.arange(len(kept))
    maps = {
        role: {int(partners[role][c]): int(f) for f, c in enumerate(kept)} for role in partners
    }
    return FramePlan(
        colour[kept], keep, maps.get("depth", {}), maps.get("arm_mask", {}),
        positions[kept], actions, dropped,
    )  # fmt: skip
