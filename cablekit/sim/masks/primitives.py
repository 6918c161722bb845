"""What a mask scene is made of: :class:`Primitive` geoms, and the random rotations and
sizes the scene makers draw them with."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.sim.masks import curves


@dataclass
class Primitive:
    """One geom: ``kind`` in plane/box/cylinder/capsule/sphere/ellipsoid/tube.

    ``size`` follows MuJoCo (half sizes; capsule ``(r, r, half_length)``),
    ``rotation`` is the 3x3 world-from-geom matrix, ``texture`` a slot or -1 and
    ``texrepeat`` an index into the renderer's ``TEXTURE_REPEATS``. A ``"tube"``
    is a whole solid-colour cable: radius ``size[0]`` around the ``(N, 3)`` centre
    line ``path`` (world frame; ``position`` and ``rotation`` unused).
    """

    kind: str
    size: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    rgba: np.ndarray
    specular: float = 0.3
    shininess: float = 0.3
    emission: float = 0.0
    texture: int = -1
    texrepeat: int = 0
    label: int = 0
    path: np.ndarray | None = None


def rot_z(angle: float) -> np.ndarray:
    """Rotation by ``angle`` radians about the world z axis."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random 3x3 rotation matrix."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q *= np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    return q


def log_uniform(rng: np.random.Generator, lo: float, hi: float) -> float:
    """A number between ``lo`` and ``hi``, uniform in its logarithm."""
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def capsule_chain_primitives(
    points: np.ndarray,
    radius: float,
    rgba: np.ndarray,
    specular: float,
    shininess: float,
    label: int = 0,
    emission: float = 0.0,
) -> list[Primitive]:
    """Capsules of ``radius`` m joining consecutive ``(N, 3)`` ``points``, one geom each.

    ``rgba`` is one ``(4,)`` colour or ``(N - 1, 4)``, one per capsule. Neighbouring
    capsules share their end spheres, so the chain shows no seams.
    """
    centers, rotations, half = curves.capsule_chain(points)
    colours = np.broadcast_to(np.asarray(rgba, float), (len(half), 4))
    return [
        Primitive(
            kind="capsule",
            size=np.array([radius, radius, h]),
            position=c,
            rotation=R,
            rgba=col,
            specular=specular,
            shininess=shininess,
            emission=emission,
            label=label,
        )
        for c, R, h, col in zip(centers, rotations, half, colours, strict=True)
    ]
