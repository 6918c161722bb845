"""Ground-truth geometry helpers: nearest cable element, minimal rotations, cable motion."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.sim.ground_truth import (
    cable_motion,
    ground_truth_flow,
    minimal_rotations,
    nearest_element,
    target_geometry,
)
from cablekit.sim.render import RenderedImages


def test_nearest_element_and_parameter():
    verts = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 1.0, 0]])
    pts = np.array([[0.25, 0.1, 0], [1.1, 0.75, 0], [-1.0, 0.0, 0.0]])
    e, s = nearest_element(pts, verts)
    assert e.tolist() == [0, 1, 0]
    np.testing.assert_allclose(s, [0.25, 0.75, 0.0])


def test_minimal_rotation_maps_a_to_b_and_keeps_the_axis_normal():
    a = np.array([[1.0, 0, 0], [0, 0, 1.0]])
    b = np.array([[0, 1.0, 0], [0, 0, 1.0]])
    R = minimal_rotations(a, b)
    np.testing.assert_allclose(R[0] @ a[0], b[0], atol=1e-12)
    np.testing.assert_allclose(R[0] @ [0, 0, 1.0], [0, 0, 1.0], atol=1e-12)
    np.testing.assert_allclose(R[1], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[0] @ R[0].T, np.eye(3), atol=1e-12)


def test_cable_motion():
    v = np.zeros((3, 4, 3))
    v[1, 2] = [0.0, 0.03, 0.0]
    v[2, 2] = [0.0, 0.01, 0.0]
    m = cable_motion(v)
    assert m["max_displacement"] == pytest.approx(0.03)
    assert m["final_displacement"] == pytest.approx(0.01)


def _flat_cable_images(camera: Camera, z: float, shift: float) -> RenderedImages:
    """A synthetic view: a horizontal 'cable' band at depth z, shifted by ``shift`` pixels."""
    h, w = camera.height, camera.width
    depth = np.full((h, w), 2.0, np.float32)
    cable = np.full((h, w), -1, np.int32)
    rows = slice(18, 22)
    cols = slice(int(5 + shift), int(35 + shift))
    depth[rows, cols] = z
    cable[rows, cols] = 0
    return RenderedImages(np.zeros((h, w, 3), np.uint8), depth, cable, np.full((h, w), -1))


def test_flow_of_a_translated_cable_is_the_translation():
    camera = Camera.from_intrinsics(100.0, 100.0, 19.5, 19.5, 40, 40)
    z = 1.0
    # cable centre line along x at image row 19.5 (y = 0), depth z (surface at the band)
    verts_t = np.array([[-0.2, 0.0, z], [0.0, 0.0, z], [0.2, 0.0, z]])
    dx = 0.03  # 3 px at f = 100, z = 1
    verts_k = verts_t + np.array([dx, 0.0, 0.0])
    target = target_geometry(_flat_cable_images(camera, z, 0), camera, [verts_t])
    flow, valid = ground_truth_flow(
        target, _flat_cable_images(camera, z, 3), camera, [verts_t], [verts_k]
    )
    band = np.zeros((40, 40), bool)
    band[18:22, 5:35] = True
    assert valid[band].all()
    np.testing.assert_allclose(flow[band], [[3.0, 0.0]] * band.sum(), atol=1e-4)
    # background the cable moved over is hidden in image k; the rest is static and valid
    assert not valid[18:22, 35:38].any()
    assert valid[0:10].all() and np.all(flow[0:10] == 0)
