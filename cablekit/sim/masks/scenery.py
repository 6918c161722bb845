"""Everything in a mask scene that is not a cable: the table, walls, clutter and large objects.

Each maker draws from a ``numpy.random.Generator`` and returns :class:`Primitive` geoms of
label 0. The clutter holds what a cable detector must learn to refuse: rods and square
bars in cable colours (lying, or standing as posts), boxes, plates, balls, rings curled
tightly all the way round, frames of straight tubes joined at corners (:func:`frame`) and
folded cloth (:func:`cloth`); :func:`foreground_objects` adds the large smooth objects of
real rooms (people, machines, furniture) between the camera and the table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import cv2
import numpy as np

from cablekit.sim.masks import curves
from cablekit.sim.masks.primitives import (
    Primitive,
    capsule_chain_primitives,
    log_uniform,
    random_rotation,
    rot_z,
)

if TYPE_CHECKING:
    from cablekit.camera import Camera
    from cablekit.sim.masks.layout import LayoutConfig

#: A quarter turn about x: a geom's local z axis (a rod's, a wall's normal, a ring's axis)
#: becomes horizontal.
QUARTER_TURN_X = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])


def _surface(
    rng: np.random.Generator, slots: int, position: np.ndarray, rotation: np.ndarray
) -> Primitive:
    return Primitive(
        kind="plane",
        size=np.array([4.0, 4.0, 0.1]),
        position=position,
        rotation=rotation,
        rgba=np.r_[np.clip(rng.uniform(0.6, 1.0) * (1 + rng.normal(0, 0.1, 3)), 0, 1), 1.0],
        specular=float(rng.uniform(0.0, 0.5)),
        shininess=float(rng.uniform(0.0, 0.8)),
        texture=int(rng.integers(slots)),
        texrepeat=int(rng.integers(2, 4)),
    )


def room(
    rng: np.random.Generator,
    config: LayoutConfig,
    slots: int,
    extent: float,
    camera: Camera,
) -> list[Primitive]:
    """The table top (``z = 0``) and, sometimes, one or two walls behind it, facing the camera."""
    parts = [_surface(rng, slots, np.zeros(3), np.eye(3))]
    forward = camera.world_T_camera[:3, 2]
    heading = np.arctan2(forward[1], forward[0]) if np.hypot(*forward[:2]) > 1e-3 else 0.0
    if rng.random() < config.wall_probability:
        for _ in range(int(rng.integers(1, 3))):
            yaw = heading - np.pi / 2 + np.radians(rng.uniform(-50, 50))
            R = rot_z(yaw) @ QUARTER_TURN_X
            offset = rot_z(yaw) @ np.array([0.0, rng.uniform(0.4, 3.0) * extent + 0.1, 0.0])
            parts.append(_surface(rng, slots, offset, R))
    return parts


def clutter(
    rng: np.random.Generator, config: LayoutConfig, slots: int, center: np.ndarray, extent: float
) -> list[Primitive]:
    """Objects that are not cables, on and above the table: boxes, rods and square bars
    (lying, or standing as posts), plates, balls, edges, rings (:func:`ring`), frames
    (:func:`frame`) and folded cloth (:func:`cloth`)."""
    out = []
    kinds = ["box", "box", "cylinder", "sphere", "ellipsoid", "plate", "rod", "bar"]
    kinds += list(_GROUPS)
    for _ in range(int(rng.integers(config.clutter_count[0], config.clutter_count[1] + 1))):
        kind = str(rng.choice(kinds))
        colour = np.clip(rng.uniform(0, 1, 3) * rng.uniform(0.3, 1.2), 0, 1)
        xy = center[:2] + rng.uniform(-1.5, 1.5, 2) * extent
        if kind in _GROUPS:
            out += _GROUPS[kind](rng, xy, extent, colour)
            continue
        s = log_uniform(rng, 0.01, 0.4) * max(extent, 0.1)
        size = rng.uniform(0.2, 1.0, 3) * s
        rotation = rot_z(rng.uniform(0, 2 * np.pi))
        if kind == "plate":
            kind, size[2] = "box", rng.uniform(0.0005, 0.004)
        elif kind in ("rod", "bar"):
            r = rng.uniform(0.003, 0.03)
            size = np.array([r, r * rng.uniform(0.3, 1.0) if kind == "bar" else 0.0, 0.0])
            size[2] = rng.uniform(0.05, 0.5)
            kind = "box" if kind == "bar" else "cylinder"
            if rng.random() < 0.7:  # lying; else a post standing on the table
                rotation = rotation @ QUARTER_TURN_X
        elif rng.random() < 0.2:
            rotation = random_rotation(rng)
        # lowest point on the table: the half extent of the rotated box along z
        z = float(np.abs(rotation[2]) @ np.r_[size[0], size[1] or size[0], size[2]])
        if kind == "sphere":
            z = size[0]
        elif kind == "cylinder":
            z = float(np.abs(rotation[2, 2]) * size[2] + np.hypot(*rotation[2, :2]) * size[0])
        if rng.random() < 0.15:
            z += rng.uniform(0.0, 1.0) * extent
        out.append(
            Primitive(
                kind=kind,
                size=size,
                position=np.r_[xy, z],
                rotation=rotation,
                rgba=np.r_[colour, 1.0],
                specular=float(rng.uniform(0, 0.8)),
                shininess=float(rng.uniform(0, 1)),
                texture=int(rng.integers(slots)) if rng.random() < 0.5 else -1,
                texrepeat=int(rng.integers(0, 3)),
            )
        )
    return out


def ring(
    rng: np.random.Generator, xy: np.ndarray, extent: float, colour: np.ndarray
) -> list[Primitive]:
    """A ring or an open arc that is not a cable: a tyre, tape roll, O-ring, handle or hook.

    Its tube radius is 0.25-0.8 of its ring radius all the way round. The generator's
    cables bend that tightly only in short stretches: tube radius times curvature has a
    median of 0.01 along a cable, and its 99th percentile is 0.1 for half the cables and
    0.4 for nine in ten (400 layouts of :class:`LayoutConfig`). Half the rings are dark
    rubber; they lie on the table, stand on it like a wheel, or float at any angle.
    """
    tube = float(np.clip(log_uniform(rng, 0.02, 0.15) * extent, 0.003, 0.12))
    radius = tube / rng.uniform(0.25, 0.8)
    arc = 2 * np.pi if rng.random() < 0.5 else rng.uniform(0.3, 0.9) * 2 * np.pi
    points = curves.ring_arc(radius, arc, max(int(arc / (2 * np.pi) * 40), 8))
    pose = rng.random()
    if pose < 0.4:
        rotation, z = rot_z(rng.uniform(0, 2 * np.pi)), tube
    elif pose < 0.7:
        rotation, z = rot_z(rng.uniform(0, 2 * np.pi)) @ QUARTER_TURN_X, radius + tube
    else:
        rotation, z = random_rotation(rng), radius + tube + rng.uniform(0.0, 0.5) * extent
    if rng.random() < 0.5:
        colour = np.full(3, rng.uniform(0.02, 0.2))
    path = points @ rotation.T + np.r_[xy, z]
    specular, shininess = float(rng.uniform(0, 0.8)), float(rng.uniform(0, 1))
    return capsule_chain_primitives(path, tube, np.r_[colour, 1.0], specular, shininess)


def _tripod(rng: np.random.Generator, size: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Three legs from an apex to the table, sometimes with a centre column."""
    height = size * rng.uniform(0.6, 1.3)
    angles = np.radians(rng.uniform(0, 120) + np.arange(3) * 120 + rng.uniform(-15, 15, 3))
    spread = size * rng.uniform(0.25, 0.6)
    feet = np.column_stack([spread * np.cos(angles), spread * np.sin(angles), np.zeros(3)])
    points = np.vstack([[0.0, 0.0, height], feet, [0.0, 0.0, height * rng.uniform(0.2, 0.6)]])
    edges = [(0, 1), (0, 2), (0, 3)] + ([(0, 4)] if rng.random() < 0.5 else [])
    return points, edges


def _stand(rng: np.random.Generator, size: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Four legs joined by top rails and some lower rails (a chair, stool, table or rack);
    half of them with a back rising above two legs (a chair)."""
    w, d = size * rng.uniform(0.3, 1.0), size * rng.uniform(0.3, 1.0)
    h = size * rng.uniform(0.4, 1.0)
    corners = np.array([[-w, -d], [w, -d], [w, d], [-w, d]]) / 2
    feet = np.column_stack([corners, np.zeros(4)])
    tops = np.column_stack([corners, np.full(4, h)])
    low = np.column_stack([corners, np.full(4, h * rng.uniform(0.15, 0.5))])
    points = np.vstack([feet, tops, low])
    edges = [(i, i + 4) for i in range(4)] + [(4 + i, 4 + (i + 1) % 4) for i in range(4)]
    edges += [(8 + i, 8 + (i + 1) % 4) for i in range(4) if rng.random() < 0.5]
    if rng.random() < 0.5:
        back = h * rng.uniform(0.5, 1.0)
        points = np.vstack([points, tops[2:] + np.array([0.0, 0.0, back])])
        edges += [(6, 12), (7, 13), (12, 13)]
    return points, edges


def _bent_rail(rng: np.random.Generator, size: float) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Three to six straight tubes, each turned 40-130 degrees from the one before (a
    handrail, a bicycle's or a machine's frame); one in three closes into a loop."""
    count = int(rng.integers(3, 7))
    points = [np.zeros(3)]
    direction = rng.standard_normal(3)
    direction /= np.linalg.norm(direction)
    for _ in range(count):
        points.append(points[-1] + direction * size * rng.uniform(0.2, 0.7))
        turn = np.cross(direction, rng.standard_normal(3))
        turn /= max(float(np.linalg.norm(turn)), 1e-9)
        angle = np.radians(rng.uniform(40, 130))
        direction = np.cos(angle) * direction + np.sin(angle) * turn
    edges = [(i, i + 1) for i in range(count)]
    if rng.random() < 1 / 3:
        edges.append((count, 0))
    return np.array(points), edges


def frame(
    rng: np.random.Generator, xy: np.ndarray, extent: float, colour: np.ndarray
) -> list[Primitive]:
    """Straight tubes joined at corners that are not a cable: a tripod, the legs and rails
    of a chair, stool, table or rack, or a bent rail or machine frame.

    Each tube is at least 4 times as long as it is thick and meets the next at a corner
    (a cable bends smoothly). The tubes are bright metal, black or painted; a
    third of the frames have a ball at every joint. Frames stand on the table, or one in
    five lies on its side.
    """
    tube = float(np.clip(log_uniform(rng, 0.008, 0.05) * extent, 0.003, 0.04))
    size = max(rng.uniform(0.3, 1.2) * extent, 40 * tube)
    make = (_tripod, _stand, _bent_rail)[int(rng.choice(3, p=[0.3, 0.35, 0.35]))]
    points, edges = make(rng, size)
    rotation = rot_z(rng.uniform(0, 2 * np.pi))
    if rng.random() < 0.2:
        rotation = rotation @ QUARTER_TURN_X
    points = points @ rotation.T
    points += np.r_[xy, tube - points[:, 2].min()]
    finish = rng.random()
    if finish < 0.4:  # bright metal
        colour, specular, shininess = np.full(3, rng.uniform(0.5, 0.9)), 1.0, 0.9
    else:
        if finish < 0.7:
            colour = np.full(3, rng.uniform(0.02, 0.15))
        specular, shininess = float(rng.uniform(0, 0.8)), float(rng.uniform(0, 1))
    rgba = np.r_[colour, 1.0]
    parts = [
        p
        for i, j in edges
        for p in capsule_chain_primitives(points[[i, j]], tube, rgba, specular, shininess)
    ]
    if rng.random() < 1 / 3:
        joints = sorted({k for edge in edges for k in edge})
        ball = tube * rng.uniform(1.2, 1.8)
        parts += [
            Primitive("sphere", np.full(3, ball), points[k], np.eye(3), rgba, specular, shininess)
            for k in joints
        ]
    return parts


def cloth(
    rng: np.random.Generator, xy: np.ndarray, extent: float, colour: np.ndarray
) -> list[Primitive]:
    """A folded cloth: a sheet with 2-7 long, low, flattened ridges (folds) in its colour.

    A fold is a half-sunk ellipsoid 3-12 times as long as it is wide and at most 0.8 as
    high as half its width, so it is shaded like a flattened ridge that fades into the sheet
    at both ends, where a cable is round and ends. The folds fan out from one side of the
    sheet. The sheet lies on the table, or one in three hangs upright (a curtain or
    clothes).
    """
    length, width = rng.uniform(0.3, 1.2, 2) * extent
    if rng.random() < 0.6:
        colour = object_colour(rng) * rng.uniform(0.6, 1.0)
    rgba = np.r_[colour, 1.0]
    specular, shininess = float(rng.uniform(0, 0.3)), float(rng.uniform(0, 0.3))
    thick = max(0.002 * extent, 0.0005)
    parts = [
        Primitive("box", np.array([length / 2, width / 2, thick]), np.zeros(3), np.eye(3), rgba)
    ]
    heading = rng.uniform(-0.3, 0.3)
    for _ in range(int(rng.integers(2, 8))):
        half_width = min(log_uniform(rng, 0.02, 0.1) * extent, width / 4)
        half_length = min(half_width * rng.uniform(3, 12), length / 2)
        height = half_width * rng.uniform(0.3, 0.8)
        angle = heading + rng.uniform(-0.35, 0.35)
        centre = np.r_[
            rng.uniform(-0.5, 0.5) * (length - half_length), rng.uniform(-0.4, 0.4) * width, thick
        ]
        parts.append(
            Primitive(
                "ellipsoid",
                np.array([half_length, half_width, height]),
                centre,
                rot_z(angle),
                rgba,
                specular,
                shininess,
            )
        )
    if rng.random() < 1 / 3:
        pose, lift = rot_z(rng.uniform(0, 2 * np.pi)) @ QUARTER_TURN_X, width / 2
    else:
        pose, lift = rot_z(rng.uniform(0, 2 * np.pi)), thick
    for p in parts:
        p.position = pose @ p.position + np.r_[xy, lift]
        p.rotation = pose @ p.rotation
    return parts


#: Clutter made of several geoms: kind -> maker ``(rng, xy, extent, colour) -> primitives``.
_GROUPS = {"ring": ring, "frame": frame, "cloth": cloth}


def object_colour(rng: np.random.Generator) -> np.ndarray:
    """RGB of a large everyday object: a saturated paint or plastic, a skin tone, or dark."""
    kind = rng.random()
    if kind < 0.5:
        hsv = (rng.uniform(0, 180), rng.uniform(0.5, 1.0) * 255, rng.uniform(0.3, 1.0) * 255)
    elif kind < 0.7:
        hsv = (rng.uniform(3, 13), rng.uniform(0.25, 0.6) * 255, rng.uniform(0.35, 0.95) * 255)
    else:
        hsv = (rng.uniform(0, 180), rng.uniform(0, 0.4) * 255, rng.uniform(0.03, 0.25) * 255)
    pixel = np.array([[hsv]], dtype=np.float32).astype(np.uint8)
    return cv2.cvtColor(pixel, cv2.COLOR_HSV2RGB)[0, 0].astype(float) / 255.0


def foreground_objects(
    rng: np.random.Generator,
    config: LayoutConfig,
    camera: Camera,
    target: np.ndarray,
    extent: float,
) -> list[Primitive]:
    """Large smooth objects close to the camera: balls, blobs, boxes, drums and bottles.

    Real photos of cables hold people, machines, tools and furniture, large smooth and
    shaded shapes in saturated colours, skin tones or black; the clutter on the table is
    small beside them. Each is placed 5-60 % of the way from the table to the camera and
    spans 15-60 % of the half view there. None is long and thin: a bottle (capsule) is at
    most 3 times as long as it is wide.
    """
    lo, hi = config.foreground_count
    if hi <= 0:
        return []
    eye = camera.world_T_camera[:3, 3]
    distance = float(np.linalg.norm(eye - target))
    out = []
    for _ in range(int(rng.integers(lo, hi + 1))):
        depth = rng.uniform(0.4, 0.95) * distance
        half_view = depth * extent / (1.2 * distance)
        lateral = camera.world_T_camera[:3, :2] @ rng.uniform(-1.0, 1.0, 2) * half_view
        position = eye + (target - eye) / distance * depth + lateral
        s = rng.uniform(0.15, 0.6) * half_view
        kind = str(rng.choice(["ellipsoid", "ellipsoid", "sphere", "box", "cylinder", "capsule"]))
        size = rng.uniform(0.4, 1.0, 3) * s
        if kind == "capsule":
            size = np.array([s * rng.uniform(0.3, 0.6), 0.0, 0.0])
            size[1], size[2] = size[0], size[0] * rng.uniform(0.5, 2.0)
        elif kind == "sphere":
            size[:] = s
        position[2] = max(position[2], float(size.max()))
        out.append(
            Primitive(
                kind=kind,
                size=size,
                position=position,
                rotation=random_rotation(rng),
                rgba=np.r_[object_colour(rng), 1.0],
                specular=float(rng.uniform(0, 1.0)),
                shininess=float(rng.uniform(0, 1)),
            )
        )
    return out
