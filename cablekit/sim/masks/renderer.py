"""Fast rendering of randomised mask scenes: one GL context, geoms written into the scene.

No physics and no model recompilation per image: the model holds only texture
slots and tube-mesh slots; every table, wall, clutter object and cable of a
:class:`~cablekit.sim.masks.layout.MaskLayout` is written straight into an
``mjvScene`` (``mjv_initGeom``), the lights and the camera too, then drawn
twice: RGB with shadows, and a segmentation pass whose ids give the cable
instance of every pixel. The mask therefore matches the rendering exactly,
occlusions included. A solid-colour cable (a ``"tube"`` primitive) is one
mesh (:mod:`cablekit.sim.masks.tubes`) closed by two spheres; when the slots
run out, or the line has more points than a slot has rings, it is drawn as a
capsule chain instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cablekit.camera import Camera
from cablekit.errors import InputError
from cablekit.sim.masks.layout import Light, MaskLayout, Primitive
from cablekit.sim.masks.primitives import capsule_chain_primitives
from cablekit.sim.masks.tubes import tube_slot_xml, tube_vertices
from cablekit.sim.render import (
    GLResources,
    create_gl_context,
    render_id_colours,
    set_gl_camera,
)

#: The texture repetitions each slot has a material for (``Primitive.texrepeat`` picks one).
TEXTURE_REPEATS = (1, 3, 8, 20)

#: Primitive kind -> MuJoCo geom type.
_GEOM_TYPES = {
    "plane": mujoco.mjtGeom.mjGEOM_PLANE,
    "box": mujoco.mjtGeom.mjGEOM_BOX,
    "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
    "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
    "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID,
}


@dataclass(frozen=True)
class MaskRenderSettings:
    """Renderer options.

    Parameters
    ----------
    texture_slots : int
        Number of 2D textures the model holds (re-uploaded as the layouts change them).
    texture_size : int
        Side of every texture in pixels.
    max_geom : int
        Capacity of the scene (clutter + cable capsules).
    shadow_size : int
        Side of the shadow map in px. (In software GL a shadow costs two extra
        scene passes; 512 instead of 1024 saved nothing measurable at 512x512.)
    max_light : int
        At most this many lights are used from a layout.
    znear, zfar : float
        Clipping distances in metres.
    tube_slots : tuple of (count, rings)
        Tube-mesh slots: ``count`` slots of ``rings`` rings (centre-line points) each.
        A cable takes the smallest free slot its line fits (re-uploading a slot costs
        about its size: ~0.8 ms for 64 rings, ~2 ms for 192); cables that find none
        are drawn as capsule chains.
    tube_sides : int
        Vertices per ring.
    """

    texture_slots: int = 6
    texture_size: int = 512
    max_geom: int = 6000
    shadow_size: int = 1024
    max_light: int = 5
    znear: float = 0.01
    zfar: float = 20.0
    tube_slots: tuple[tuple[int, int], ...] = ((8, 64), (4, 192))
    tube_sides: int = 12

    def slot_rings(self) -> list[int]:
        """Rings of every tube slot, in slot (mesh id) order."""
        return [rings for count, rings in self.tube_slots for _ in range(count)]


def texture_model(
    slots: int, size: int, shadow_size: int = 1024, tubes: tuple[list[int], int] = ([], 3)
) -> mujoco.MjModel:
    """An empty model with ``slots`` RGB textures of ``size x size`` px (``tex0`` ...) and
    ``tubes = (rings of each slot, sides)`` tube-mesh slots (``tube0`` ...)."""
    textures = "".join(
        f'<texture name="tex{i}" type="2d" builtin="flat" rgb1="0.5 0.5 0.5" '
        f'width="{size}" height="{size}"/>'
        for i in range(slots)
    )
    textures += "".join(
        f'<material name="mat{i}_{j}" texture="tex{i}" texrepeat="{r} {r}"/>'
        for i in range(slots)
        for j, r in enumerate(TEXTURE_REPEATS)
    )
    xml = (
        f"<mujoco><visual><quality shadowsize='{int(shadow_size)}' numslices='10' "
        "numstacks='4'/></visual>"
    )
    rings, sides = tubes
    meshes = "".join(tube_slot_xml(f"tube{i}", n, sides) for i, n in enumerate(rings))
    xml += f"<asset>{textures}{meshes}</asset><worldbody/></mujoco>"
    return mujoco.MjModel.from_xml_string(xml)


class MaskRenderer(GLResources):
    """Render :class:`MaskLayout` scenes at one image size.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    settings : MaskRenderSettings
    """

    def __init__(self, width: int, height: int, settings: MaskRenderSettings | None = None):
        if width < 16 or height < 16:
            raise InputError(f"--width/--height: expected at least 16x16 px, got {width}x{height}")
        self.settings = settings or MaskRenderSettings()
        self.width, self.height = int(width), int(height)
        s = self.settings
        self.model = texture_model(
            s.texture_slots,
            s.texture_size,
            s.shadow_size,
            (s.slot_rings(), s.tube_sides),
        )
        self.model.vis.global_.offwidth = self.width
        self.model.vis.global_.offheight = self.height
        self.model.vis.quality.offsamples = 0
        self._gl = create_gl_context(self.width, self.height)
        self._context = mujoco.MjrContext(self.model, int(mujoco.mjtFontScale.mjFONTSCALE_100))
        mujoco.mjr_setBuffer(int(mujoco.mjtFramebuffer.mjFB_OFFSCREEN), self._context)
        self._scene = mujoco.MjvScene(self.model, maxgeom=s.max_geom)
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._texture_keys: list[object] = [None] * s.texture_slots
        data = mujoco.MjData(self.model)
        camera = mujoco.MjvCamera()
        mujoco.mjv_updateScene(
            self.model,
            data,
            mujoco.MjvOption(),
            None,
            camera,
            int(mujoco.mjtCatBit.mjCAT_ALL),
            self._scene,
        )

    # --- one image ------------------------------------------------------------------------
    def render(self, layout: MaskLayout) -> tuple[np.ndarray, np.ndarray]:
        """Draw ``layout``; returns ``(rgb, instances)``.

        Returns
        -------
        rgb : (H, W, 3) uint8 array
            The rendered colour image (before photo effects).
        instances : (H, W) uint8 array
            Cable instance per pixel: 0 = no cable, ``k + 1`` = cable ``k``.
        """
        if self._context is None:
            raise InputError("mask renderer: render called after close")
        if layout.camera.width != self.width or layout.camera.height != self.height:
            raise InputError(
                f"layout camera: expected {self.width}x{self.height}, "
                f"got {layout.camera.width}x{layout.camera.height}"
            )
        self._gl.make_current()
        self._upload_textures(layout)
        labels = self._fill_geoms(layout)
        self._set_lights(layout.lights)
        self._set_camera(layout.camera)
        rgb = self._draw_rgb(layout.shadows)
        segid = self._draw_segments()
        lut = np.zeros(self._scene.ngeom + 2, dtype=np.uint8)
        lut[1 : len(labels) + 1] = labels
        return rgb, lut[np.clip(segid, 0, len(lut) - 1)]

    def _upload_textures(self, layout: MaskLayout) -> None:
        """Upload the layout's textures whose key differs from what the slot holds."""
        size = self.settings.texture_size
        for slot, (key, image) in enumerate(layout.textures[: self.settings.texture_slots]):
            if self._texture_keys[slot] == key:
                continue
            if image.shape != (size, size, 3):
                raise InputError(
                    f"texture slot {slot}: expected {size}x{size}x3, got {image.shape}"
                )
            adr = int(self.model.tex_adr[slot])
            self.model.tex_data[adr : adr + image.size] = image.reshape(-1)
            mujoco.mjr_uploadTexture(self.model, self._context, slot)
            self._texture_keys[slot] = key

    def _fill_geoms(self, layout: MaskLayout) -> np.ndarray:
        """Write every primitive into the scene; returns the instance label of each geom."""
        scene = self._scene
        items = self._expand(layout.primitives)
        if len(items) > scene.maxgeom:
            raise InputError(f"mask scene: {len(items)} geoms exceed max_geom {scene.maxgeom}")
        scene.ngeom = 0
        labels = np.zeros(len(items), dtype=np.uint8)
        category = int(mujoco.mjtCatBit.mjCAT_STATIC)
        for i, (prim, slot) in enumerate(items):
            geom = scene.geoms[i]
            if slot is None:
                _init_geom(geom, prim)
            else:
                self._init_tube(geom, prim, slot)
            geom.category = category
            geom.segid = i
            geom.objtype = int(mujoco.mjtObj.mjOBJ_GEOM)
            geom.objid = i
            labels[i] = prim.label
            scene.ngeom = i + 1
        return labels

    def _expand(self, primitives: list[Primitive]) -> list[tuple[Primitive, int | None]]:
        """The geoms to draw: each primitive with ``None``, a tube as its mesh slot and two
        end spheres (or as a capsule chain when no slot fits)."""
        out: list[tuple[Primitive, int | None]] = []
        free = sorted((n, slot) for slot, n in enumerate(self.settings.slot_rings()))
        for prim in primitives:
            if prim.kind != "tube":
                out.append((prim, None))
                continue
            fits = [k for k, (n, _) in enumerate(free) if 2 <= len(prim.path) <= n]
            if fits:
                _, slot = free.pop(fits[0])
                out.append((prim, slot))
                out += [(_end_sphere(prim, prim.path[k]), None) for k in (0, -1)]
            else:
                out += [(c, None) for c in _capsules(prim)]
        return out

    def _init_tube(self, geom: mujoco.MjvGeom, prim: Primitive, slot: int) -> None:
        """Fill tube-mesh slot ``slot`` with ``prim``'s tube, upload it, point ``geom`` at it."""
        s = self.settings
        vertices, normals = tube_vertices(
            prim.path,
            float(prim.size[0]),
            int(self.model.mesh_vertnum[slot]) // s.tube_sides,
            s.tube_sides,
        )
        model = self.model
        adr, n = int(model.mesh_vertadr[slot]), int(model.mesh_vertnum[slot])
        model.mesh_vert[adr : adr + n] = vertices
        nadr = int(model.mesh_normaladr[slot])
        model.mesh_normal[nadr : nadr + n] = normals
        mujoco.mjr_uploadMesh(model, self._context, slot)
        mujoco.mjv_initGeom(
            geom,
            int(mujoco.mjtGeom.mjGEOM_MESH),
            np.ones(3),
            np.zeros(3),
            np.eye(3).ravel(),
            np.asarray(prim.rgba, dtype=np.float32),
        )
        geom.dataid = 2 * slot  # the mesh itself (2 * slot + 1 is its convex hull)
        _set_material(geom, prim)

    def _set_lights(self, lights: list[Light]) -> None:
        scene = self._scene
        lights = lights[: self.settings.max_light]
        scene.nlight = len(lights)
        directional = int(mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
        spot = int(mujoco.mjtLightType.mjLIGHT_SPOT)
        for dst, src in zip(scene.lights, lights, strict=False):
            dst.pos[:] = src.position
            dst.dir[:] = src.direction / max(np.linalg.norm(src.direction), 1e-9)
            dst.diffuse[:] = src.diffuse
            dst.ambient[:] = src.ambient
            dst.specular[:] = src.specular
            dst.type = directional if src.directional else spot
            dst.castshadow = int(src.shadow)
            dst.headlight = 0
            dst.attenuation[:] = (1.0, 0.0, 0.0)
            dst.cutoff = src.cutoff_deg
            dst.exponent = src.exponent
            dst.bulbradius = src.softness
            dst.texid = -1

    def _set_camera(self, camera: Camera) -> None:
        set_gl_camera(self._scene, camera, self.settings.znear, self.settings.zfar)

    def _draw_rgb(self, shadows: bool) -> np.ndarray:
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = int(shadows)
        for unused in ("mjRND_SKYBOX", "mjRND_HAZE", "mjRND_REFLECTION", "mjRND_FOG"):
            flags[getattr(mujoco.mjtRndFlag, unused)] = 0
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 0
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        mujoco.mjr_render(self._rect, self._scene, self._context)
        mujoco.mjr_readPixels(rgb, None, self._rect, self._context)
        return np.ascontiguousarray(rgb[::-1])

    def _draw_segments(self) -> np.ndarray:
        """Segmentation pass: ``segid + 1`` per pixel (0 = background), ``(H, W)`` int32."""
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        ids = render_id_colours(self._scene, self._rect, self._context, self.width, self.height)
        ids = ids.astype(np.int32)
        return ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)


def _end_sphere(prim: Primitive, centre: np.ndarray) -> Primitive:
    """A sphere closing a tube at ``centre`` (its radius, colour, material and label)."""
    r = float(prim.size[0])
    return Primitive(
        kind="sphere",
        size=np.array([r, r, r]),
        position=np.asarray(centre, float),
        rotation=np.eye(3),
        rgba=prim.rgba,
        specular=prim.specular,
        shininess=prim.shininess,
        emission=prim.emission,
        label=prim.label,
    )


def _capsules(prim: Primitive) -> list[Primitive]:
    """A tube primitive as the capsule chain along its path."""
    return capsule_chain_primitives(
        prim.path,
        float(prim.size[0]),
        prim.rgba,
        prim.specular,
        prim.shininess,
        prim.label,
        prim.emission,
    )


def _set_material(geom: mujoco.MjvGeom, prim: Primitive) -> None:
    """A scene geom's surface from a primitive: specular, shininess, emission, shadow, no texture."""
    geom.specular = prim.specular
    geom.shininess = prim.shininess
    geom.reflectance = 0.0
    geom.emission = prim.emission
    geom.castshadow = 1
    geom.matid = -1


def _init_geom(geom: mujoco.MjvGeom, prim: Primitive) -> None:
    """Fill one scene geom from a primitive (pose, size, colour, material, texture)."""
    gtype = int(_GEOM_TYPES[prim.kind])
    mujoco.mjv_initGeom(
        geom,
        gtype,
        np.asarray(prim.size, dtype=np.float64),
        np.asarray(prim.position, dtype=np.float64),
        np.asarray(prim.rotation, dtype=np.float64).ravel(),
        np.asarray(prim.rgba, dtype=np.float32),
    )
    geom.size[:] = prim.size  # scene-geom sizes: capsule (r, r, half length)
    _set_material(geom, prim)
    if prim.texture >= 0:
        geom.matid = prim.texture * len(TEXTURE_REPEATS) + prim.texrepeat
