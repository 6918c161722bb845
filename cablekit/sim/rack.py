"""A cable held between two racks, seen by a wrist camera (Sec. IV of the multi-view paper).

The paper's set-up: a robot next to two racks (as in electrical cabinets) that
hold a cable above a table; a 640x480 camera on the end effector takes views
along a linear trajectory (10 cm along robot y, fixed orientation) or a
circular one (about 90 degrees around an axis approximating the cable, which
runs along robot x).

Here the cable is a bending-stiff rod (:mod:`cablekit.sim.cables`) clamped in
the two racks, settled under gravity so it sags; views are rendered with
:mod:`cablekit.sim.render`. Ground truth per view: the cable mask (from the
segmentation pass); for the scene: the 3D centre line (the rod's vertices, the
axis of the capsules that are drawn).

World frame: the robot base, z up; the table top is z = 0, the cable runs along x.

Use::

    scene = build_rack_scene(RackSceneConfig(), np.random.default_rng(0))
    views = scene.capture(scene.linear_trajectory().poses(15))
    truth = scene.centerline()
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from cablekit.camera import Camera, principal_axis
from cablekit.errors import InputError
from cablekit.multiview.trajectory import CircularTrajectory, LinearTrajectory, look_at
from cablekit.sim.cables import (
    MJCF_OPTION,
    CableSpec,
    bind_cable,
    cable_mjcf,
    cable_vertices,
    route_with_slack,
)
from cablekit.sim.render import OffscreenRenderer, RenderSettings

TRAJECTORIES = ("linear", "circular")


@dataclass(frozen=True)
class RackSceneConfig:
    """What the rack scene contains and how the wrist camera sees it.

    Attributes
    ----------
    width, height : int
        Image size (paper: 640x480).
    focal_length : float
        Focal length in pixels (a ~55 degree horizontal field of view at 640 px).
    rack_spacing : float
        Distance between the clamps of the two racks, metres.
    cable_height : float
        Height of the clamps above the table, metres.
    slack : float
        Relative extra cable length between the clamps (makes it sag).
    cable_radius : float
        Metres (the paper's cables: 2 to 4 mm diameter; 6 mm here).
    cable_rgba : (4,) floats
        Cable colour.
    young : float
        Young's modulus of the cable, Pa.
    segments : int
        Rod elements of the cable.
    camera_distance : float
        Distance from the camera to the cable axis, metres.
    trajectory_length : float
        Linear trajectory length, metres (paper: 0.10).
    arc_angle_deg : float
        Circular trajectory sweep, degrees (paper: about 90).
    held_out_angle_deg : float
        Angle about the cable axis of the held-out side view (Fig. 5).
    settle_seconds : float
        Simulated time for the cable to come to rest.
    lateral_offset : float
        Largest sideways bow of the cable's middle (metres); the bow is drawn
        between half and all of it, to either side.
    """

    width: int = 640
    height: int = 480
    focal_length: float = 610.0
    rack_spacing: float = 0.24
    cable_height: float = 0.20
    slack: float = 0.04
    cable_radius: float = 0.003
    cable_rgba: tuple[float, float, float, float] = (0.75, 0.12, 0.1, 1.0)
    young: float = 3e7
    segments: int = 60
    camera_distance: float = 0.30
    trajectory_length: float = 0.10
    arc_angle_deg: float = 90.0
    held_out_angle_deg: float = 70.0
    settle_seconds: float = 2.0
    lateral_offset: float = 0.03
    render: RenderSettings = field(default_factory=RenderSettings)

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.focal_length <= 0:
            raise InputError(
                f"rack scene: expected positive image size and focal length, got "
                f"{self.width}x{self.height}, f = {self.focal_length}"
            )
        if self.rack_spacing <= 0 or self.camera_distance <= 0 or self.slack < 0:
            raise InputError("rack scene: rack_spacing and camera_distance > 0, slack >= 0")


@dataclass
class RackView:
    """One rendered view with its ground truth.

    Attributes
    ----------
    camera : Camera
        Intrinsics and pose of the view.
    rgb : (H, W, 3) uint8 array
    mask : (H, W) bool array
        Ground-truth cable mask.
    depth : (H, W) float32 array, metres (0 = nothing).
    """

    camera: Camera
    rgb: np.ndarray
    mask: np.ndarray
    depth: np.ndarray


def rack_mjcf(config: RackSceneConfig, cable: CableSpec) -> str:
    """MJCF of the table, the two racks with their clamps, and the cable."""
    half = 0.5 * config.rack_spacing
    h = config.cable_height
    racks = []
    for name, x, sign in (("rack_left", -half, -1.0), ("rack_right", half, 1.0)):
        post_x = x + sign * 0.03
        racks.append(
            f'<geom name="{name}_post" type="box" size="0.012 0.04 {h / 2 + 0.03:.4f}" '
            f'pos="{post_x:.4f} 0 {h / 2 + 0.03:.4f}" rgba="0.55 0.57 0.6 1"/>'
            f'<geom name="{name}_clamp" type="box" size="0.02 0.014 0.012" '
            f'pos="{x + sign * 0.012:.4f} 0 {h:.4f}" rgba="0.2 0.2 0.22 1"/>'
        )
    return f"""<mujoco model="cablekit_racks">
  {MJCF_OPTION}
  <visual><headlight ambient="0.4 0.4 0.4" diffuse="0.5 0.5 0.5" specular="0.05 0.05 0.05"/>
    <map znear="0.01" zfar="10"/></visual>
  <asset>
    <texture name="table" type="2d" builtin="checker" width="256" height="256"
      rgb1="0.82 0.82 0.8" rgb2="0.76 0.76 0.74"/>
    <material name="table" texture="table" texrepeat="16 16"/>
    <texture type="skybox" builtin="gradient" rgb1="0.85 0.87 0.9" rgb2="0.55 0.58 0.62"
      width="256" height="256"/>
  </asset>
  <worldbody>
    <light pos="0.3 -0.4 1.2" dir="-0.2 0.3 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <geom name="table" type="plane" size="2 2 0.01" material="table"/>
    {"".join(racks)}
    {cable_mjcf(cable)}
  </worldbody>
</mujoco>"""


class RackScene:
    """The settled rack scene: camera poses, rendering, ground truth.

    Build it with :func:`build_rack_scene`.
    """

    def __init__(self, config: RackSceneConfig, cable: CableSpec) -> None:
        self.config = config
        self.cable_spec = cable
        self.model = mujoco.MjModel.from_xml_string(rack_mjcf(config, cable))
        self.data = mujoco.MjData(self.model)
        self.cable = bind_cable(self.model, cable)
        mujoco.mj_forward(self.model, self.data)
        self._renderer: OffscreenRenderer | None = None

    # --- physics and ground truth ----------------------------------------------------------
    def settle(self, seconds: float | None = None) -> None:
        """Let the cable sag and come to rest."""
        t = self.config.settle_seconds if seconds is None else float(seconds)
        mujoco.mj_step(self.model, self.data, nstep=max(1, round(t / self.model.opt.timestep)))

    def centerline(self) -> np.ndarray:
        """Ground-truth 3D centre line of the cable, ``(segments + 1, 3)`` metres."""
        return cable_vertices(self.data, self.cable)

    def cable_axis(self) -> tuple[np.ndarray, np.ndarray]:
        """A point and a unit direction of the line approximating the cable (its principal axis)."""
        pts = self.centerline()
        centre = pts.mean(axis=0)
        direction = principal_axis(pts)  # largest component positive; then x >= 0
        return centre, direction * np.sign(direction[0] or 1.0)

    # --- cameras ---------------------------------------------------------------------------
    def intrinsics(self) -> Camera:
        """The wrist camera at the world origin."""
        c = self.config
        return Camera.from_intrinsics(
            c.focal_length, c.focal_length, (c.width - 1) / 2, (c.height - 1) / 2, c.width, c.height
        )

    def reference_pose(self) -> np.ndarray:
        """Camera straight above the cable's middle, looking down, image x along the cable."""
        centre, _ = self.cable_axis()
        eye = centre + np.array([0.0, 0.0, self.config.camera_distance])
        return look_at(eye, centre, up=[0.0, 1.0, 0.0])

    def linear_trajectory(self) -> LinearTrajectory:
        """10 cm along robot y with a fixed orientation (Sec. IV-C)."""
        return LinearTrajectory(
            self.reference_pose(), (0.0, 1.0, 0.0), self.config.trajectory_length
        )

    def circular_trajectory(self) -> CircularTrajectory:
        """About 90 degrees around the cable's axis (Sec. IV-C)."""
        centre, direction = self.cable_axis()
        return CircularTrajectory(
            self.reference_pose(), centre, direction, np.deg2rad(self.config.arc_angle_deg)
        )

    def trajectory(self, name: str) -> LinearTrajectory | CircularTrajectory:
        """``"linear"`` or ``"circular"``."""
        if name == "linear":
            return self.linear_trajectory()
        if name == "circular":
            return self.circular_trajectory()
        raise InputError(f"trajectory: expected one of {', '.join(TRAJECTORIES)}, got {name!r}")

    def held_out_pose(self) -> np.ndarray:
        """A view from the side of the cable, outside both trajectories (Fig. 5)."""
        from cablekit.multiview.trajectory import rotation_about_axis

        centre, direction = self.cable_axis()
        angle = np.deg2rad(self.config.held_out_angle_deg)
        return rotation_about_axis(centre, direction, angle) @ self.reference_pose()

    # --- rendering ---------------------------------------------------------------------------
    def renderer(self) -> OffscreenRenderer:
        """The offscreen renderer (made on first use)."""
        if self._renderer is None:
            c = self.config
            self._renderer = OffscreenRenderer(
                self.model, c.width, c.height, [self.cable], c.render
            )
        return self._renderer

    def render(self, pose: np.ndarray) -> RackView:
        """Render the view from a camera-to-world pose."""
        camera = self.intrinsics().with_pose(pose)
        images = self.renderer().render(self.data, camera)
        return RackView(camera, images.rgb, images.cable_ids == self.cable.index, images.depth)

    def capture(self, poses: np.ndarray) -> list[RackView]:
        """Render every pose, ``(n, 4, 4)``."""
        return [self.render(T) for T in np.asarray(poses)]

    def close(self) -> None:
        """Free the renderer."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> RackScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def perturb_pose(
    pose: np.ndarray, rng: np.random.Generator, translation_sigma: float, rotation_sigma: float
) -> np.ndarray:
    """A pose with hand-eye / robot calibration error, (4, 4).

    Parameters
    ----------
    pose : (4, 4) float array
        True camera-to-world pose.
    rng : numpy.random.Generator
    translation_sigma : float
        Standard deviation of the position error per axis, metres.
    rotation_sigma : float
        Standard deviation of the rotation error per axis (a rotation vector), radians.
    """
    from scipy.spatial.transform import Rotation

    out = np.array(pose, dtype=np.float64)
    out[:3, 3] += rng.normal(0.0, translation_sigma, 3)
    out[:3, :3] = Rotation.from_rotvec(rng.normal(0.0, rotation_sigma, 3)).as_matrix() @ out[:3, :3]
    return out


def build_rack_scene(
    config: RackSceneConfig | None = None, rng: np.random.Generator | None = None
) -> RackScene:
    """A settled rack scene; ``rng`` shifts the cable's middle sideways (reproducible).

    Parameters
    ----------
    config : RackSceneConfig, optional
    rng : numpy.random.Generator, optional
        Default ``numpy.random.default_rng(0)``.
    """
    cfg = config or RackSceneConfig()
    rng = rng if rng is not None else np.random.default_rng(0)
    half = 0.5 * cfg.rack_spacing
    start = np.array([-half, 0.0, cfg.cable_height])
    end = np.array([half, 0.0, cfg.cable_height])
    # sag downwards (the bulge lies in the x-z plane), then a random sideways bow
    route = route_with_slack(start, end, [0.0, 1.0, 0.0], slack=cfg.slack)
    s = np.linspace(0.0, 1.0, len(route))
    bow = rng.uniform(0.5, 1.0) * cfg.lateral_offset * rng.choice([-1.0, 1.0])
    route[:, 1] += bow * np.sin(np.pi * s)
    mass = 1000.0 * np.pi * cfg.cable_radius**2 * cfg.rack_spacing * (1 + cfg.slack) * 1.2
    spec = CableSpec(
        "rack_cable",
        route,
        radius=cfg.cable_radius,
        rgba=cfg.cable_rgba,
        young=cfg.young,
        segments=cfg.segments,
        mass=mass,
        pin_start=2,
        pin_end=2,
    )
    scene = RackScene(cfg, spec)
    scene.settle()
    return scene
