"""Drawn CMCor sequences of cables unlike the prior model's training images (reusable).

Each sequence is drawn with OpenCV, not simulated: one to three cables with
striped, bicolour, spiral, banded or dotted patterns in unusual colours lie on
a textured board (noise, wood, tiles, pegboard or printed paper) seen straight
from above; a synthetic robot (a flat arm from the image border, a gripper body
and two fingers across the cable) grasps the first cable and moves it in two
actions, a triangle wave along the cable's tangent at the grasp and one across
it, then leaves the view for the target image. A cable point at arc length
``s`` moves by ``att(s)`` times the gripper's image displacement, ``att``
falling from 1 at the grasp to 0 where the cable is held (a fixed length on
each side), so ``c0 = att`` (Eq. 4 of paper 000). Another cable may be bumped
now and then, out of step with the gripper.

Written in the CMCor layout (``docs/format.md``): ``rgb_*``, ``arm_*`` (the arm
and gripper), optional ``depth_*``, ``grasped_cable_00000000.png``,
``actions_gripper.json`` (camera matrix, gripper depth, optionally a flow crop)
and the target image's annotation, the grasped cable's mask.

:func:`random_spec` draws a spec from a seed; :func:`write_drawn_sequence`
writes one sequence; :func:`write_drawn_dataset` writes a dataset of
validation and test seeds.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial import cKDTree

from cablekit.flow.synthetic import textured_background
from cablekit.sequence import Frame, ImageCrop, SequenceMetadata

#: Board textures and cable patterns :func:`random_spec` draws from.
TEXTURES = ("noise", "wood", "tiles", "pegboard", "print")
PATTERNS = ("stripes", "bicolour", "spiral", "bands", "dots")
#: Unusual cable colours (RGB): the prior model saw plain, tube-shaded cables.
PALETTE = (
    (250, 250, 245), (20, 20, 22), (250, 215, 0), (255, 105, 180), (0, 220, 230),
    (120, 255, 80), (150, 60, 220), (255, 120, 20), (200, 40, 40), (40, 70, 200),
    (180, 180, 170), (110, 80, 50),
)  # fmt: skip


@dataclass(frozen=True)
class DrawnSpec:
    """One drawn sequence.

    ``size`` (w, h) px; ``cables`` 1-3 (the first is grasped); ``texture`` of
    :data:`TEXTURES`; ``patterns`` one of :data:`PATTERNS` per cable;
    ``widths`` px per cable; ``amplitude`` |Delta_a| m and ``step`` m per frame
    of the triangle wave, ``periods`` per action; ``held`` px of free cable on
    each side of the grasp (``att`` reaches 0 there); ``focal`` px; ``depth`` m
    (board and gripper); ``bumped``: the second cable jumps now and then;
    ``crop``: write a flow crop (the middle of the board, scaled 1.5x);
    ``with_depth``: write depth images; ``noise``: sensor noise, 0-255 sigma.
    """

    seed: int
    size: tuple[int, int] = (960, 540)
    cables: int = 2
    texture: str = "noise"
    patterns: tuple[str, ...] = ("stripes", "bicolour")
    widths: tuple[int, ...] = (12, 10)
    amplitude: float = 0.02
    step: float = 0.0025
    periods: int = 2
    held: tuple[float, float] = (300.0, 300.0)
    focal: float = 480.0
    depth: float = 1.0
    bumped: bool = False
    crop: bool = False
    with_depth: bool = False
    noise: float = 1.5


def random_spec(seed: int, size: tuple[int, int] = (960, 540)) -> DrawnSpec:
    """A spec drawn from ``seed``: texture, 1-3 cables, patterns, widths, moves, options."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 4))
    scale = size[0] / 960
    return DrawnSpec(
        seed=seed,
        size=size,
        cables=n,
        texture=str(rng.choice(TEXTURES)),
        patterns=tuple(str(p) for p in rng.choice(PATTERNS, n)),
        widths=tuple(round(float(w) * scale) for w in rng.integers(6, 31, n)),
        amplitude=float(rng.uniform(0.012, 0.025)),
        step=float(rng.uniform(0.002, 0.003)),
        periods=int(rng.integers(1, 3)),
        held=(float(rng.uniform(150, 600) * scale), float(rng.uniform(150, 600) * scale)),
        focal=480.0 * scale,
        bumped=bool(n > 1 and rng.random() < 0.4),
        crop=bool(rng.random() < 0.5),
        with_depth=bool(rng.random() < 0.5),
        noise=float(rng.uniform(0.5, 2.5)),
    )


# --- board ------------------------------------------------------------------------------------


def board_texture(rng: np.random.Generator, kind: str, size: tuple[int, int]) -> np.ndarray:
    """A board of one of :data:`TEXTURES`, (H, W, 3) float32 in [0, 1], with fine grain."""
    w, h = size
    grain = textured_background(rng, size)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    base = rng.uniform(0.3, 0.8, 3).astype(np.float32)
    if kind == "noise":
        return np.clip((grain - 0.5) * 2.5 + 0.5, 0, 1)
    if kind == "wood":
        warp = 6 * cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 30)
        rings = 0.5 + 0.5 * np.sin(yy / rng.uniform(5, 12) + 40 * warp)
        board = np.array([0.55, 0.38, 0.22], np.float32) * (0.75 + 0.35 * rings[..., None])
    elif kind == "tiles":
        cell = int(rng.integers(30, 80))
        checker = ((xx // cell + yy // cell) % 2)[..., None]
        other = rng.uniform(0.2, 0.9, 3).astype(np.float32)
        board = base * (1 - checker) + other * checker
        grout = ((xx % cell) < 2) | ((yy % cell) < 2)
        board[grout] = 0.15
    elif kind == "pegboard":
        board = np.broadcast_to(base, (h, w, 3)).copy()
        pitch = int(rng.integers(18, 36))
        for v in range(pitch // 2, h, pitch):
            for u in range(pitch // 2, w, pitch):
                cv2.circle(board, (u, v), max(2, pitch // 6), (0.08, 0.08, 0.08), -1)
    elif kind == "print":
        paper = np.full((h, w, 3), 235, np.uint8)
        for _ in range(int(rng.integers(40, 90))):
            text = "".join(rng.choice(list("ABCDEFGHKLMNPRSTUVXZ0123456789-/"), 6))
            origin = (int(rng.integers(-50, w)), int(rng.integers(10, h + 10)))
            colour = tuple(int(c) for c in rng.integers(0, 128, 3))
            cv2.putText(paper, text, origin, cv2.FONT_HERSHEY_SIMPLEX,
                        float(rng.uniform(0.4, 1.2)), colour, int(rng.integers(1, 3)))  # fmt: skip
        for _ in range(12):
            p, q = rng.integers(0, [w, h], 2), rng.integers(0, [w, h], 2)
            cv2.line(paper, tuple(map(int, p)), tuple(map(int, q)), (50, 50, 150), 1)
        board = paper.astype(np.float32) / 255
    else:
        raise ValueError(f"texture: expected one of {TEXTURES}, got {kind!r}")
    shade = 0.85 + 0.15 * np.cos((xx / w - rng.uniform()) * np.pi)[..., None]
    return np.clip(board * shade + (grain - 0.5) * 0.35, 0, 1).astype(np.float32)


# --- cables -----------------------------------------------------------------------------------


def cable_path(rng: np.random.Generator, size: tuple[int, int]) -> np.ndarray:
    """A smooth random centre line (M, 2) (u, v) at 1 px steps, its middle well inside the image.

    The heading turns smoothly (a sine of random wavelength plus a slow drift, bends of
    radius > 50 px), so the cable never folds back on a cusp.
    """
    w, h = size
    length = rng.uniform(0.8, 1.4) * w
    s = np.arange(0.0, length)
    wave = rng.uniform(150, 400)
    curvature = rng.uniform(0.3, 1.0) / wave * np.sin(s / wave + rng.uniform(0, 2 * np.pi))
    curvature += rng.uniform(-1, 1) / (4 * wave)
    curvature = np.clip(curvature, -1 / 50, 1 / 50)
    heading = rng.uniform(0, 2 * np.pi) + np.cumsum(curvature)
    pts = np.column_stack([np.cos(heading), np.sin(heading)]).cumsum(axis=0)
    middle = pts[len(pts) // 2]
    return pts - middle + [rng.uniform(0.3, 0.7) * w, rng.uniform(0.3, 0.7) * h]


def cable_colours(rng: np.random.Generator) -> np.ndarray:
    """Three distinct colours of :data:`PALETTE`, (3, 3) float32 in [0, 1]."""
    return np.asarray(PALETTE, np.float32)[rng.choice(len(PALETTE), 3, replace=False)] / 255


def pattern_colour(
    pattern: str, s: np.ndarray, t: np.ndarray, radius: float, colours: np.ndarray, period: float
) -> np.ndarray:
    """Colours (n, 3) of cable pixels at arc length ``s`` and signed offset ``t`` (px), shaded as a tube."""
    a, b, c = colours
    if pattern == "stripes":
        pick = ((s // period) % 2).astype(int)
    elif pattern == "bicolour":
        pick = (t > 0).astype(int)
    elif pattern == "spiral":
        pick = (((s + 1.5 * t) // period) % 2).astype(int)
    elif pattern == "bands":
        pick = ((s // period) % 3).astype(int)
    elif pattern == "dots":
        u, v = s % period - period / 2, t
        pick = (u * u + v * v < (0.45 * radius) ** 2).astype(int)
    else:
        raise ValueError(f"pattern: expected one of {PATTERNS}, got {pattern!r}")
    colour = np.stack([a, b, c])[pick]
    across = np.clip(np.abs(t) / max(radius, 1.0), 0, 1)
    shade = 0.7 + 0.3 * np.sqrt(1 - across**2)
    return colour * shade[:, None] + 0.25 * np.exp(-(((t + 0.4 * radius) / 1.5) ** 2))[:, None]


@dataclass
class Cable:
    """A drawn cable: rest centre line (M, 2) (u, v), arc length (M,), width, pattern, colours."""

    rest: np.ndarray
    s: np.ndarray
    width: int
    pattern: str
    colours: np.ndarray
    period: float


def draw_cable(image: np.ndarray, cable: Cable, points: np.ndarray) -> np.ndarray:
    """Draw a cable along ``points`` (its centre line now) into ``image`` (H, W, 3) float32; its mask."""
    h, w = image.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    cv2.polylines(mask, [np.round(points * 16).astype(np.int32)], False, 1, cable.width,
                  cv2.LINE_8, shift=4)  # fmt: skip
    rows, cols = np.nonzero(mask)
    if not len(rows):
        return mask > 0
    pixels = np.column_stack([cols, rows]).astype(np.float64)
    _, nearest = cKDTree(points).query(pixels)
    tangent = np.gradient(points, axis=0)[nearest]
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    rel = pixels - points[nearest]
    t = tangent[:, 0] * rel[:, 1] - tangent[:, 1] * rel[:, 0]
    image[rows, cols] = pattern_colour(
        cable.pattern, cable.s[nearest], t, cable.width / 2, cable.colours, cable.period
    )
    return mask > 0


def attenuation(s: np.ndarray, grasp: float, held: tuple[float, float]) -> np.ndarray:
    """``att(s)`` (M,): 1 at the grasp, falling smoothly to 0 ``held`` px before / after it."""
    before = np.clip(1 - (grasp - s) / held[0], 0, 1)
    after = np.clip(1 - (s - grasp) / held[1], 0, 1)
    x = np.where(s < grasp, before, after)
    return x * x * (3 - 2 * x)


# --- robot ------------------------------------------------------------------------------------


def draw_robot(
    image: np.ndarray, grip: np.ndarray, tangent: np.ndarray, width: int, arm_dir: np.ndarray
) -> np.ndarray:
    """Draw the arm (from the border along ``arm_dir``), gripper body and fingers at ``grip`` (u, v);
    returns the robot's mask (H, W) bool."""
    h, w = image.shape[:2]
    mask = np.zeros((h, w), np.uint8)
    normal = np.array([-tangent[1], tangent[0]])
    far = grip + arm_dir * 2 * (w + h)
    arm_w = int(3.5 * width + 30)
    cv2.line(mask, tuple(np.round(grip).astype(int)), tuple(np.round(far).astype(int)), 1, arm_w)
    body = [grip + sx * tangent * (1.4 * width + 8) + sy * normal * (1.6 * width + 10)
            for sx, sy in ((-1, -1), (1, -1), (1, 1), (-1, 1))]  # fmt: skip
    cv2.fillConvexPoly(mask, np.round(body).astype(np.int32), 1)
    arm = mask > 0
    shade = np.clip(0.55 + 0.3 * np.cos(np.arange(w) / 37.0)[None, :], 0, 1)
    image[arm] = np.array([0.78, 0.78, 0.8], np.float32) * shade[..., None].repeat(h, 0)[arm]
    for side in (-1, 1):
        finger = [grip + side * normal * (0.5 * width + k) + q * tangent * 0.6 * width
                  for k, q in ((2, -1), (2, 1), (8, 1), (8, -1))]  # fmt: skip
        cv2.fillConvexPoly(mask, np.round(finger).astype(np.int32), 2)
    fingers = mask == 2
    image[fingers] = (0.15, 0.15, 0.17)
    return mask > 0


def triangle_wave(spec: DrawnSpec) -> np.ndarray:
    """Gripper offsets (N,) m of one action: 0, +D, 0, -D, 0 repeated ``periods`` times."""
    quarter = max(2, round(spec.amplitude / spec.step))
    one = np.concatenate([np.arange(quarter), np.arange(quarter, -quarter, -1),
                          np.arange(-quarter, 0)])  # fmt: skip
    return np.concatenate([np.tile(one, spec.periods), [0]]).astype(np.float64) * spec.step


# --- the sequence -----------------------------------------------------------------------------


@dataclass
class DrawnSequence:
    """What :func:`write_drawn_sequence` wrote: the folder, the target's index and its truth (H, W) bool."""

    path: Path
    target_index: int
    truth: np.ndarray
    spec: DrawnSpec


@dataclass
class DrawnScene:
    """A drawn scene at rest: the board (H, W, 3) float32, the cables (the first is grasped),
    the grasp's index on its centre line, ``att`` along it (M,), the cable's unit tangent and
    normal at the grasp (u, v) and the direction of the arm from the gripper."""

    board: np.ndarray
    cables: list[Cable]
    grasp: int
    att: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    arm_dir: np.ndarray


def build_scene(spec: DrawnSpec, rng: np.random.Generator) -> DrawnScene:
    """Draw the board and cables of ``spec`` and choose the grasp (well inside the image)."""
    w, h = spec.size
    board = board_texture(rng, spec.texture, spec.size)
    cables = []
    for k in range(spec.cables):
        rest = cable_path(rng, spec.size)
        s = np.arange(len(rest), dtype=np.float64)
        period = float(rng.uniform(0.5, 3.0) * spec.widths[k] + 3)
        cables.append(Cable(rest, s, spec.widths[k], spec.patterns[k], cable_colours(rng), period))
    grasped = cables[0]
    inside = (grasped.rest[:, 0] > 0.2 * w) & (grasped.rest[:, 0] < 0.8 * w)
    inside &= (grasped.rest[:, 1] > 0.2 * h) & (grasped.rest[:, 1] < 0.8 * h)
    g = int(rng.choice(np.flatnonzero(inside))) if inside.any() else len(grasped.s) // 2
    tangent = np.gradient(grasped.rest, axis=0)[g]
    tangent /= np.linalg.norm(tangent)
    angle = rng.uniform(0, 2 * np.pi)
    return DrawnScene(
        board, cables, g, attenuation(grasped.s, grasped.s[g], spec.held), tangent,
        np.array([-tangent[1], tangent[0]]), np.array([np.cos(angle), np.sin(angle)]),
    )  # fmt: skip


def render_scene(
    scene: DrawnScene,
    spec: DrawnSpec,
    rng: np.random.Generator,
    offset_px: np.ndarray,
    robot: bool,
    bump: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One image: the grasped cable moved by ``att * offset_px`` (px, (2,)), the second cable
    by ``bump`` (px), the robot drawn or not; returns (RGB (H, W, 3) uint8, the robot's mask,
    the grasped cable's mask), both (H, W) bool."""
    image = scene.board.copy()
    grasped, *others = scene.cables
    for k, cable in enumerate(others):
        draw_cable(image, cable, cable.rest + (bump if k == 0 else 0))
    mask = draw_cable(image, grasped, grasped.rest + scene.att[:, None] * offset_px)
    arm = np.zeros(mask.shape, bool)
    if robot:
        grip = grasped.rest[scene.grasp] + offset_px
        arm = draw_robot(image, grip, scene.tangent, grasped.width, scene.arm_dir)
    image = cv2.GaussianBlur(image, (3, 3), 0.7)
    image += rng.normal(0, spec.noise / 255, image.shape).astype(np.float32)
    return np.clip(image * 255 + 0.5, 0, 255).astype(np.uint8), arm, mask


def drawn_frames(spec: DrawnSpec) -> tuple[list[Frame], np.ndarray, np.ndarray, SequenceMetadata]:
    """The frames (RGB, arm masks, optional depth), the target's truth, the grasped segment's
    mask in image 0 (both (H, W) bool) and the metadata; nothing written."""
    rng = np.random.default_rng(spec.seed)
    w, h = spec.size
    scene = build_scene(spec, rng)
    grasped, g, tangent, normal = scene.cables[0], scene.grasp, scene.tangent, scene.normal
    bump_rng = np.random.default_rng(spec.seed + 1)
    gripper0 = np.array([grasped.rest[g, 0] - w / 2, grasped.rest[g, 1] - h / 2, spec.focal])
    gripper0 *= spec.depth / spec.focal  # the camera frame = the robot base frame, metres

    def render(offset_px: np.ndarray, robot: bool, bump: np.ndarray) -> tuple[np.ndarray, ...]:
        return render_scene(scene, spec, rng, offset_px, robot, bump)

    depth = np.full((h, w), spec.depth, np.float32) if spec.with_depth else None
    frames: list[Frame] = []

    def add(image: np.ndarray, arm: np.ndarray, position: np.ndarray, action: int) -> None:
        frames.append(Frame(len(frames), image, depth, arm, position, action))

    for lift in (0.06, 0.03, 0.0):
        image, arm, _ = render(np.zeros(2), True, np.zeros(2))
        add(image, arm, gripper0 + np.array([0, 0, -lift]), -1)
    for action, axis in enumerate((tangent, normal)):
        bump = np.zeros(2)
        for k, d in enumerate(triangle_wave(spec)):
            if spec.bumped and k > 0 and k % 7 == 0:
                bump = bump_rng.uniform(-4, 4, 2) if bump_rng.random() < 0.7 else np.zeros(2)
            offset = d * axis * spec.focal / spec.depth
            image, arm, _ = render(offset, True, bump)
            add(image, arm, gripper0 + np.append(d * axis, 0.0), action)
    image, arm, truth = render(np.zeros(2), False, np.zeros(2))
    add(image, arm, gripper0 + np.array([0.3, -0.3, -0.25]), -1)
    grasp_mask = np.zeros((h, w), np.uint8)
    cv2.circle(grasp_mask, tuple(np.round(grasped.rest[g]).astype(int)), grasped.width, 1, -1)
    grasp_mask = (grasp_mask > 0) & truth
    metadata = SequenceMetadata(
        image_size=spec.size,
        camera_matrix=np.array([[spec.focal, 0, w / 2], [0, spec.focal, h / 2], [0, 0, 1.0]]),
        gripper_depth=spec.depth,
        crop=board_crop(spec.size) if spec.crop else None,
    )
    return frames, truth, grasp_mask, metadata


def board_crop(size: tuple[int, int]) -> ImageCrop:
    """The flow crop of a drawn sequence: the middle 70 % of the image, scaled 1.5x."""
    w, h = size
    return ImageCrop((round(0.15 * w), round(0.15 * h)), (round(0.7 * w), round(0.7 * h)), 1.5)


def write_drawn_sequence(path: Path, spec: DrawnSpec) -> DrawnSequence:
    """Write one drawn sequence as a CMCor sequence folder at ``path``."""
    from cablekit.io import SequenceWriter

    frames, truth, grasp_mask, metadata = drawn_frames(spec)
    with SequenceWriter(Path(path), metadata) as writer:
        for frame in frames:
            writer.add(frame)
        writer.set_grasped_segment(grasp_mask)
    return DrawnSequence(Path(path), len(frames) - 1, truth, spec)


def write_drawn_dataset(
    root: Path,
    validation: list[int],
    test: list[int],
    size: tuple[int, int] = (960, 540),
) -> list[DrawnSequence]:
    """Write a CMCor dataset of drawn sequences ``drawn_SSSS`` (one per seed) with annotations."""
    from cablekit.io.cmcor import BUFFERS_DIR, write_annotation

    written = []
    for split, seeds in (("validation", validation), ("test", test)):
        for seed in seeds:
            name = f"drawn_{seed:04d}"
            seq = write_drawn_sequence(Path(root) / BUFFERS_DIR / name, random_spec(seed, size))
            write_annotation(Path(root), split, name, seq.target_index, seq.truth)
            written.append(seq)
    return written
