"""Synthetic wrist-camera captures of a tube along a known 3D curve (no physics, no OpenGL).

An evaluation capture independent of the MuJoCo rack of ``reconstruct study``:
a tube (radius 4 mm) along a smooth 3D centre line lying on a table (z = 0,
z up), seen by a 640x480 camera with f = 600 px from 0.3 m above, along a
linear trajectory whose baseline runs along the cable or a circular one about
the cable's axis. The silhouette of a tube is the union of the silhouettes of
the spheres centred on its centre line, so a pixel is cable when its ray passes
within ``radius`` of some centre-line sample; masks are rendered at
``supersample`` x the resolution and area-downsampled (a pixel is cable when
more than half of it is covered).

Curve families (:data:`CURVES`): ``s_bend`` (an S in plan view with a lift),
``baseline`` (nearly straight, along the linear baseline: the epipolar
lines run along it), ``loop3d`` (an arch that leaves the table by several
centimetres and folds back in plan view) and ``wave`` (several bends).
A second tube crossing above the target (``occluder=True``) hides part of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.multiview.trajectory import CircularTrajectory, LinearTrajectory, look_at

CURVES = ("s_bend", "baseline", "loop3d", "wave")
TRAJECTORY_KINDS = ("linear", "circular")


@dataclass(frozen=True)
class TubeCaptureConfig:
    """Camera and tube of :func:`tube_capture`.

    Attributes
    ----------
    width, height : int
        Image size, pixels.
    focal_px : float
        Focal length, pixels.
    camera_height : float
        Height of the reference camera above the table, metres.
    radius : float
        Tube radius, metres.
    supersample : int
        Masks are rendered at this many times the resolution, then area-downsampled.
    linear_length : float
        Length of the linear trajectory (along world x, the cable's direction), metres.
    circular_angle : float
        Swept angle of the circular trajectory about the cable's axis, radians.
    """

    width: int = 640
    height: int = 480
    focal_px: float = 600.0
    camera_height: float = 0.3
    radius: float = 0.004
    supersample: int = 4
    linear_length: float = 0.10
    circular_angle: float = np.pi / 2


@dataclass(frozen=True)
class TubeCapture:
    """Views of a synthetic tube.

    Attributes
    ----------
    cameras : list of Camera
        With poses, in trajectory order.
    masks : list of (H, W) bool arrays
        Visible target cable per view (an occluder's pixels are not cable).
    centerline : (M, 3) float array
        True centre line, metres, ordered.
    occluder_masks : list of (H, W) bool arrays or None
        Pixels of the occluding cable, per view.
    images : list of (H, W, 3) uint8 arrays
        RGB views (red target, blue occluder, grey table), for mask models.
    """

    cameras: list[Camera]
    masks: list[np.ndarray]
    centerline: np.ndarray
    occluder_masks: list[np.ndarray] | None = None
    images: list[np.ndarray] | None = None


def _resample(points: np.ndarray, spacing: float) -> np.ndarray:
    """Points evenly spaced by ``spacing`` (metres) along a polyline, ``(M, 3)``."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    t = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.column_stack([np.interp(t, s, points[:, k]) for k in range(3)])


def tube_curve(kind: str, rng: np.random.Generator, spacing: float = 5e-4) -> np.ndarray:
    """A random smooth cable centre line of one family, metres, ``(M, 3)``.

    The cable runs roughly along world x, centred near the origin, on the table
    (z >= radius) with a lift; its parameters (length, amplitudes, phase) are
    drawn from ``rng``.

    Parameters
    ----------
    kind : str
        One of :data:`CURVES`.
    rng : numpy.random.Generator
    spacing : float
        Distance between returned points, metres.
    """
    t = np.linspace(-0.5, 0.5, 2000)
    length = rng.uniform(0.17, 0.22)
    x = length * t
    if kind == "s_bend":
        y = rng.uniform(0.025, 0.04) * np.sin(2 * np.pi * t + rng.uniform(-0.4, 0.4))
        z = rng.uniform(0.02, 0.035) * np.exp(-(((t - rng.uniform(-0.2, 0.2)) / 0.2) ** 2))
    elif kind == "baseline":
        y = rng.uniform(0.003, 0.008) * np.sin(np.pi * t + rng.uniform(0, np.pi))
        z = rng.uniform(0.01, 0.03) * np.cos(np.pi * t) ** 2
    elif kind == "loop3d":
        # an arch that folds back over itself in plan view: x runs back and forth
        a = rng.uniform(0.03, 0.045)
        x = length * t - a * np.sin(2 * np.pi * t) * 1.3
        y = rng.uniform(0.03, 0.045) * np.sin(2 * np.pi * t + rng.uniform(-0.3, 0.3))
        z = rng.uniform(0.04, 0.06) * np.exp(-((t / 0.22) ** 2))
    elif kind == "wave":
        y = rng.uniform(0.012, 0.02) * np.sin(4 * np.pi * t + rng.uniform(0, 2 * np.pi))
        z = rng.uniform(0.015, 0.03) * (0.5 + 0.5 * np.sin(2 * np.pi * t + rng.uniform(0, 6)))
    else:
        raise InputError(f"kind: expected one of {', '.join(CURVES)}, got {kind!r}")
    angle = rng.uniform(-0.15, 0.15)
    c, s = np.cos(angle), np.sin(angle)
    pts = np.column_stack([c * x - s * y, s * x + c * y, z + 0.004])
    return _resample(pts, spacing)


def occluder_curve(target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A straight-ish cable crossing above the target near its middle, along world y, ``(M, 3)``."""
    centre = target[int(len(target) * rng.uniform(0.3, 0.7))]
    t = np.linspace(-0.1, 0.1, 400)
    x = centre[0] + 0.02 * t + rng.uniform(-0.01, 0.01)
    z = np.full_like(t, max(float(target[:, 2].max()), 0.0) + 0.015)
    return _resample(np.column_stack([x, centre[1] + t, z]), 5e-4)


def supersampled_camera(camera: Camera, factor: int) -> Camera:
    """The same camera with ``factor`` x the resolution (pixel centres kept consistent)."""
    K = camera.K.copy()
    K[:2, :2] *= factor
    K[:2, 2] = (K[:2, 2] + 0.5) * factor - 0.5
    return Camera(
        K, camera.width * factor, camera.height * factor, camera.distortion, camera.world_T_camera
    )


def render_tube(camera: Camera, centerline: np.ndarray, radius: float) -> np.ndarray:
    """Pixels of ``camera`` whose ray passes within ``radius`` of the centre line, ``(H, W)`` bool.

    Each centre-line sample is a sphere; a pixel with unit ray ``d`` (camera
    frame) sees the sphere at ``c`` when ``(d . c)^2 >= |c|^2 - r^2``.
    """
    T = camera.camera_T_world
    c = centerline @ T[:3, :3].T + T[:3, 3]
    c = c[c[:, 2] > radius]
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    if len(c) == 0:
        return mask
    uv = c[:, :2] / c[:, 2:3] * [camera.fx, camera.fy] + camera.K[:2, 2]
    half = int(np.ceil(camera.fx * radius / (c[:, 2].min() - radius) * 1.3)) + 2
    off = np.arange(-half, half + 1)
    du, dv = np.meshgrid(off, off)
    du, dv = du.ravel(), dv.ravel()
    chunk = max(1, 2_000_000 // du.size)
    for s in range(0, len(c), chunk):
        cc, cu = c[s : s + chunk], np.round(uv[s : s + chunk]).astype(int)
        cols = cu[:, 0:1] + du
        rows = cu[:, 1:2] + dv
        x = (cols - camera.cx) / camera.fx
        y = (rows - camera.cy) / camera.fy
        norm = np.sqrt(x * x + y * y + 1.0)
        dc = (x * cc[:, 0:1] + y * cc[:, 1:2] + cc[:, 2:3]) / norm
        hit = dc * dc >= (cc * cc).sum(axis=1, keepdims=True) - radius * radius
        hit &= (cols >= 0) & (cols < camera.width) & (rows >= 0) & (rows < camera.height)
        mask[rows[hit], cols[hit]] = True
    return mask


def area_coverage(mask: np.ndarray, factor: int) -> np.ndarray:
    """Covered fraction of each pixel after ``factor`` x ``factor`` binning, ``(H, W)`` float."""
    h, w = mask.shape[0] // factor, mask.shape[1] // factor
    return mask[: h * factor, : w * factor].reshape(h, factor, w, factor).mean(axis=(1, 3))


def render_coverage(
    camera: Camera, centerline: np.ndarray, config: TubeCaptureConfig
) -> np.ndarray:
    """Tube coverage of one view rendered at ``supersample`` x and area-downsampled, ``(H, W)``."""
    big = supersampled_camera(camera, config.supersample)
    spheres = _resample(np.asarray(centerline, dtype=np.float64), 0.25 * config.radius)
    return area_coverage(render_tube(big, spheres, config.radius), config.supersample)


def render_mask(camera: Camera, centerline: np.ndarray, config: TubeCaptureConfig) -> np.ndarray:
    """Tube mask of one view: pixels more than half covered, ``(H, W)`` bool."""
    return render_coverage(camera, centerline, config) > 0.5


def shade_image(
    target: np.ndarray, occluder: np.ndarray | None, rng: np.random.Generator
) -> np.ndarray:
    """An RGB view: a red target and a blue occluder, anti-aliased, on a noisy grey table."""
    h, w = target.shape
    image = 190.0 + rng.normal(0.0, 4.0, (h, w, 1)) * np.ones(3)
    image = image * (1 - target[..., None]) + target[..., None] * np.array([200.0, 40.0, 40.0])
    if occluder is not None:
        image = image * (1 - occluder[..., None]) + occluder[..., None] * np.array([40.0, 60, 200])
    return np.clip(image, 0, 255).astype(np.uint8)


def trajectory_poses(kind: str, n: int, config: TubeCaptureConfig | None = None) -> np.ndarray:
    """``n`` camera poses of a linear (along x) or circular (about x) trajectory, ``(n, 4, 4)``."""
    config = config or TubeCaptureConfig()
    ref = look_at([0.0, 0.0, config.camera_height], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    if kind == "linear":
        return LinearTrajectory(ref, (1.0, 0.0, 0.0), config.linear_length).poses(n)
    if kind == "circular":
        return CircularTrajectory(ref, np.zeros(3), (1.0, 0.0, 0.0), config.circular_angle).poses(n)
    raise InputError(f"trajectory: expected one of {', '.join(TRAJECTORY_KINDS)}, got {kind!r}")


def tube_capture(
    centerline: np.ndarray,
    poses: np.ndarray,
    config: TubeCaptureConfig | None = None,
    occluder: np.ndarray | None = None,
) -> TubeCapture:
    """Render the target tube (and an occluding tube above it) in every pose.

    Parameters
    ----------
    centerline : (M, 3) float array
        Target centre line, metres, densely sampled (<= 1 mm spacing).
    poses : (n, 4, 4) float array
        Camera-to-world poses.
    config : TubeCaptureConfig, optional
    occluder : (K, 3) float array, optional
        Centre line of a second cable lying above the target (nearer the cameras).
    """
    cfg = config or TubeCaptureConfig()
    base = Camera.from_intrinsics(
        cfg.focal_px, cfg.focal_px, (cfg.width - 1) / 2, (cfg.height - 1) / 2, cfg.width, cfg.height
    )
    cameras = [base.with_pose(T) for T in poses]
    rng = np.random.default_rng(0)
    masks, hidden, images = [], [], []
    for cam in cameras:
        cover = render_coverage(cam, centerline, cfg)
        o = render_coverage(cam, occluder, cfg) if occluder is not None else None
        if o is not None:
            cover = cover * (1.0 - o)
            hidden.append(o > 0.5)
        masks.append(cover > 0.5)
        images.append(shade_image(cover, o, rng))
    return TubeCapture(
        cameras, masks, np.asarray(centerline), hidden if occluder is not None else None, images
    )
