"""Cables as tube meshes: one draw per cable instead of one capsule per segment.

Software OpenGL (llvmpipe) pays per drawn geom, so a cable of 40 capsules
costs 40 draws in every pass (shadow map, lighting, segmentation). A tube
is one mesh: ``rings x sides`` vertices around the centre line, with smooth
outward normals, whose vertices are rewritten and re-uploaded per image into
a fixed mesh slot of the renderer's model (:func:`tube_slot_xml`). Unused
rings collapse onto the last ring (zero-area triangles draw nothing); the
ends are closed by spheres of the cable's radius, as a capsule chain's are.
"""

from __future__ import annotations

import numpy as np


def tube_faces(rings: int, sides: int) -> np.ndarray:
    """Triangles of a tube of ``rings`` rings of ``sides`` vertices: ``(2 (rings-1) sides, 3)`` int.

    Vertex ``r * sides + s`` is side ``s`` of ring ``r``; the triangles wind
    counter-clockwise seen from outside for frames built by :func:`ring_frames`.
    """
    r, s = np.meshgrid(np.arange(rings - 1), np.arange(sides), indexing="ij")
    p = r * sides + s
    q = r * sides + (s + 1) % sides
    first = np.stack([p, q, p + sides], axis=-1)
    second = np.stack([q, q + sides, p + sides], axis=-1)
    return np.stack([first, second], axis=2).reshape(-1, 3)


def ring_frames(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning each ring's plane, transported along the line without twist.

    Parameters
    ----------
    points : (N, 3) array, N >= 2
        Centre line, metres.

    Returns
    -------
    u, v : (N, 3) arrays
        ``u[i]``, ``v[i]`` and the tangent at point ``i`` form a right-handed frame;
        ``u`` is carried from ring to ring by the smallest rotation (parallel transport).
    """
    tangent = np.empty_like(points, dtype=np.float64)
    tangent[1:-1] = points[2:] - points[:-2]
    tangent[0] = points[1] - points[0]
    tangent[-1] = points[-1] - points[-2]
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-12)
    t0 = tangent[0]
    helper = np.array([1.0, 0, 0]) if abs(t0[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.empty_like(tangent)
    current = np.cross(helper, t0)
    for i, t in enumerate(tangent.tolist()):
        d = current[0] * t[0] + current[1] * t[1] + current[2] * t[2]
        current = current - d * np.asarray(t)
        norm = float(np.sqrt(current @ current))
        if norm < 1e-9:  # the line folds back on itself: any perpendicular will do
            h = np.array([1.0, 0, 0]) if abs(t[0]) < 0.9 else np.array([0, 1.0, 0])
            current = np.cross(h, t)
            norm = float(np.sqrt(current @ current))
        current = current / norm
        u[i] = current
    v = np.cross(tangent, u)
    return u, v


def tube_vertices(
    points: np.ndarray, radius: float, rings: int, sides: int
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and unit normals of a tube of ``radius`` m around ``points``, ``rings`` rings.

    Parameters
    ----------
    points : (N, 3) array, 2 <= N <= rings
    radius : float, metres
    rings, sides : int
        The mesh slot's size; rings past ``N`` repeat the last ring.

    Returns
    -------
    vertices, normals : (rings * sides, 3) float32 arrays
    """
    n = len(points)
    if not 2 <= n <= rings:
        raise ValueError(f"tube: expected 2 to {rings} points, got {n}")
    u, v = ring_frames(points)
    angle = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    directions = (
        np.cos(angle)[None, :, None] * u[:, None] + np.sin(angle)[None, :, None] * v[:, None]
    )
    vertices = points[:, None, :] + radius * directions
    if n < rings:
        vertices = np.concatenate([vertices, np.repeat(vertices[-1:], rings - n, 0)])
        directions = np.concatenate([directions, np.repeat(directions[-1:], rings - n, 0)])
    return (
        vertices.reshape(-1, 3).astype(np.float32),
        directions.reshape(-1, 3).astype(np.float32),
    )


def tube_slot_xml(name: str, rings: int, sides: int) -> str:
    """A ``<mesh>`` asset holding a straight tube of ``rings x sides`` vertices (a slot to fill)."""
    line = np.column_stack([np.linspace(0.0, 1.0, rings), np.zeros(rings), np.zeros(rings)])
    vertices, normals = tube_vertices(line, 0.01, rings, sides)
    faces = tube_faces(rings, sides)

    def text(a: np.ndarray) -> str:
        return " ".join(f"{x:.6g}" for x in a.ravel())

    return (
        f'<mesh name="{name}" inertia="shell" vertex="{text(vertices)}" '
        f'normal="{text(normals)}" face="{" ".join(map(str, faces.ravel()))}"/>'
    )
