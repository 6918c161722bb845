"""What a task-board scene contains and where: its config, layout, camera, cable routes and MJCF.

The static part of :mod:`cablekit.sim.scene` (the MCor paper's robot cell, Sec. IV):
:class:`SceneConfig`, the board and arm layout in the robot base frame (metres),
the randomised camera (:func:`scene_camera`) and cables (:func:`random_cables`),
and the MJCF document (:func:`scene_mjcf`) that :func:`cablekit.sim.scene.build_scene`
compiles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.multiview.trajectory import look_at
from cablekit.sim.cables import (
    FINGER_CONTYPE,
    HOSE_RADIUS,
    ROPE_RADIUS,
    CableSpec,
    cable_mjcf,
    mjcf_option,
    route_with_slack,
)
from cablekit.sim.textures import BACKGROUNDS, HOSE_COLORS, MOUNTS, ROPE_COLORS

#: Render group of the static scene geometry (board, room, mounts), left out of segmentation.
STATIC_GROUP = 2


class PlacementError(InputError):
    """The cables of a scene could not be placed without overlap (another seed may work)."""


@dataclass(frozen=True)
class SceneConfig:
    """What a task-board scene contains.

    Parameters
    ----------
    width, height : int
        Image size; the real dataset's intrinsics (1280x720, fx 644.86, fy
        643.82, cx 645.55, cy 363.13) are rescaled to it.
    background : str
        One of ``wood``, ``bushes``, ``cables``, ``hoses`` (Table I).
    mount : str
        ``board`` (hoses with connector ends) or ``frame`` (ropes tied to a frame).
    cable_count : int
        2 to 6 cables.
    entangled : bool
        A tightly entangled hard case: more waves, cables pressed together.
    segments : int
        Rod elements per cable.
    camera_distance : float
        Distance from the camera to the board centre, metres (paper: ~1 m).
    zoom : float
        Focal lengths are multiplied by this (principal point kept), e.g. to
        see the cables thicker than the real camera's ~10 px in tiny images.
    hose_young, rope_young : float
        Young's moduli in Pa (bending stiffness of hoses and ropes).
    settle_time : float
        Seconds simulated by :meth:`TaskBoardScene.settle`.
    fps : float
        Camera frame rate (15 in the paper).
    steps_per_frame : int
        Physics steps between two camera frames (timestep = 1 / (fps * steps)).
    texture_size : (int, int)
        Background texture size in pixels.
    """

    width: int = 1280
    height: int = 720
    background: str = "wood"
    mount: str = "board"
    cable_count: int = 3
    entangled: bool = False
    segments: int = 40
    camera_distance: float = 1.0
    zoom: float = 1.0
    hose_young: float = 1.5e7
    rope_young: float = 8e5
    settle_time: float = 2.5
    fps: float = 15.0
    steps_per_frame: int = 16
    texture_size: tuple[int, int] = (1024, 768)

    def __post_init__(self) -> None:
        if self.background not in BACKGROUNDS:
            raise InputError(
                f"background: expected one of {', '.join(BACKGROUNDS)}, got {self.background!r}"
            )
        if self.mount not in MOUNTS:
            raise InputError(f"mount: expected one of {', '.join(MOUNTS)}, got {self.mount!r}")
        if not 1 <= self.cable_count <= 6:
            raise InputError(f"cable_count: expected 1 to 6, got {self.cable_count}")
        if self.width < 16 or self.height < 16:
            raise InputError(f"image size: expected at least 16x16, got {self.width}x{self.height}")
        if self.zoom <= 0 or self.camera_distance <= 0:
            raise InputError("zoom and camera_distance: expected positive values")
        if self.fps <= 0 or self.steps_per_frame < 1:
            raise InputError("fps and steps_per_frame: expected positive values")

    @property
    def timestep(self) -> float:
        return 1.0 / (self.fps * self.steps_per_frame)


# --- layout (robot base frame, metres) ------------------------------------------------------

#: Board centre (front face), half extents in x and z, and the board normal (towards the camera).
BOARD_CENTER = np.array([0.30, 0.85, 0.85])
BOARD_HALF = (0.42, 0.30)
BOARD_NORMAL = np.array([0.0, -1.0, 0.0])
#: Cables lie this far in front of the board (connector length / frame offset).
CABLE_OFFSET = {"board": 0.035, "frame": 0.10}
#: Arm: shoulder position and link lengths.
SHOULDER = np.array([0.0, 0.0, 0.333])
UPPER_ARM, FOREARM = 0.6, 0.6
#: Gripper home positions tried in order until the arm is out of view; approach distance.
HOME_CANDIDATES = np.array(
    [
        [-0.25, -0.25, 0.0],
        [0.1, -0.1, 0.0],
        [-0.3, -0.3, -0.2],
        [-0.5, -0.1, -0.3],
        [0.0, -0.45, -0.1],
        [-0.6, 0.3, -0.2],
    ]
)
HOME = HOME_CANDIDATES[0]


def scene_camera(config: SceneConfig, rng: np.random.Generator) -> Camera:
    """The static camera: real intrinsics rescaled, ~``camera_distance`` from the board.

    It looks at the cables from the right of and above the board centre (the
    arm reaches in from the left, Fig. 1), with a few centimetres / degrees of
    random jitter.
    """
    target = BOARD_CENTER + BOARD_NORMAL * CABLE_OFFSET[config.mount]
    target = target + np.array([rng.uniform(-0.03, 0.03), 0.0, rng.uniform(-0.03, 0.03)])
    direction = np.array([0.5 + rng.uniform(-0.04, 0.04), -0.85, 0.17 + rng.uniform(-0.04, 0.04)])
    direction /= np.linalg.norm(direction)
    position = target + direction * config.camera_distance
    intrinsics = Camera.cmcor_default(config.width, config.height)
    K = intrinsics.K.copy()
    K[0, 0] *= config.zoom
    K[1, 1] *= config.zoom
    return Camera(
        K,
        config.width,
        config.height,
        world_T_camera=look_at(position, target, up=np.array([0.0, 0.0, 1.0])),
    )


def board_crop(camera: Camera) -> tuple[int, int, int, int]:
    """The task board's bounding box in a camera's image ``(x, y, w, h)`` (px), clipped to it.

    The region of interest that the flow sees (the paper cropped its images to
    the task board).
    """
    hx, hz = BOARD_HALF
    c = BOARD_CENTER
    corners = np.array([[c[0] + sx * hx, c[1], c[2] + sz * hz] for sx in (-1, 1) for sz in (-1, 1)])
    uv, _ = camera.project(corners)
    x0, y0 = np.floor(np.clip(uv.min(axis=0), 0, None)).astype(int)
    x1 = int(min(np.ceil(uv[:, 0].max()), camera.width))
    y1 = int(min(np.ceil(uv[:, 1].max()), camera.height))
    return int(x0), int(y0), max(1, x1 - int(x0)), max(1, y1 - int(y0))


# --- cables -----------------------------------------------------------------------------


def _end_points(config: SceneConfig, rng: np.random.Generator, plane_y: float) -> np.ndarray:
    """Start and end of each cable on opposite sides of the board area, ``(n, 2, 3)``."""
    hx, hz = BOARD_HALF
    cx, cz = BOARD_CENTER[0], BOARD_CENTER[2]
    ends = []
    for k in range(config.cable_count):
        horizontal = rng.random() < (0.75 if config.mount == "board" else 0.5)
        if horizontal:
            z0, z1 = rng.uniform(cz - 0.7 * hz, cz + 0.7 * hz, 2)
            a = np.array([cx - 0.85 * hx, plane_y, z0])
            b = np.array([cx + 0.85 * hx, plane_y, z1])
        else:
            x0, x1 = rng.uniform(cx - 0.7 * hx, cx + 0.7 * hx, 2)
            a = np.array([x0, plane_y, cz + 0.85 * hz])
            b = np.array([x1, plane_y, cz - 0.85 * hz])
        if k % 2:
            a, b = b, a
        ends.append((a, b))
    return np.array(ends)


def _cable_route(
    a: np.ndarray, b: np.ndarray, config: SceneConfig, rng: np.random.Generator, depth: tuple
) -> np.ndarray:
    """A slack route from ``a`` to ``b`` whose distance from the board varies linearly."""
    waves = float(rng.choice([1.0, 2.0, 3.0] if config.entangled else [1.0, 2.0]))
    slack = rng.uniform(0.12, 0.3) if config.entangled else rng.uniform(0.08, 0.22)
    normal = BOARD_NORMAL if rng.random() < 0.5 else -BOARD_NORMAL
    route = route_with_slack(a, b, normal, slack=slack, waves=waves)
    s = np.linspace(0.0, 1.0, len(route))
    route[:, 1] -= depth[0] + (depth[1] - depth[0]) * s
    return route


def _min_clearance(vertex_sets: list[np.ndarray], radii: list[float]) -> float:
    """Smallest ``distance - r_i - r_j`` between vertices of different cables, metres."""
    best = np.inf
    for i in range(len(vertex_sets)):
        for j in range(i + 1, len(vertex_sets)):
            d = np.linalg.norm(vertex_sets[i][:, None] - vertex_sets[j][None], axis=2)
            best = min(best, float(d.min()) - radii[i] - radii[j])
    return best


def random_cables(config: SceneConfig, rng: np.random.Generator) -> list[CableSpec]:
    """Random crossing cables for the scene (rejection-sampled to start without overlap).

    Cables lie in depth layers a little closer than their diameters, so where
    they cross they press on each other (moving one drags its neighbours);
    entangled scenes change layer along the cable, weaving over and under.
    """
    hose = config.mount == "board"
    radius = HOSE_RADIUS if hose else ROPE_RADIUS
    plane_y = BOARD_CENTER[1] - CABLE_OFFSET[config.mount]
    spacing = 2 * radius - (0.004 if config.entangled else 0.002)
    colors = HOSE_COLORS if hose else ROPE_COLORS
    for _attempt in range(60):
        ends = _end_points(config, rng, plane_y)
        layers = rng.permutation(config.cable_count).astype(float) * spacing
        specs = []
        for k in range(config.cable_count):
            if config.entangled:
                depth = (layers[k], float(rng.permutation(layers)[0]))
            else:
                depth = (layers[k], layers[k])
            color = colors[int(rng.integers(len(colors)))]
            stripe = None
            if rng.random() < 0.3:
                stripe = tuple(float(c) for c in np.clip(np.asarray(color) * 0.4 + 0.5, 0, 1))
            specs.append(
                CableSpec(
                    name=f"cable{k}",
                    route=_cable_route(ends[k, 0], ends[k, 1], config, rng, depth),
                    radius=radius,
                    rgba=(*(float(c) for c in color), 1.0),
                    stripe_rgba=None if stripe is None else (*stripe, 1.0),
                    young=(config.hose_young if hose else config.rope_young)
                    * rng.uniform(0.7, 1.4),
                    mass=0.2 if hose else 0.12,
                    segments=config.segments,
                    pin_start=2 if hose else 1,
                    pin_end=2 if hose else 1,
                    damping=0.004 if hose else 0.002,
                )
            )
        clearance = _min_clearance([s.rest_vertices() for s in specs], [s.radius for s in specs])
        if clearance > -0.0045:
            return specs
    raise PlacementError("scene: could not place the cables without overlap; try another seed")


def camera_and_cables(
    config: SceneConfig, rng: np.random.Generator
) -> tuple[Camera, list[CableSpec]]:
    """A scene's first random draws, in their order: the camera jitter
    (:func:`scene_camera`), then the cable layout (:func:`random_cables`)."""
    return scene_camera(config, rng), random_cables(config, rng)


def cables_placeable(config: SceneConfig, seed: int) -> bool:
    """Whether ``build_scene(config, default_rng(seed))`` finds its cables a layout without
    overlap: the same draws (:func:`camera_and_cables`), no MuJoCo model."""
    try:
        camera_and_cables(config, np.random.default_rng(seed))
    except PlacementError:
        return False
    return True


# --- MJCF -------------------------------------------------------------------------------


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in np.ravel(v))


def _board_mjcf(config: SceneConfig, cables: list[CableSpec]) -> str:
    """Board (with the background texture), mounts, room (floor, wall, table)."""
    hx, hz = BOARD_HALF
    c = BOARD_CENTER
    parts = [
        f'<geom name="board" type="box" size="{hx + 0.08:.4f} 0.008 {hz + 0.08:.4f}" '
        f'pos="{c[0]:.4f} {c[1] + 0.008:.4f} {c[2]:.4f}" material="background"/>',
        '<geom name="floor" type="plane" size="4 4 0.1" pos="0 0 -0.75" material="floor"/>',
        '<geom name="wall" type="box" size="3 0.02 2" pos="0 1.6 0.5" rgba="0.78 0.78 0.74 1"/>',
        '<geom name="side_wall" type="box" size="0.02 3 2" pos="-1.2 0 0.5" '
        'rgba="0.7 0.71 0.68 1"/>',
        '<geom name="table" type="box" size="0.9 0.6 0.02" pos="0.3 0.3 -0.02" '
        'rgba="0.35 0.36 0.38 1"/>',
        f'<geom name="stand" type="box" size="0.05 0.05 {(c[2] - hz) / 2:.4f}" '
        f'pos="{c[0]:.3f} {c[1] + 0.06:.3f} {(c[2] - hz) / 2 - 0.08:.4f}" rgba="0.3 0.3 0.3 1"/>',
    ]
    if config.mount == "frame":
        y = c[1] - CABLE_OFFSET["frame"] + 0.02
        bar = 'rgba="0.72 0.74 0.76 1" contype="0" conaffinity="0"'
        for name, pos, size in (
            ("frame_top", (c[0], y, c[2] + 0.85 * hz + 0.015), (0.85 * hx + 0.03, 0.015, 0.015)),
            ("frame_bottom", (c[0], y, c[2] - 0.85 * hz - 0.015), (0.85 * hx + 0.03, 0.015, 0.015)),
            ("frame_left", (c[0] - 0.85 * hx - 0.015, y, c[2]), (0.015, 0.015, 0.85 * hz)),
            ("frame_right", (c[0] + 0.85 * hx + 0.015, y, c[2]), (0.015, 0.015, 0.85 * hz)),
        ):
            parts.append(
                f'<geom name="{name}" type="box" size="{_fmt(size)}" pos="{_fmt(pos)}" {bar}/>'
            )
    for spec in cables:
        verts = spec.rest_vertices()
        for end, (p, q) in enumerate(((verts[0], verts[1]), (verts[-1], verts[-2]))):
            axis = (p - q) / np.linalg.norm(p - q)
            if config.mount == "board":
                parts.append(
                    f'<geom name="{spec.name}_connector{end}" type="cylinder" '
                    f'size="{spec.radius * 1.45:.4f} 0.018" pos="{_fmt(p + axis * 0.012)}" '
                    f'zaxis="{_fmt(axis)}" rgba="0.2 0.2 0.22 1" contype="0" conaffinity="0"/>'
                )
                parts.append(
                    f'<geom name="{spec.name}_post{end}" type="cylinder" size="0.006 '
                    f'{(c[1] - p[1]) / 2:.4f}" pos="{p[0]:.5f} {(c[1] + p[1]) / 2:.5f} '
                    f'{p[2]:.5f}" zaxis="0 1 0" rgba="0.6 0.6 0.6 1" contype="0" conaffinity="0"/>'
                )
            else:
                parts.append(
                    f'<geom name="{spec.name}_knot{end}" type="sphere" '
                    f'size="{spec.radius * 1.6:.4f}" pos="{_fmt(p)}" '
                    f'rgba="{_fmt(spec.rgba)}" contype="0" conaffinity="0"/>'
                )
    return "".join(parts)


def _arm_mjcf() -> str:
    """Mocap bodies of the hand, fingers and arm links, and the robot's base."""
    white = 'rgba="0.92 0.92 0.92 1"'
    dark = 'rgba="0.22 0.22 0.24 1"'
    nc = 'contype="0" conaffinity="0"'
    finger = (
        f'<geom type="box" size="0.009 0.011 0.026" pos="0 0 -0.014" {dark} '
        f'contype="{FINGER_CONTYPE}" conaffinity="0" friction="0.8 0.005 0.0001"/>'
    )
    return (
        '<body name="base"><geom name="base_link" type="cylinder" size="0.09 0.17" '
        f'pos="0 0 0.166" {white} {nc}/></body>'
        '<body name="hand" mocap="true" pos="0.05 0.1 0.05">'
        f'<geom name="hand_box" type="box" size="0.055 0.022 0.03" pos="0 0 -0.072" {white} {nc}/>'
        f'<geom name="hand_flange" type="cylinder" size="0.04 0.012" pos="0 0 -0.11" {dark} {nc}/>'
        "</body>"
        f'<body name="finger_left" mocap="true" pos="0.05 0.1 0.05">{finger}</body>'
        f'<body name="finger_right" mocap="true" pos="0.05 0.1 0.05">{finger}</body>'
        '<body name="forearm" mocap="true" pos="0.05 0.1 0.05">'
        f'<geom name="forearm_link" type="capsule" fromto="0 0 0 0 0 {FOREARM:.3f}" size="0.042" '
        f"{white} {nc}/>"
        f'<geom name="elbow_joint" type="cylinder" size="0.055 0.05" pos="0 0 0" zaxis="1 0 0" '
        f"{dark} {nc}/>"
        "</body>"
        '<body name="upper_arm" mocap="true" pos="0.05 0.1 0.05">'
        f'<geom name="upper_arm_link" type="capsule" fromto="0 0 0 0 0 {UPPER_ARM:.3f}" '
        f'size="0.05" {white} {nc}/>'
        f'<geom name="shoulder_joint" type="sphere" size="0.065" pos="0 0 0" {dark} {nc}/>'
        "</body>"
    )


def scene_mjcf(config: SceneConfig, cables: list[CableSpec]) -> str:
    """The whole MJCF document of a scene (the background texture is filled in later)."""
    tw, th = config.texture_size
    grasp_body = f"{cables[0].name}_{cables[0].segments // 2}"
    return f"""<mujoco model="cablekit_task_board">
  {mjcf_option(config.timestep)}
  <visual><headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
    <quality shadowsize="2048" offsamples="0"/><map znear="0.01" zfar="20"/></visual>
  <default><default class="static"><geom group="{STATIC_GROUP}"/></default></default>
  <asset>
    <texture name="background" type="2d" builtin="flat" width="{tw}" height="{th}" rgb1="1 1 1"/>
    <material name="background" texture="background" texrepeat="1 1" specular="0.05"/>
    <texture name="floor" type="2d" builtin="checker" width="256" height="256"
      rgb1="0.42 0.40 0.38" rgb2="0.38 0.36 0.35"/>
    <material name="floor" texture="floor" texrepeat="6 6"/>
  </asset>
  <worldbody>
    <light name="key" pos="{BOARD_CENTER[0] - 0.6:.3f} -0.8 1.8" dir="0.35 0.6 -0.7"
      diffuse="0.55 0.55 0.55" specular="0.15 0.15 0.15" castshadow="true"/>
    <light name="fill" pos="{BOARD_CENTER[0] + 0.8:.3f} -0.5 1.2" dir="-0.4 0.5 -0.5"
      diffuse="0.2 0.2 0.2" specular="0 0 0" castshadow="false"/>
    <body name="static_scene" childclass="static">{_board_mjcf(config, cables)}</body>
    {_arm_mjcf()}
    {"".join(cable_mjcf(s) for s in cables)}
  </worldbody>
  <equality>
    <connect name="grasp" body1="hand" body2="{grasp_body}" anchor="0 0 0" active="false"
      solref="0.004 1" solimp="0.95 0.99 0.001"/>
  </equality>
</mujoco>"""
