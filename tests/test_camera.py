import numpy as np
import pytest

from cablekit.camera import Camera, invert_transform, transform_points
from cablekit.errors import InputError


def _pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    if np.linalg.det(q) < 0:
        q[:, 0] *= -1
    T = np.eye(4)
    T[:3, :3] = q
    T[:3, 3] = rng.normal(size=3)
    return T


def test_project_backproject_round_trip_with_distortion():
    rng = np.random.default_rng(0)
    cam = Camera(
        np.array([[600.0, 0, 320.5], [0, 590.0, 241.0], [0, 0, 1]]),
        640,
        480,
        distortion=np.array([-0.12, 0.05, 0.001, -0.002, 0.01]),
        world_T_camera=_pose(rng),
    )
    pts_cam = np.column_stack(
        [rng.uniform(-0.3, 0.3, 50), rng.uniform(-0.2, 0.2, 50), rng.uniform(0.5, 2, 50)]
    )
    pts_world = transform_points(cam.world_T_camera, pts_cam)
    uv, z = cam.project(pts_world)
    np.testing.assert_allclose(z, pts_cam[:, 2], atol=1e-12)
    back = cam.backproject(uv, z)
    np.testing.assert_allclose(back, pts_world, atol=1e-8)


def test_projection_of_known_point_and_distortion_moves_it():
    cam = Camera.from_intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    uv, z = cam.project_camera(np.array([0.1, -0.05, 1.0]))
    np.testing.assert_allclose(uv, [[370.0, 215.0]])
    assert z[0] == 1.0
    bent = Camera(cam.K, 640, 480, distortion=np.array([-0.2, 0, 0, 0, 0]))
    uv_d, _ = bent.project_camera(np.array([0.1, -0.05, 1.0]))
    r2 = 0.1**2 + 0.05**2
    np.testing.assert_allclose(uv_d, [[320 + 50 * (1 - 0.2 * r2), 240 - 25 * (1 - 0.2 * r2)]])
    np.testing.assert_allclose(bent.undistort_pixels(uv_d), [[370.0, 215.0]], atol=1e-9)


def test_point_behind_camera_projects_to_nan():
    cam = Camera.from_intrinsics(500.0, 500.0, 320.0, 240.0, 640, 480)
    uv, _ = cam.project_camera(np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]))
    assert np.isnan(uv[0]).all() and np.isfinite(uv[1]).all()


def test_rays_pass_through_backprojected_points():
    rng = np.random.default_rng(1)
    cam = Camera.cmcor_default().with_pose(_pose(rng))
    uv = np.array([[100.0, 50.0], [645.55, 363.13], [1200.0, 700.0]])
    origins, dirs = cam.rays(uv)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    pts = cam.backproject(uv, np.array([1.0, 2.0, 0.5]))
    v = pts - origins
    cross = np.cross(v, dirs)
    np.testing.assert_allclose(cross, 0.0, atol=1e-9)
    # the principal point's ray is the optical axis
    np.testing.assert_allclose(dirs[1], cam.world_T_camera[:3, 2], atol=1e-12)


def test_resized_intrinsics_keep_pixel_centres():
    cam = Camera.cmcor_default(640, 360)
    assert cam.width == 640 and cam.height == 360
    np.testing.assert_allclose(cam.fx, 644.86 / 2)
    np.testing.assert_allclose(cam.cx, (645.55 + 0.5) / 2 - 0.5)
    full = Camera.cmcor_default()
    # a 3D point lands on the corresponding pixel in both resolutions
    p = np.array([0.2, 0.1, 1.0])
    (u1, v1), _ = full.project_camera(p)[0][0], None
    (u2, v2) = cam.project_camera(p)[0][0]
    np.testing.assert_allclose([(u1 + 0.5) / 2 - 0.5, (v1 + 0.5) / 2 - 0.5], [u2, v2])


def test_invert_transform_and_dict_round_trip():
    rng = np.random.default_rng(2)
    T = _pose(rng)
    np.testing.assert_allclose(invert_transform(T) @ T, np.eye(4), atol=1e-12)
    cam = Camera.cmcor_default().with_pose(T)
    again = Camera.from_dict(cam.to_dict())
    np.testing.assert_allclose(again.world_T_camera, T)
    np.testing.assert_allclose(again.K, cam.K)


def test_bad_camera_input_raises():
    with pytest.raises(InputError, match="K"):
        Camera(np.eye(2), 10, 10)
    with pytest.raises(InputError, match="size"):
        Camera(np.eye(3), 0, 10)
    with pytest.raises(InputError, match=r"\(N, 2\)"):
        Camera.cmcor_default().rays(np.zeros((4, 3)))
