"""The votes of an explored cable, read back and aligned (MCor paper, Sec. III-C, V-B).

:func:`load_multigrasp_cable` turns an exploration's files (the per-action
MCor masks, the annotations, the proposals' categories, the true endpoints of
the simulator's centre line) into a :class:`~cablekit.evaluate.multigrasp.MultiGraspCable`
for Tables VII, VIII and Fig. 5, 6; :func:`aligned_vote_images` registers every
earlier grasp's masks into a later grasp's target image (not in the paper,
which adds the votes as they are).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import FormatError
from cablekit.explore.names import EXPLORATION_DIR
from cablekit.explore.records import CableExploration
from cablekit.flow.oracle import GROUND_TRUTH_DIR
from cablekit.io import BUFFERS_DIR, read_annotation, read_mask, read_sequence
from cablekit.sequence import Sequence
from cablekit.sim.writer import CENTERLINES_FILE


def record_sequences(root: Path, record: CableExploration) -> list[Sequence]:
    """The sequences of a cable's grasps, in order."""
    return [read_sequence(Path(root) / BUFFERS_DIR / s) for s in record.sequences]


def true_endpoints(
    root: Path, record: CableExploration, camera: Camera, tolerance: float
) -> tuple[np.ndarray, float]:
    """The explored cable's end vertices in the last target image and the tolerance in pixels.

    Parameters
    ----------
    root : Path
        Dataset root.
    record : CableExploration
    camera : Camera
        The last sequence's camera.
    tolerance : float
        Endpoint tolerance, metres.

    Returns
    -------
    ends : (2, 2) float array, ``(u, v)`` pixels.
    tolerance_px : float, ``tolerance`` at the ends' mean depth, pixels.
    """
    path = Path(root) / BUFFERS_DIR / record.sequences[-1] / GROUND_TRUTH_DIR / CENTERLINES_FILE
    try:
        data = json.loads(path.read_text())
        verts = np.asarray(data["cables"][record.target_cable]["target"], dtype=np.float64)
    except (OSError, json.JSONDecodeError, KeyError, IndexError) as exc:
        raise FormatError(f"{path}: cannot read the cable's centre line ({exc})") from None
    uv, z = camera.project(verts[[0, -1]])
    return uv, float(camera.focal_length * tolerance / max(float(np.mean(z)), 1e-6))


def load_multigrasp_cable(
    root: Path,
    record: CableExploration,
    endpoint_tolerance: float = 0.05,
    camera: Camera | None = None,
):
    """A :class:`~cablekit.evaluate.multigrasp.MultiGraspCable` from an exploration's files.

    ``endpoint_tolerance`` (metres) is the spline endpoint check's tolerance
    (``ReportConfig.endpoint_tolerance``); ``camera`` is the last sequence's camera
    (read from that sequence when None).
    """
    from cablekit.evaluate.multigrasp import MultiGraspCable

    if camera is None:
        camera = record_sequences(root, record)[-1].camera
    folder = Path(root) / EXPLORATION_DIR / record.name
    masks, truths = [], []
    for seq in record.sequences:
        files = sorted(folder.glob(f"{seq}_mcor_action*.png"))
        if not files:
            raise FormatError(f"{folder}: no MCor masks of {seq}")
        masks.append([read_mask(f) for f in files])
        annotation = read_annotation(Path(root), seq)
        if annotation is None:
            raise FormatError(f"{root}: sequence {seq} has no annotation")
        truths.append(annotation.mask)
    ends, tol = true_endpoints(root, record, camera, endpoint_tolerance)
    return MultiGraspCable(
        record.name,
        record.kind,
        masks,
        truths,
        [p.category for p in record.proposals],
        ends,
        tol,
    )


def aligned_vote_images(
    targets: list[np.ndarray], action_masks: list[list[np.ndarray]], flow
) -> list[np.ndarray]:
    """Vote image after each grasp with the earlier grasps' masks registered into its target.

    Parameters
    ----------
    targets : list of (H, W, 3) uint8 arrays
        Target image of every grasp, in order.
    action_masks : list of lists of (H, W) bool arrays
        MCor masks of every action of every grasp, each in its grasp's target frame.
    flow : FlowEstimator
        ``flow(target, image)`` from one target image to an earlier one.

    Returns
    -------
    list of (H, W) uint16 arrays, one per grasp.
    """
    from cablekit.evaluate.multigrasp import warp_mask

    out = []
    for g, target in enumerate(targets):
        votes = np.zeros(target.shape[:2], np.uint16)
        for k in range(g + 1):
            f = None if k == g else flow(target, targets[k])
            for m in action_masks[k]:
                votes += m if f is None else warp_mask(m, f)
        out.append(votes)
    return out


def target_images(sequences: list[Sequence], every: bool) -> list[np.ndarray]:
    """Target RGB images, (H, W, 3) uint8, of every sequence or only of the first and last."""
    chosen = sequences if every else [sequences[0], sequences[-1]]
    return [s.target_frame().rgb for s in chosen]
