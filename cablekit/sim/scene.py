"""The task-board scene: cables on a board or frame, a camera, a gripper on a visible arm.

Stands in for the robot cell of the MCor paper (Sec. IV, Fig. 1 and 3): a
vertical task board with hoses held by connectors (or a rectangular aluminium
frame with ropes) in front of a printed background, a static RGB-D camera
about a metre away with the real dataset's intrinsics, and a gripper on a
kinematic arm that reaches into the image from below-left.

Frames: the MuJoCo world frame is the robot base frame (z up, the arm's base at
the origin); the board faces -y. ``scene.camera`` is a
:class:`cablekit.camera.Camera` posed in that frame, so
``robot_base_to_camera_transform = scene.camera.camera_T_world``.

Use::

    scene = build_scene(SceneConfig(width=160, height=120), np.random.default_rng(0))
    scene.settle()
    images = scene.render()          # RenderedImages (rgb, depth, cable_ids, geom_ids)
    mask = scene.arm_mask(images)

The gripper is a mocap body; :meth:`TaskBoardScene.grasp` ties a cable vertex
to it with a ``connect`` equality, :meth:`TaskBoardScene.release` unties it.
The state (:meth:`get_state` / :meth:`set_state`) includes the rods' plastic
reference frames, so a recording can be replayed exactly. What the scene contains and
where (config, layout, camera, cable routes, MJCF) is in :mod:`cablekit.sim.scene_layout`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.sim.cables import (
    CABLE_CONAFFINITY,
    FINGER_CONTYPE,
    CableBinding,
    apply_cable_damping,
    bind_cables,
    cable_vertices,
    vertex_body,
)
from cablekit.sim.render import OffscreenRenderer, RenderedImages, RenderSettings
from cablekit.sim.scene_layout import (
    BOARD_NORMAL,
    FOREARM,
    HOME,
    HOME_CANDIDATES,
    SHOULDER,
    STATIC_GROUP,
    UPPER_ARM,
    SceneConfig,
    board_crop,
    camera_and_cables,
    scene_mjcf,
)
from cablekit.sim.textures import background_texture

#: Full MuJoCo state saved per frame (includes mocap, equality activity and plastic state).
STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)


@dataclass
class ArmModel:
    """Ids of the gripper and arm in the model.

    Parameters
    ----------
    hand, finger_left, finger_right, forearm, upper_arm : int
        Mocap ids of the arm's bodies.
    geom_ids : (G,) int array
        Every geom of the arm and gripper (for arm masks).
    equality : int
        Id of the grasp ``connect`` equality.
    """

    hand: int
    finger_left: int
    finger_right: int
    forearm: int
    upper_arm: int
    geom_ids: np.ndarray
    equality: int


@dataclass
class GripperPose:
    """Where the gripper is: TCP position, approach axis, cable axis, finger opening.

    Parameters
    ----------
    position : (3,) float array
        Tool centre point (between the fingertips), metres.
    approach : (3,) float array
        Unit direction the gripper points to (towards the board).
    closing_normal : (3,) float array
        Unit direction along the grasped cable (perpendicular to finger closing).
    opening : float
        Gap between the fingers, metres.
    """

    position: np.ndarray
    approach: np.ndarray = field(default_factory=lambda: -BOARD_NORMAL.copy())
    closing_normal: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    opening: float = 0.07


def _set_texture(model: mujoco.MjModel, name: str, rgb: np.ndarray) -> None:
    """Overwrite a compiled texture with an RGB image (before the render context is made)."""
    tex = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXTURE, name)
    h, w = int(model.tex_height[tex]), int(model.tex_width[tex])
    if rgb.shape != (h, w, 3) or int(model.tex_nchannel[tex]) != 3:
        raise InputError(f"texture {name}: expected a {w}x{h} RGB image, got {rgb.shape}")
    adr = int(model.tex_adr[tex])
    # MuJoCo's 2D textures are stored bottom row first
    model.tex_data[adr : adr + h * w * 3] = rgb[::-1].reshape(-1)


def _arm_model(model: mujoco.MjModel) -> ArmModel:
    def mocap(name: str) -> int:
        return int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)])

    bodies = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)
        for n in ("base", "hand", "finger_left", "finger_right", "forearm", "upper_arm")
    ]
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies))
    return ArmModel(
        mocap("hand"),
        mocap("finger_left"),
        mocap("finger_right"),
        mocap("forearm"),
        mocap("upper_arm"),
        geoms.astype(np.int32),
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, "grasp"),
    )


# --- the scene ----------------------------------------------------------------------------


def gripper_axes(approach: np.ndarray, cable_axis: np.ndarray) -> np.ndarray:
    """Gripper frame as columns ``(across, along, approach)``, (3, 3).

    Parameters
    ----------
    approach : (3,) float array
        Direction the gripper points to (normalised here).
    cable_axis : (3,) float array
        Cable axis at the grasp; ``along`` is it made perpendicular to the
        approach (the finger closing normal), or ``approach x z`` when the two
        are parallel. ``across`` (the finger closing direction) is
        ``along x approach``.

    Returns
    -------
    (3, 3) float array, a rotation matrix (:meth:`TaskBoardScene.set_gripper`
    orients the hand with it).
    """
    a = np.asarray(approach, dtype=np.float64)
    a = a / np.linalg.norm(a)
    along = np.asarray(cable_axis, dtype=np.float64)
    along = along - a * (along @ a)
    if np.linalg.norm(along) < 1e-6:
        along = np.cross(a, [0.0, 0.0, 1.0])
    along /= np.linalg.norm(along)
    return np.column_stack([np.cross(along, a), along, a])


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


def _quat_z_to(direction: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_quatZ2Vec(q, np.asarray(direction, dtype=np.float64))
    return q


def elbow_position(shoulder: np.ndarray, wrist: np.ndarray) -> np.ndarray:
    """Two-link inverse kinematics: the elbow, bent upwards, for links of fixed length."""
    d_vec = wrist - shoulder
    d = float(np.linalg.norm(d_vec))
    unit = d_vec / max(d, 1e-9)
    if d >= UPPER_ARM + FOREARM - 1e-6:
        return shoulder + unit * UPPER_ARM
    a = (UPPER_ARM**2 - FOREARM**2 + d * d) / (2 * d)
    h = np.sqrt(max(UPPER_ARM**2 - a * a, 0.0))
    hint = np.array([0.0, -0.4, 1.0])
    perp = hint - unit * (hint @ unit)
    perp /= max(np.linalg.norm(perp), 1e-9)
    return shoulder + unit * a + perp * h


class TaskBoardScene:
    """A compiled task-board scene, its simulation state and renderer.

    Build with :func:`build_scene`. Attributes: ``config``, ``model``,
    ``data``, ``cables`` (list of :class:`CableBinding`, instance id = index),
    ``camera`` (:class:`Camera` in the robot base frame), ``arm``
    (:class:`ArmModel`), ``gripper`` (the current :class:`GripperPose`),
    ``grasped`` (``(cable, vertex)`` or None). The static scene geometry
    (board, room, mounts) is left out of segmentation: ``geom_ids`` shows
    only the arm and gripper.
    """

    def __init__(
        self,
        config: SceneConfig,
        model: mujoco.MjModel,
        cables: list[CableBinding],
        camera: Camera,
        render_settings: RenderSettings | None = None,
    ) -> None:
        self.config = config
        self.model = model
        self.data = mujoco.MjData(model)
        self.cables = cables
        self.camera = camera
        self.arm = _arm_model(model)
        self.gripper = GripperPose(HOME.copy())
        self.grasped: tuple[int, int] | None = None
        self._render_settings = replace(
            render_settings or RenderSettings(), unsegmented_group=STATIC_GROUP
        )
        self._renderer: OffscreenRenderer | None = None
        self.set_gripper(self.gripper)
        mujoco.mj_forward(model, self.data)

    # --- simulation -------------------------------------------------------------------
    def step(self, count: int = 1) -> None:
        """Advance the physics by ``count`` steps; raises on NaN / instability."""
        mujoco.mj_step(self.model, self.data, nstep=int(count))
        if not np.all(np.isfinite(self.data.qpos)):
            raise InputError("simulation diverged (NaN state); try another seed or timestep")

    def forward(self) -> None:
        """Recompute positions (vertices, geoms) from the state (``mj_step`` leaves them one
        step behind)."""
        mujoco.mj_forward(self.model, self.data)

    def settle(self, seconds: float | None = None) -> None:
        """Let the cables come to rest (``config.settle_time`` by default)."""
        t = self.config.settle_time if seconds is None else seconds
        self.step(max(1, round(t / self.model.opt.timestep)))

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty when none)."""
        names = [n for n in dir(mujoco.mjtWarning) if n.startswith("mjWARN_")]
        counts = {}
        for name in names:
            i = int(getattr(mujoco.mjtWarning, name))
            if i < len(self.data.warning) and self.data.warning[i].number > 0:
                counts[name] = int(self.data.warning[i].number)
        return counts

    def get_state(self) -> np.ndarray:
        """Full simulation state (incl. mocap, equality activity and rod reference frames)."""
        state = np.empty(mujoco.mj_stateSize(self.model, STATE_SPEC))
        mujoco.mj_getState(self.model, self.data, state, STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        """Restore a state from :meth:`get_state` and recompute positions."""
        mujoco.mj_setState(self.model, self.data, np.asarray(state, float), STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)

    # --- gripper ----------------------------------------------------------------------
    def set_gripper(self, pose: GripperPose, arm: bool = True) -> None:
        """Place the hand, fingers and (with ``arm``) the arm links for a gripper pose.

        The arm links do not collide, so between camera frames only the hand
        and fingers need updating (``arm=False``).
        """
        R = gripper_axes(pose.approach, pose.closing_normal)
        across, along, a = R.T.copy()
        q = _quat_from_matrix(R)
        p = np.asarray(pose.position, float)
        d = self.data
        d.mocap_pos[self.arm.hand] = p
        d.mocap_quat[self.arm.hand] = q
        half_gap = 0.5 * pose.opening + 0.009
        d.mocap_pos[self.arm.finger_left] = p + across * half_gap
        d.mocap_pos[self.arm.finger_right] = p - across * half_gap
        d.mocap_quat[self.arm.finger_left] = q
        d.mocap_quat[self.arm.finger_right] = q
        self.gripper = GripperPose(p.copy(), a, along, float(pose.opening))
        if not arm:
            return
        wrist = p - a * 0.12
        elbow = elbow_position(SHOULDER, wrist)
        d.mocap_pos[self.arm.forearm] = elbow
        d.mocap_quat[self.arm.forearm] = _quat_z_to(wrist - elbow)
        d.mocap_pos[self.arm.upper_arm] = SHOULDER
        d.mocap_quat[self.arm.upper_arm] = _quat_z_to(elbow - SHOULDER)

    def home_position(self, margin_px: float = 10.0) -> np.ndarray:
        """A gripper position with the whole arm out of view (first fitting home candidate)."""
        saved = self.gripper
        try:
            for home in HOME_CANDIDATES:
                self.set_gripper(GripperPose(home.copy()))
                if not self.arm_in_view(margin_px):
                    return home.copy()
        finally:
            self.set_gripper(saved)
        raise InputError("scene: no home position keeps the arm out of view")

    def grasp(self, cable: int, vertex: int) -> None:
        """Tie cable vertex ``vertex`` of cable ``cable`` to the gripper's TCP.

        The fingers stop colliding with that cable (until the next grasp) but
        keep pushing its neighbours.
        """
        body = vertex_body(self.cables[cable], vertex)
        for binding in self.cables:
            self.model.flex_conaffinity[binding.flex_id] = CABLE_CONAFFINITY
        # the fingers hold the grasped cable through the equality, not by contact
        flex = self.cables[cable].flex_id
        self.model.flex_conaffinity[flex] = CABLE_CONAFFINITY & ~FINGER_CONTYPE
        eq = self.arm.equality
        self.model.eq_obj2id[eq] = body
        self.model.eq_data[eq, :6] = 0.0
        self.data.eq_active[eq] = 1
        self.grasped = (int(cable), int(vertex))

    def release(self) -> None:
        """Untie the grasped cable."""
        self.data.eq_active[self.arm.equality] = 0
        self.grasped = None

    def vertices(self, cable: int) -> np.ndarray:
        """Current vertices of a cable, ``(N, 3)`` metres."""
        return cable_vertices(self.data, self.cables[cable])

    def all_vertices(self) -> list[np.ndarray]:
        return [cable_vertices(self.data, c) for c in self.cables]

    def tangent(self, cable: int, vertex: int) -> np.ndarray:
        """Unit tangent of a cable at a vertex (central difference)."""
        v = self.vertices(cable)
        i0, i1 = max(vertex - 1, 0), min(vertex + 1, len(v) - 1)
        t = v[i1] - v[i0]
        return t / np.linalg.norm(t)

    # --- rendering --------------------------------------------------------------------
    @property
    def renderer(self) -> OffscreenRenderer:
        """The scene's reused offscreen renderer (created on first use)."""
        if self._renderer is None:
            self._renderer = OffscreenRenderer(
                self.model,
                self.config.width,
                self.config.height,
                self.cables,
                self._render_settings,
            )
        return self._renderer

    def render(self, segmentation: bool = True) -> RenderedImages:
        """Render the current state from the scene camera."""
        return self.renderer.render(self.data, self.camera, segmentation)

    def arm_mask(self, images: RenderedImages) -> np.ndarray:
        """Pixels of the arm and gripper, ``(H, W)`` bool."""
        if images.geom_ids is None:
            raise InputError("arm_mask: render with segmentation=True")
        return np.isin(images.geom_ids, self.arm.geom_ids)

    def arm_points(self) -> np.ndarray:
        """Points sampled on the arm's and gripper's surfaces' bounding capsules, (M, 3)."""
        mujoco.mj_kinematics(self.model, self.data)
        pts = []
        for g in self.arm.geom_ids:
            c = self.data.geom_xpos[g]
            R = self.data.geom_xmat[g].reshape(3, 3)
            size = self.model.geom_size[g]
            r = float(np.max(size))
            for s in np.linspace(-1, 1, 5):
                for axis in range(3):
                    pts.append(c + R[:, axis] * s * r)
        return np.array(pts)

    def arm_in_view(self, margin_px: float = 20.0) -> bool:
        """Whether any sampled arm point projects inside the image (plus a margin)."""
        uv, z = self.camera.project(self.arm_points())
        ok = (z > 0.0) & np.all(np.isfinite(uv), axis=1)
        inside = (
            (uv[:, 0] > -margin_px)
            & (uv[:, 0] < self.camera.width + margin_px)
            & (uv[:, 1] > -margin_px)
            & (uv[:, 1] < self.camera.height + margin_px)
        )
        return bool(np.any(ok & inside))

    def board_crop(self) -> tuple[int, int, int, int]:
        """The board's bounding box in the image ``(x, y, w, h)``, clipped to the image."""
        return board_crop(self.camera)

    def close(self) -> None:
        """Free the renderer's GL resources."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def build_scene(
    config: SceneConfig,
    rng: np.random.Generator,
    render_settings: RenderSettings | None = None,
) -> TaskBoardScene:
    """Build a random task-board scene from a config; deterministic given ``rng``'s state.

    The cables start in their rest shapes; call :meth:`TaskBoardScene.settle`
    before recording.
    """
    camera, cables = camera_and_cables(config, rng)
    model = mujoco.MjModel.from_xml_string(scene_mjcf(config, cables))
    tw, th = config.texture_size
    _set_texture(model, "background", background_texture(config.background, rng, tw, th))
    bindings = bind_cables(model, cables)
    for binding in bindings:
        apply_cable_damping(model, binding)
    return TaskBoardScene(config, model, bindings, camera, render_settings)
