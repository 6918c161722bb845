"""A small synthetic CMCor sequence for interactive-segmentation tests (reusable).

A textured board carries three thick striped cables drawn in image
coordinates (the camera looks straight at the board; robot base axes = camera
axes; gripper depth Z): the *moved* cable follows the scripted gripper (its
image displacement is ``att(s) f / Z (g_k - g_1)``, ``att`` falling from 1 at
the grasp to ~0.35 at the ends, so ``c0 = att``), the *perturbed* cable jumps
now and then by a few pixels, not in step with the gripper, and the *static*
cable never moves. Two actions (+-Delta along the moved cable's axis at the
grasp, and perpendicular to it), ``periods`` triangle periods each, then a
target image with everything at rest and the arm out of view.

:func:`write_synthetic_sequence` writes it with :class:`cablekit.io.SequenceWriter`
(optionally with ground-truth flow for ``--flow oracle`` and depth images).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cablekit.flow.synthetic import textured_background
from cablekit.sequence import Frame, SequenceMetadata


@dataclass(frozen=True)
class SyntheticSpec:
    """Parameters of the synthetic interactive sequence.

    ``size`` (w, h) px; ``focal`` px; ``depth`` m (gripper and board);
    ``amplitude`` |Delta_a| m; ``step`` gripper step between frames, m;
    ``periods`` K_p; ``thickness`` cable width px; ``perturbation`` largest
    jump of the perturbed cable, px; ``contrast`` of the board texture
    (DIS locks better onto a contrasted board); ``seed``.
    """

    size: tuple[int, int] = (256, 192)
    focal: float = 400.0
    depth: float = 1.0
    amplitude: float = 0.02
    step: float = 0.0025
    periods: int = 2
    thickness: int = 18
    perturbation: float = 5.0
    contrast: float = 2.5
    seed: int = 0


@dataclass
class SyntheticSequence:
    """What was written, with the ground truth of the target image (all (H, W) bool)."""

    path: Path
    moved: np.ndarray
    perturbed: np.ndarray
    static: np.ndarray
    n_frames: int


def _paths(w: int, h: int) -> dict[str, np.ndarray]:
    """Centre lines (u, v) of the three cables, well apart."""
    u = np.linspace(0.06 * w, 0.94 * w, 80)
    return {
        "static": np.stack([u, 0.16 * h + 0.04 * h * np.sin(u / w * 5.0)], 1),
        "moved": np.stack([u, 0.50 * h + 0.08 * h * np.sin(u / w * 4.0 + 0.5)], 1),
        "perturbed": np.stack([u, 0.84 * h + 0.04 * h * np.cos(u / w * 6.0)], 1),
    }


def _attenuation(n: int) -> np.ndarray:
    """``att(s)`` along the moved cable: 1 at the grasp (middle), ~0.35 at the ends."""
    s = np.linspace(-1.0, 1.0, n)
    return 1.0 - 0.65 * np.abs(s) ** 1.5


def _draw_cable(
    image: np.ndarray,
    path: np.ndarray,
    colours: tuple,
    thickness: int,
    value: np.ndarray | None = None,
) -> np.ndarray:
    """Draw a striped cable (stripes every ~2 path samples); returns its mask (or value image)."""
    h, w = image.shape[:2]
    layer = np.zeros((h, w), np.float32)
    pts = np.round(path * 16).astype(np.int32)
    for i in range(len(path) - 1):
        colour = colours[(i // 2) % len(colours)]
        cv2.line(image, tuple(pts[i]), tuple(pts[i + 1]), colour, thickness, cv2.LINE_8, shift=4)
        v = 1.0 if value is None else float(value[i])
        cv2.line(layer, tuple(pts[i]), tuple(pts[i + 1]), v, thickness, cv2.LINE_8, shift=4)
    return layer


def _gripper_script(spec: SyntheticSpec, axis: np.ndarray) -> np.ndarray:
    """Displacements ``g_k - g_1`` (m, (N, 3)) of one action: triangle wave 0, +D, 0, -D, 0."""
    quarter = round(float(spec.amplitude / spec.step))
    one = np.concatenate(
        [
            np.arange(0, quarter),
            np.arange(quarter, -quarter, -1),
            np.arange(-quarter, 0),
        ]
    ).astype(np.float64)
    wave = np.concatenate([np.tile(one, spec.periods), [0.0]]) * spec.step
    return wave[:, None] * axis[None, :]


def synthetic_frames(
    spec: SyntheticSpec, with_flows: bool = True
) -> tuple[list[Frame], dict, SequenceMetadata]:
    """All frames of the sequence, the ground truth and the metadata (nothing written).

    ``with_flows=False`` skips the ground-truth flows (``truth["flows"]`` is empty).

    Returns
    -------
    frames : list of Frame (RGB, depth = ``spec.depth`` everywhere)
    truth : dict with ``moved``, ``perturbed``, ``static`` target masks, ``flows``
        (list of (H, W, 2) float32 target-frame flows, one per frame) and ``grasp`` mask
    metadata : SequenceMetadata
    """
    rng = np.random.default_rng(spec.seed)
    w, h = spec.size
    texture = np.clip((textured_background(rng, spec.size) - 0.5) * spec.contrast + 0.5, 0, 1)
    background = (texture * 255).astype(np.uint8)
    paths = _paths(w, h)
    moved = paths["moved"]
    att = _attenuation(len(moved))
    grasp = len(moved) // 2
    tangent = moved[grasp + 1] - moved[grasp - 1]
    tangent = np.array([tangent[0], tangent[1], 0.0]) / np.linalg.norm(tangent)
    normal = np.array([-tangent[1], tangent[0], 0.0])
    g0 = np.array([0.0, 0.0, spec.depth])
    approach = [g0 + np.array([0.0, 0.0, -0.05 * (3 - i)]) for i in range(3)]
    displacements = [_gripper_script(spec, tangent), _gripper_script(spec, normal)]
    colours = {
        "static": ((200, 200, 60), (120, 120, 30)),
        "moved": ((220, 60, 60), (120, 20, 20)),
        "perturbed": ((60, 90, 220), (20, 40, 120)),
    }
    # Target image: everything at rest.
    target = background.copy()
    truth_layers = {
        name: _draw_cable(target, paths[name], colours[name], spec.thickness) > 0
        for name in ("static", "perturbed")
    }
    att_image = _draw_cable(target, moved, colours["moved"], spec.thickness, att)
    moved_mask = att_image > 0
    perturbed_mask = truth_layers["perturbed"] & ~moved_mask
    static_mask = truth_layers["static"] & ~moved_mask

    def render(disp_px: np.ndarray, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        img = background.copy()
        _draw_cable(img, paths["static"], colours["static"], spec.thickness)
        _draw_cable(img, paths["perturbed"] + offset, colours["perturbed"], spec.thickness)
        _draw_cable(img, moved + att[:, None] * disp_px, colours["moved"], spec.thickness)
        if not with_flows:
            return img, None
        flow = np.zeros((h, w, 2), np.float32)
        flow[perturbed_mask] = offset
        flow[moved_mask] = att_image[moved_mask][:, None] * disp_px
        return img, flow

    frames: list[Frame] = []
    flows: list[np.ndarray] = []
    depth = np.full((h, w), spec.depth, np.float32)

    def add(img: np.ndarray, flow: np.ndarray | None, position: np.ndarray, action: int) -> None:
        frames.append(Frame(len(frames), img, depth, None, position, action))
        if flow is not None:
            flows.append(flow)

    for p in approach:
        add(*render(np.zeros(2), np.zeros(2)), p, -1)
    for action, disp in enumerate(displacements):
        offset = np.zeros(2)
        for k, d in enumerate(disp):
            if k > 0 and k % 6 == 0:
                angle = rng.uniform(0, 2 * np.pi)
                size = rng.uniform(0.5, 1.0) * spec.perturbation if rng.random() < 0.75 else 0.0
                offset = size * np.array([np.cos(angle), np.sin(angle)])
            disp_px = spec.focal / spec.depth * d[:2]
            add(*render(disp_px, offset if k > 0 else np.zeros(2)), g0 + d, action)
    add(
        target,
        np.zeros((h, w, 2), np.float32) if with_flows else None,
        g0 + np.array([0.3, -0.3, -0.2]),
        -1,
    )
    grasp_mask = np.zeros((h, w), np.uint8)
    centre = tuple(round(float(c)) for c in moved[grasp])
    cv2.circle(grasp_mask, centre, spec.thickness, 1, -1)
    grasp_mask = (grasp_mask > 0) & (att_image > 0)
    K = np.array([[spec.focal, 0, w / 2], [0, spec.focal, h / 2], [0, 0, 1.0]])
    metadata = SequenceMetadata(image_size=(w, h), camera_matrix=K, gripper_depth=spec.depth)
    truth = {
        "moved": moved_mask,
        "perturbed": perturbed_mask,
        "static": static_mask,
        "flows": flows,
        "grasp": grasp_mask,
    }
    return frames, truth, metadata


def write_synthetic_sequence(
    path: Path,
    spec: SyntheticSpec | None = None,
    ground_truth_flow: bool = False,
    depth: bool = False,
) -> SyntheticSequence:
    """Write the synthetic sequence as a CMCor folder at ``path``.

    Parameters
    ----------
    path : Path
    spec : SyntheticSpec, optional
    ground_truth_flow : bool
        Also write ``ground_truth/flow_DDDDDDDD.flo`` (for ``--flow oracle``).
    depth : bool
        Also write depth images (``spec.depth`` everywhere).
    """
    from cablekit.io import SequenceWriter, write_flo

    spec = spec if spec is not None else SyntheticSpec()
    frames, truth, metadata = synthetic_frames(spec)
    with SequenceWriter(Path(path), metadata) as writer:
        for frame, flow in zip(frames, truth["flows"], strict=True):
            if not depth:
                frame = Frame(
                    frame.index, frame.rgb, None, None, frame.gripper_position, frame.action
                )
            writer.add(frame)
            if ground_truth_flow:
                write_flo(writer.directory / "ground_truth" / f"flow_{frame.index:08d}.flo", flow)
        writer.set_grasped_segment(truth["grasp"])
    return SyntheticSequence(
        Path(path), truth["moved"], truth["perturbed"], truth["static"], len(frames)
    )
