"""Offscreen RGB, metric depth and instance segmentation of a MuJoCo scene.

One :class:`OffscreenRenderer` per model and image size is created once and
reused for every frame (EGL, OSMesa as fallback). It renders from any
:class:`cablekit.camera.Camera`: arbitrary ``fx != fy``, off-centre principal
point and pose, with our convention (+z forward, x right, y down); no camera
needs to exist in the model. A projected point ``Camera.project(p)`` lands on
the pixel ``[round(v), round(u)]`` that shows ``p``.

Cables registered with the renderer (:class:`cablekit.sim.cables.CableBinding`)
are drawn as capsules (the native flex drawing has pinholes); their pixels get
the cable's instance id (the binding's ``index``) in ``cable_ids``.
``geom_ids`` gives the MuJoCo geom id per pixel (-1 elsewhere), e.g. to build
arm masks with ``np.isin(images.geom_ids, arm_geom_ids)``.

Shadows and multi-sampling are off by default (5-10x faster).

Example
-------
>>> renderer = OffscreenRenderer(model, 160, 120, cables)           # doctest: +SKIP
>>> images = renderer.render(data, Camera.cmcor_default(160, 120).with_pose(T))  # doctest: +SKIP
>>> images.rgb.shape, images.depth.dtype, images.cable_ids.dtype     # doctest: +SKIP
((120, 160, 3), dtype('float32'), dtype('int32'))
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError, MissingDependencyError
from cablekit.sim.cables import HIDDEN_FLEX_GROUP, CableBinding, add_cable_capsules


@dataclass(frozen=True)
class RenderSettings:
    """Rendering options.

    Parameters
    ----------
    shadows : bool
        Shadow mapping (slow; off by default).
    shadow_size : int or None
        Side of the shadow map in pixels (None: the model's ``shadowsize``);
        on software GL the shadow pass costs about this squared.
    multisample : bool
        4x multi-sample anti-aliasing (off by default).
    znear, zfar : float
        Clipping distances in metres; depth beyond ``zfar`` reads as 0 (missing).
    max_geom : int
        Capacity of the render scene (model geoms + cable capsules).
    unsegmented_group : int or None
        Geoms of this group are drawn in RGB and depth but left out of the
        segmentation pass (they read -1 in ``geom_ids``); putting large static
        geometry there makes the second pass much cheaper on software GL.
    """

    shadows: bool = False
    shadow_size: int | None = None
    multisample: bool = False
    znear: float = 0.02
    zfar: float = 8.0
    max_geom: int = 4000
    unsegmented_group: int | None = None


@dataclass
class RenderedImages:
    """One rendered view.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array, RGB.
    depth : (H, W) float32 array
        z-depth along the optical axis in metres; 0 where nothing was hit.
    cable_ids : (H, W) int32 array or None
        Cable instance id (binding ``index``) per pixel, -1 elsewhere.
    geom_ids : (H, W) int32 array or None
        MuJoCo geom id per pixel, -1 elsewhere (cables, background).
    """

    rgb: np.ndarray
    depth: np.ndarray
    cable_ids: np.ndarray | None = None
    geom_ids: np.ndarray | None = None


def create_gl_context(width: int, height: int):
    """An offscreen OpenGL context: EGL, or OSMesa when EGL is unavailable."""
    errors = []
    for backend in ("egl", "osmesa"):
        try:
            module = __import__(f"mujoco.{backend}", fromlist=["GLContext"])
            context = module.GLContext(width, height)
            context.make_current()
            return context
        except Exception as exc:  # any failure of a GL backend: try the next one
            errors.append(f"{backend}: {exc}")
    raise MissingDependencyError(
        "offscreen rendering needs EGL or OSMesa (libEGL / libOSMesa): " + "; ".join(errors)
    )


def gl_frustum(camera: Camera, near: float) -> tuple[float, float, float, float]:
    """OpenGL frustum ``(center, half_width, bottom, top)`` on the near plane for ``K``.

    Pixel centres are integer ``(u, v)`` in our convention and half-integer in
    OpenGL window coordinates (y up), so that ``u = fx x / z + cx`` maps to the
    window column ``u + 0.5``: left = ``-(cx + 0.5) n / fx``, right =
    ``(W - cx - 0.5) n / fx``, bottom = ``-(H - cy - 0.5) n / fy``, top =
    ``(cy + 0.5) n / fy``.
    """
    fx, fy, cx, cy = camera.fx, camera.fy, camera.cx, camera.cy
    left = -(cx + 0.5) * near / fx
    right = (camera.width - cx - 0.5) * near / fx
    bottom = -(camera.height - cy - 0.5) * near / fy
    top = (cy + 0.5) * near / fy
    return 0.5 * (left + right), 0.5 * (right - left), bottom, top


def depth_from_buffer(buffer: np.ndarray, near: float, far: float) -> np.ndarray:
    """Metric z-depth from MuJoCo's reversed-Z depth buffer (``mjDEPTH_ZEROFAR``).

    ``z = n f / (n + b (f - n))`` for buffer value ``b`` in [0, 1] (1 = near,
    0 = far); far-plane pixels become 0 (missing).
    """
    b = np.asarray(buffer, dtype=np.float32)
    z = np.float32(near * far) / (np.float32(near) + b * np.float32(far - near))
    z[b <= 1e-7] = 0.0
    return z


def render_id_colours(
    scene: mujoco.MjvScene, rect: mujoco.MjrRect, context: mujoco.MjrContext, width: int, height: int
) -> np.ndarray:
    """One segmentation pass of ``scene``: the id colours (``segid + 1`` in 24 bits, RGB low
    byte first), ``(height, width, 3)`` uint8, top row first. The scene's flags are restored."""
    flags = scene.flags
    flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
    flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
    ids = np.empty((height, width, 3), dtype=np.uint8)
    try:
        mujoco.mjr_render(rect, scene, context)
        mujoco.mjr_readPixels(ids, None, rect, context)
    finally:
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
    return ids[::-1]


def set_gl_camera(scene: mujoco.MjvScene, camera: Camera, near: float, far: float) -> None:
    """Point the scene's GL cameras along ``camera`` with its exact pinhole frustum.

    Parameters
    ----------
    scene : mujoco.MjvScene
    camera : Camera
        Intrinsics (through :func:`gl_frustum`) and ``world_T_camera``.
    near, far : float
        Clipping distances, metres.
    """
    pose = camera.world_T_camera
    center, half_width, bottom, top = gl_frustum(camera, near)
    for gl_camera in scene.camera:
        gl_camera.pos[:] = pose[:3, 3]
        gl_camera.forward[:] = pose[:3, 2]
        gl_camera.up[:] = -pose[:3, 1]
        gl_camera.frustum_center = center
        gl_camera.frustum_width = half_width
        gl_camera.frustum_bottom = bottom
        gl_camera.frustum_top = top
        gl_camera.frustum_near = near
        gl_camera.frustum_far = far
        gl_camera.orthographic = 0


class GLResources:
    """An owner of an off-screen GL context (``_gl``) and its MuJoCo render context (``_context``).

    Both are freed by :meth:`close`, at the end of a ``with`` block, or on garbage collection.
    """

    _gl = None
    _context = None

    def close(self) -> None:
        """Free the GL resources."""
        if self._context is not None:
            self._gl.make_current()
            self._context.free()
            self._context = None
        if self._gl is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # interpreter shutdown: GL may already be gone
            pass


class OffscreenRenderer(GLResources):
    """A reusable offscreen renderer for one model and image size.

    Parameters
    ----------
    model : mujoco.MjModel
        Its offscreen buffer size and sample count are raised/set as needed
        before the GL context is made.
    width, height : int
        Image size in pixels; every camera passed to :meth:`render` must match.
    cables : sequence of CableBinding
        Cables to draw as capsules and label in ``cable_ids``.
    settings : RenderSettings
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int,
        height: int,
        cables: Sequence[CableBinding] = (),
        settings: RenderSettings | None = None,
    ) -> None:
        if width <= 0 or height <= 0:
            raise InputError(f"renderer size: expected positive, got {width}x{height}")
        self.settings = settings or RenderSettings()
        self.model = model
        self.width, self.height = int(width), int(height)
        self.cables = list(cables)
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), self.width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), self.height)
        model.vis.quality.offsamples = 4 if self.settings.multisample else 0
        if self.settings.shadow_size is not None:
            model.vis.quality.shadowsize = int(self.settings.shadow_size)
        self._gl = create_gl_context(self.width, self.height)
        self._context = mujoco.MjrContext(model, int(mujoco.mjtFontScale.mjFONTSCALE_100))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN), self._context)
        self._context.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=self.settings.max_geom)
        self._option = mujoco.MjvOption()
        self._option.flexgroup[HIDDEN_FLEX_GROUP] = 0
        self._segment_option = mujoco.MjvOption()
        self._segment_option.flexgroup[HIDDEN_FLEX_GROUP] = 0
        group = self.settings.unsegmented_group
        if group is not None:
            self._segment_option.geomgroup[group] = 0
        self._mjv_camera = mujoco.MjvCamera()
        mujoco.mjv_defaultFreeCamera(model, self._mjv_camera)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._flex_to_cable = {c.flex_id: c.index for c in self.cables}

    # --- rendering ------------------------------------------------------------------------
    def render(
        self, data: mujoco.MjData, camera: Camera, segmentation: bool = True
    ) -> RenderedImages:
        """Render RGB and depth (and the segmentation) of ``data`` seen by ``camera``.

        Parameters
        ----------
        data : mujoco.MjData
            State to draw (``mj_forward`` or ``mj_step`` must have run).
        camera : Camera
            Intrinsics (distortion is ignored) and pose; size must match the renderer.
        segmentation : bool
            Also render ``cable_ids`` and ``geom_ids`` (a second pass).
        """
        if self._context is None:
            raise InputError("renderer: render called after close")
        if camera.width != self.width or camera.height != self.height:
            raise InputError(
                f"camera size: expected {self.width}x{self.height}, "
                f"got {camera.width}x{camera.height}"
            )
        self._gl.make_current()
        self._update_scene(data, camera)
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(self.settings.shadows)
        for unused in ("mjRND_SKYBOX", "mjRND_HAZE", "mjRND_REFLECTION"):
            flags[getattr(mujoco.mjtRndFlag, unused)] = 0
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        depth = np.empty((self.height, self.width), dtype=np.float32)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(rgb, depth, self._rect, self._context)
        out = RenderedImages(
            np.ascontiguousarray(rgb[::-1]),
            depth_from_buffer(depth[::-1], self.settings.znear, self.settings.zfar),
        )
        if segmentation:
            if self.settings.unsegmented_group is not None:
                self._update_scene(data, camera, self._segment_option)
            out.cable_ids, out.geom_ids = self._render_segmentation()
        return out

    def _update_scene(
        self, data: mujoco.MjData, camera: Camera, option: mujoco.MjvOption | None = None
    ) -> None:
        """``mjv_updateScene`` + cable capsules + our camera in both GL eye cameras."""
        mujoco.mjv_updateScene(
            self.model,
            data,
            self._option if option is None else option,
            None,
            self._mjv_camera,
            int(mujoco.mjtCatBit.mjCAT_ALL),
            self._scene,
        )
        add_cable_capsules(self._scene, data, self.cables)
        set_gl_camera(self._scene, camera, self.settings.znear, self.settings.zfar)

    def _render_segmentation(self) -> tuple[np.ndarray, np.ndarray]:
        """Second pass with id colours; returns ``(cable_ids, geom_ids)`` int32 images."""
        ids = render_id_colours(self._scene, self._rect, self._context, self.width, self.height)
        cable_lut, geom_lut = self._segid_tables()
        segid = ids[..., 0].astype(np.int32)
        if len(cable_lut) > 255:
            segid |= ids[..., 1].astype(np.int32) << 8
        if len(cable_lut) > 65535:
            segid |= ids[..., 2].astype(np.int32) << 16
        segid = np.clip(segid, 0, len(cable_lut) - 1)
        return cable_lut[segid], geom_lut[segid]

    def _segid_tables(self) -> tuple[np.ndarray, np.ndarray]:
        """Lookup tables ``segid + 1 -> cable id`` and ``-> geom id`` (index 0 = background)."""
        n = self._scene.ngeom
        cable_lut = np.full(n + 2, -1, dtype=np.int32)
        geom_lut = np.full(n + 2, -1, dtype=np.int32)
        geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
        flex_type = int(mujoco.mjtObj.mjOBJ_FLEX)
        for g in self._scene.geoms[:n]:
            segid = int(g.segid)
            if segid < 0 or segid + 1 >= len(cable_lut):
                continue
            objtype, objid = int(g.objtype), int(g.objid)
            if objtype == geom_type:
                geom_lut[segid + 1] = objid
            elif objtype == flex_type and objid in self._flex_to_cable:
                cable_lut[segid + 1] = self._flex_to_cable[objid]
        return cable_lut, geom_lut
