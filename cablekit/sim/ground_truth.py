"""Ground truth of a simulated sequence: flow from the target image, masks, cable motion.

Flow (DESIGN.md convention): ``flow(p)`` maps target pixel ``p`` to where the
same surface point is in image ``k``, ``I_k(p + flow(p)) ~ I_target(p)``. It is
computed by back-projecting every target pixel with the target depth, moving
the point with what it belongs to (static geometry stays; a cable point
follows its nearest cable element: the point at parameter ``s`` on the element
plus the offset from it, rotated by the element's minimal rotation),
re-projecting it into image ``k`` and checking visibility there with that
image's depth and segmentation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cablekit.camera import Camera
from cablekit.sim.render import RenderedImages


@dataclass
class TargetGeometry:
    """Target-image pixels and the 3D points behind them, prepared once per sequence.

    Parameters
    ----------
    height, width : int
    pixels : (P, 2) int array
        ``(row, col)`` of target pixels with depth.
    points : (P, 3) float array
        Their world points, metres.
    cable : (P,) int array
        Cable instance id per pixel, -1 for static geometry.
    geom : (P,) int array
        Geom id per pixel (-1 on cables).
    element, param : (P,) arrays
        Nearest element of the cable and the parameter ``s`` in [0, 1] along it.
    offset : (P, 3) float array
        Point minus its foot on the element, metres.
    depth : (H, W) float32 array
        The target depth, metres.
    cable_image, geom_image : (H, W) int arrays
        The target's cable and geom ids.
    selections : list of (P_c,) int arrays
        Per cable, the positions (into ``pixels``) of its target pixels.
    """

    height: int
    width: int
    pixels: np.ndarray
    points: np.ndarray
    cable: np.ndarray
    geom: np.ndarray
    element: np.ndarray
    param: np.ndarray
    offset: np.ndarray
    depth: np.ndarray
    cable_image: np.ndarray
    geom_image: np.ndarray
    selections: list[np.ndarray] = field(repr=False)


def nearest_element(points: np.ndarray, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nearest polyline element and the foot parameter of each point.

    Parameters
    ----------
    points : (P, 3) float array
    vertices : (V, 3) float array
        Cable centre line.

    Returns
    -------
    element : (P,) int array in ``0 .. V - 2``
    param : (P,) float array in [0, 1], foot = ``v[e] + s (v[e+1] - v[e])``
    """
    a = vertices[:-1]
    d = vertices[1:] - a
    dd = np.einsum("ij,ij->i", d, d)
    best_e = np.zeros(len(points), dtype=np.int64)
    best_s = np.zeros(len(points))
    for chunk in range(0, len(points), 4096):
        p = points[chunk : chunk + 4096]
        rel = p[:, None, :] - a[None]
        s = np.clip(np.einsum("pej,ej->pe", rel, d) / np.maximum(dd, 1e-12), 0.0, 1.0)
        foot = a[None] + s[..., None] * d[None]
        dist = np.linalg.norm(p[:, None, :] - foot, axis=2)
        e = np.argmin(dist, axis=1)
        rows = np.arange(len(p))
        best_e[chunk : chunk + len(p)] = e
        best_s[chunk : chunk + len(p)] = s[rows, e]
    return best_e, best_s


def minimal_rotations(from_dirs: np.ndarray, to_dirs: np.ndarray) -> np.ndarray:
    """Rotations taking unit vectors ``a`` to ``b`` with the smallest angle, ``(E, 3, 3)``.

    Rodrigues: ``R = I + [v]x + [v]x^2 / (1 + c)`` with ``v = a x b``, ``c = a . b``.
    """
    a = from_dirs / np.linalg.norm(from_dirs, axis=1, keepdims=True)
    b = to_dirs / np.linalg.norm(to_dirs, axis=1, keepdims=True)
    v = np.cross(a, b)
    c = np.einsum("ij,ij->i", a, b)
    vx = np.zeros((len(a), 3, 3))
    vx[:, 0, 1], vx[:, 0, 2], vx[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    vx[:, 1, 0], vx[:, 2, 0], vx[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    factor = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3)[None] + vx + (vx @ vx) * factor[:, None, None]


def target_geometry(
    images: RenderedImages, camera: Camera, cable_vertices: list[np.ndarray]
) -> TargetGeometry:
    """Prepare the target image's pixels for flow (see the module docstring).

    Parameters
    ----------
    images : RenderedImages
        The target image, rendered with segmentation.
    camera : Camera
    cable_vertices : list of (V_c, 3) arrays
        Cable centre lines in the target state.
    """
    h, w = images.depth.shape
    rows, cols = np.nonzero(images.depth > 0)
    uv = np.column_stack([cols, rows]).astype(np.float64)
    points = camera.backproject(uv, images.depth[rows, cols])
    cable = images.cable_ids[rows, cols].astype(np.int64)
    geom = images.geom_ids[rows, cols].astype(np.int64)
    element = np.zeros(len(rows), dtype=np.int64)
    param = np.zeros(len(rows))
    offset = np.zeros((len(rows), 3))
    selections = [np.flatnonzero(cable == c) for c in range(len(cable_vertices))]
    for sel, verts in zip(selections, cable_vertices, strict=True):
        if sel.size == 0:
            continue
        e, s = nearest_element(points[sel], verts)
        foot = verts[e] + s[:, None] * (verts[e + 1] - verts[e])
        element[sel], param[sel], offset[sel] = e, s, points[sel] - foot
    return TargetGeometry(
        h,
        w,
        np.column_stack([rows, cols]),
        points,
        cable,
        geom,
        element,
        param,
        offset,
        images.depth,
        images.cable_ids,
        images.geom_ids,
        selections,
    )


def moved_cable_points(
    target: TargetGeometry, selection: np.ndarray, verts_target: np.ndarray, verts_k: np.ndarray
) -> np.ndarray:
    """World points of target cable pixels ``selection`` at the state of image ``k``, (S, 3)."""
    e, s = target.element[selection], target.param[selection]
    rot = minimal_rotations(verts_target[1:] - verts_target[:-1], verts_k[1:] - verts_k[:-1])
    foot = verts_k[e] + s[:, None] * (verts_k[e + 1] - verts_k[e])
    return foot + np.einsum("pij,pj->pi", rot[e], target.offset[selection])


def ground_truth_flow(
    target: TargetGeometry,
    images: RenderedImages,
    camera: Camera,
    cable_vertices_target: list[np.ndarray],
    cable_vertices_k: list[np.ndarray],
    depth_tolerance: float = 0.005,
) -> tuple[np.ndarray, np.ndarray]:
    """Flow from the target image to image ``k`` and where it is known.

    Parameters
    ----------
    target : TargetGeometry
    images : RenderedImages
        Image ``k`` rendered with segmentation.
    camera : Camera
        The (static) camera.
    cable_vertices_target, cable_vertices_k : lists of (V_c, 3) arrays
        Cable centre lines in the target state and in image ``k``'s state.
    depth_tolerance : float
        A moved point is visible in image ``k`` when the rendered depth there
        is within this many metres of its predicted depth (and the pixel shows
        the same object).

    Returns
    -------
    flow : (H, W, 2) float32 ``(du, dv)`` pixels, 0 where unknown.
    valid : (H, W) bool, True where the point is visible in image ``k``.
    """
    h, w = target.height, target.width
    flow = np.zeros((h, w, 2), dtype=np.float32)
    valid = np.zeros((h, w), dtype=bool)
    rows, cols = target.pixels[:, 0], target.pixels[:, 1]
    # static geometry: the same object (or unsegmented static geometry) at the same depth
    valid[:] = (
        (target.cable_image < 0)
        & (target.depth > 0)
        & (images.cable_ids < 0)
        & (images.geom_ids == target.geom_image)
        & (np.abs(images.depth - target.depth) < depth_tolerance)
    )
    for k, (vt, vk) in enumerate(zip(cable_vertices_target, cable_vertices_k, strict=True)):
        sel = target.selections[k]
        if sel.size == 0:
            continue
        pts = moved_cable_points(target, sel, vt, vk)
        uv, z = camera.project(pts)
        ok = np.all(np.isfinite(uv), axis=1) & camera.in_image(uv) & (z > 0)
        px = np.zeros((len(sel), 2), dtype=np.int64)
        px[ok] = np.round(uv[ok]).astype(np.int64)
        px[:, 0] = np.clip(px[:, 0], 0, w - 1)
        px[:, 1] = np.clip(px[:, 1], 0, h - 1)
        ok &= images.cable_ids[px[:, 1], px[:, 0]] == k
        ok &= np.abs(images.depth[px[:, 1], px[:, 0]] - z) < depth_tolerance
        rr, cc = rows[sel], cols[sel]
        flow[rr, cc, 0] = np.where(ok, uv[:, 0] - cc, 0.0)
        flow[rr, cc, 1] = np.where(ok, uv[:, 1] - rr, 0.0)
        valid[rr, cc] = ok
    return flow, valid


def grasped_segment_mask(
    images: RenderedImages, camera: Camera, cable: int, grasp_point: np.ndarray, radius: float
) -> np.ndarray:
    """Visible pixels of the grasped cable within ``radius`` metres of the grasp point, (H, W)."""
    rows, cols = np.nonzero(images.cable_ids == cable)
    mask = np.zeros(images.depth.shape, dtype=bool)
    if rows.size == 0:
        return mask
    pts = camera.backproject(np.column_stack([cols, rows]).astype(float), images.depth[rows, cols])
    near = np.linalg.norm(pts - np.asarray(grasp_point, float), axis=1) <= radius
    mask[rows[near], cols[near]] = True
    return mask


def cable_motion(vertices: np.ndarray) -> dict[str, float]:
    """How much a cable moved during a sequence.

    Parameters
    ----------
    vertices : (N, V, 3) float array
        Its vertices at every frame.

    Returns
    -------
    dict with ``max_displacement`` (largest distance of any vertex from its
    first-frame position, any frame, metres) and ``final_displacement``
    (largest distance between first and target frame, metres).
    """
    d = np.linalg.norm(vertices - vertices[0][None], axis=2)
    return {
        "max_displacement": float(d.max()),
        "final_displacement": float(d[-1].max()),
    }
