"""Cables as flexcomp rods and the offscreen renderer (tiny scenes)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.sim.cables import (
    MJCF_OPTION,
    CableSpec,
    bind_cables,
    cable_mjcf,
    cable_vertices,
    nearest_vertex,
    resample_route,
    route_with_slack,
    vertex_body,
)
from cablekit.sim.render import OffscreenRenderer, gl_frustum

W, H = 160, 120


def _look_along_y(position) -> np.ndarray:
    """Camera pose looking along world +y with image y down = world -z."""
    T = np.eye(4)
    T[:3, :3] = np.column_stack([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    T[:3, 3] = position
    return T


@pytest.fixture(scope="module")
def scene():
    spec = CableSpec(
        "hose0",
        route_with_slack([-0.3, 0, 0.5], [0.3, 0, 0.5], [0, 1, 0]),
        stripe_rgba=(1, 1, 0, 1),
        segments=20,
    )
    xml = f"""<mujoco>{MJCF_OPTION}<worldbody><light pos="0 -1 2" dir="0 0.5 -1"/>
    <geom name="board" type="box" size="0.6 0.01 0.6" pos="0 0.1 0.4" rgba="0.7 0.6 0.4 1"/>
    <geom name="ball" type="sphere" size="0.02" pos="0.13 -0.05 0.31" rgba="1 0 0 1"/>
    {cable_mjcf(spec)}</worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    cables = bind_cables(model, [spec])
    camera = Camera.from_intrinsics(90.0, 120.0, 70.3, 50.8, W, H).with_pose(
        _look_along_y([0.0, -1.0, 0.4])
    )
    renderer = OffscreenRenderer(model, W, H, cables)
    yield model, data, cables, camera, renderer
    renderer.close()


def test_resample_route_equal_segments_and_endpoints():
    route = np.array([[0, 0, 0], [0.1, 0.05, 0], [0.2, 0, 0], [0.3, 0.02, 0.0]])
    v = resample_route(route, 30)
    lengths = np.linalg.norm(np.diff(v, axis=0), axis=1)
    assert v.shape == (31, 3)
    np.testing.assert_allclose(v[[0, -1]], route[[0, -1]])
    assert lengths.std() / lengths.mean() < 0.01


def test_route_with_slack_is_longer_by_slack():
    r = route_with_slack([0, 0, 0], [0.5, 0, 0], [0, 0, 1], slack=0.2, waves=2)
    length = np.linalg.norm(np.diff(resample_route(r, 200), axis=0), axis=1).sum()
    assert length == pytest.approx(0.6, rel=0.01)


def test_pinned_ends_have_no_body_and_cannot_be_grasped(scene):
    _, _, cables, _, _ = scene
    c = cables[0]
    assert c.vertex_count == 21
    assert c.pinned.tolist() == [True, True] + [False] * 17 + [True, True]
    with pytest.raises(InputError):
        vertex_body(c, 0)
    assert vertex_body(c, 10) > 0


def test_nearest_vertex(scene):
    _, data, cables, _, _ = scene
    verts = cable_vertices(data, cables[0])
    cable, vertex, dist = nearest_vertex(data, cables, verts[7] + [0, 0.001, 0])
    assert (cable, vertex) == (0, 7)
    assert dist == pytest.approx(0.001)


def test_gl_frustum_matches_pinhole():
    cam = Camera.from_intrinsics(100.0, 50.0, 79.5, 59.5, 160, 120)
    center, half_width, bottom, top = gl_frustum(cam, 1.0)
    assert center == pytest.approx(0.0)
    assert half_width == pytest.approx(0.8)
    assert (bottom, top) == pytest.approx((-1.2, 1.2))


def test_projection_lands_on_rendered_pixel(scene):
    model, data, _, camera, renderer = scene
    images = renderer.render(data, camera)
    ball = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ball")
    rows, cols = np.nonzero(images.geom_ids == ball)
    uv, z = camera.project(np.array([0.13, -0.05, 0.31]))
    # the sphere's silhouette centroid is its centre's projection (within 0.5 px)
    assert abs(cols.mean() - uv[0, 0]) < 0.5
    assert abs(rows.mean() - uv[0, 1]) < 0.5
    # metric z-depth: nearest point of the ball, and the board's front face
    assert images.depth[rows, cols].min() == pytest.approx(z[0] - 0.02, abs=1e-3)
    board = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "board")
    assert np.median(images.depth[images.geom_ids == board]) == pytest.approx(1.09, abs=1e-3)
    assert images.rgb.dtype == np.uint8 and images.rgb.shape == (H, W, 3)
    assert images.depth.dtype == np.float32


def test_cable_pixels_are_labelled_and_continuous(scene):
    _, data, cables, camera, renderer = scene
    images = renderer.render(data, camera)
    assert sorted(np.unique(images.cable_ids).tolist()) == [-1, 0]
    uv, _ = camera.project(cable_vertices(data, cables[0]))
    px = np.round(uv).astype(int)
    inside = (px[:, 0] >= 0) & (px[:, 0] < W) & (px[:, 1] >= 0) & (px[:, 1] < H)
    assert inside.sum() >= 15
    assert np.all(images.cable_ids[px[inside, 1], px[inside, 0]] == 0)
    # no pinholes: points along each element, not only vertices, hit the cable
    verts = cable_vertices(data, cables[0])
    mid = 0.5 * (verts[1:] + verts[:-1])
    uvm, _ = camera.project(mid)
    pm = np.round(uvm).astype(int)
    ok = (pm[:, 0] >= 0) & (pm[:, 0] < W) & (pm[:, 1] >= 0) & (pm[:, 1] < H)
    assert np.all(images.cable_ids[pm[ok, 1], pm[ok, 0]] == 0)


def test_render_rejects_wrong_camera_size(scene):
    _, data, _, camera, renderer = scene
    with pytest.raises(InputError):
        renderer.render(data, camera.resized(80, 60))
