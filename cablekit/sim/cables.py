"""Bending-stiff cables (hoses, ropes) for MuJoCo scenes, as 1D ``flexcomp`` rods.

A cable is described by a :class:`CableSpec` (route, thickness, colour,
stiffness, pinned ends) and turned into an MJCF fragment by
:func:`cable_mjcf`; the fragment goes inside ``<worldbody>``. The model must use
``<option integrator="discrete"/>`` (rod elasticity is integrated implicitly
only by that integrator; :data:`MJCF_OPTION` is a ready ``<option>`` line and
:func:`mjcf_option` one with another time step).

After compiling, :func:`bind_cable` (or :func:`bind_cables`) finds the cable in
the model; :func:`cable_vertices` reads its vertex positions, and
:func:`vertex_body` names the body of a vertex to attach a gripper to (a
``connect`` equality between a mocap body and that vertex body, see
:mod:`cablekit.sim.scene`).

MuJoCo 4.0.1 draws 1D flexes with pinholes at element joints, so the native
flex is put in a hidden render group (:data:`HIDDEN_FLEX_GROUP`) and
:func:`add_cable_capsules` draws a capsule per element into an ``MjvScene``
instead, each tagged ``objtype = mjOBJ_FLEX`` and ``objid = flex id`` so that
segmentation renders the cable as one instance (:mod:`cablekit.sim.render`
does this for you).

Example
-------
>>> import mujoco, numpy as np
>>> spec = CableSpec("hose0", route_with_slack([-0.3, 0, 0.5], [0.3, 0, 0.5], [0, 0, 1]))
>>> xml = f"<mujoco>{MJCF_OPTION}<worldbody>{cable_mjcf(spec)}</worldbody></mujoco>"
>>> model = mujoco.MjModel.from_xml_string(xml)
>>> cable = bind_cable(model, spec)
>>> cable_vertices(mujoco.MjData(model), cable).shape
(41, 3)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.interpolate import make_interp_spline

from cablekit.errors import InputError


def mjcf_option(timestep: float = 0.002) -> str:
    """The ``<option>`` line a model with cables needs (rod elasticity requires ``discrete``).

    Parameters
    ----------
    timestep : float
        Physics time step, seconds (written with 7 decimals).
    """
    return f'<option integrator="discrete" solver="Newton" timestep="{timestep:.7f}"/>'


#: :func:`mjcf_option` with the default 2 ms time step.
MJCF_OPTION = mjcf_option()

#: Render group of the native flex drawing (hidden by :mod:`cablekit.sim.render`).
HIDDEN_FLEX_GROUP = 5

#: Collision bits: cables collide with geoms and each other (bit 1) and with the gripper's
#: fingers (bit 2, :data:`FINGER_CONTYPE`); a grasped cable drops bit 2.
CABLE_CONAFFINITY = 3
FINGER_CONTYPE = 2

#: Thickness of the paper's hoses (15.4 mm) and ropes (14 mm), as radii in metres (Sec. IV).
HOSE_RADIUS = 0.0077
ROPE_RADIUS = 0.007


@dataclass(frozen=True)
class CableSpec:
    """A bending-stiff cable between pinned ends.

    Parameters
    ----------
    name : str
        Unique name; prefix of the MJCF bodies the flexcomp creates.
    route : (K, 3) float array
        Control points of the cable's rest shape, world frame, metres (K >= 2).
        Resampled to ``segments`` equal-length elements along a smooth curve.
        Give the route slack (an S or a loop): pushing a taut cable stretches it.
    radius : float
        Cable radius in metres (hoses 0.0077, ropes 0.007).
    rgba : (4,) floats
        Colour in [0, 1].
    stripe_rgba : (4,) floats or None
        Colour of every ``stripe_period``-th pair of elements (None = plain).
    stripe_period : int
        Elements per stripe period.
    young : float
        Young's modulus in Pa; bending stiffness is ``young * pi r^4 / 4``.
        ~7e6 gives a garden hose (EI ~ 0.02 N m^2), ~5e5 a rope.
    poisson : float
        Poisson's ratio (torsion stiffness).
    damping : float
        Rayleigh damping of the elasticity, seconds.
    mass : float
        Total mass in kg.
    segments : int
        Number of elements (vertices = segments + 1).
    pin_start, pin_end : int
        Vertices fixed in the world at each end: 2 clamps the end's direction
        (a hose connector), 1 holds a point (a rope knot), 0 leaves it free.
    friction : float
        Sliding friction coefficient.
    settle_time : float
        Time constant of the vertices' velocity damping (air drag and internal
        friction), seconds; applied by :func:`apply_cable_damping`. Ropes
        otherwise keep swinging for a long time.
    """

    name: str
    route: np.ndarray
    radius: float = HOSE_RADIUS
    rgba: tuple[float, float, float, float] = (0.1, 0.55, 0.15, 1.0)
    stripe_rgba: tuple[float, float, float, float] | None = None
    stripe_period: int = 6
    young: float = 7e6
    poisson: float = 0.3
    damping: float = 0.002
    mass: float = 0.15
    segments: int = 40
    pin_start: int = 2
    pin_end: int = 2
    friction: float = 0.6
    settle_time: float = 0.25

    def __post_init__(self) -> None:
        route = np.asarray(self.route, dtype=np.float64)
        if route.ndim != 2 or route.shape[1] != 3 or len(route) < 2:
            raise InputError(
                f"cable {self.name} route: expected a (K>=2, 3) array, got {route.shape}"
            )
        if not np.all(np.isfinite(route)):
            raise InputError(f"cable {self.name} route: expected finite points")
        if self.segments < 3:
            raise InputError(f"cable {self.name} segments: expected >= 3, got {self.segments}")
        if self.radius <= 0 or self.mass <= 0 or self.young < 0:
            raise InputError(
                f"cable {self.name}: expected positive radius and mass and young >= 0, got "
                f"{self.radius}, {self.mass}, {self.young}"
            )
        if self.pin_start + self.pin_end > self.segments:
            raise InputError(f"cable {self.name}: too many pinned vertices")
        object.__setattr__(self, "route", route)

    @property
    def vertex_count(self) -> int:
        return self.segments + 1

    def rest_vertices(self) -> np.ndarray:
        """The rest-shape vertices, ``(segments + 1, 3)`` metres."""
        return resample_route(self.route, self.segments)

    def element_colors(self) -> np.ndarray:
        """RGBA per element, ``(segments, 4)``: the base colour with optional stripes."""
        colors = np.tile(np.asarray(self.rgba, dtype=np.float32), (self.segments, 1))
        if self.stripe_rgba is not None and self.stripe_period >= 2:
            striped = (np.arange(self.segments) % self.stripe_period) < max(
                1, self.stripe_period // 3
            )
            colors[striped] = np.asarray(self.stripe_rgba, dtype=np.float32)
        return colors


@dataclass(frozen=True)
class CableBinding:
    """Where a compiled cable lives in an ``MjModel``.

    Parameters
    ----------
    spec : CableSpec
    index : int
        Position of the cable in the scene's cable list (its instance id).
    flex_id : int
        MuJoCo flex id.
    vertex_start : int
        First row of the cable in ``data.flexvert_xpos``.
    vertex_bodies : (N,) int array
        Body id per vertex; 0 (the world) for pinned vertices.
    """

    spec: CableSpec
    index: int
    flex_id: int
    vertex_start: int
    vertex_bodies: np.ndarray = field(repr=False)

    @property
    def vertex_count(self) -> int:
        return len(self.vertex_bodies)

    @property
    def pinned(self) -> np.ndarray:
        """Whether each vertex is fixed in the world, (N,) bool."""
        return self.vertex_bodies == 0


def resample_route(route: np.ndarray, segments: int) -> np.ndarray:
    """Resample a polyline to ``segments`` equal-length pieces along a smooth curve.

    Parameters
    ----------
    route : (K, 3) float array
        Control points, metres.
    segments : int

    Returns
    -------
    (segments + 1, 3) float array; the first and last points equal the route's.
    """
    pts = np.asarray(route, dtype=np.float64)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
    pts = pts[keep]
    if len(pts) < 2:
        raise InputError("route: expected at least two distinct points")
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    degree = min(3, len(pts) - 1)
    curve = make_interp_spline(chord / chord[-1], pts, k=degree)
    dense_t = np.linspace(0.0, 1.0, 40 * segments + 1)
    dense = curve(dense_t)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    t = np.interp(np.linspace(0.0, arc[-1], segments + 1), arc, dense_t)
    out = curve(t)
    out[0], out[-1] = pts[0], pts[-1]
    return out


def route_with_slack(
    start: np.ndarray,
    end: np.ndarray,
    normal: np.ndarray,
    slack: float = 0.15,
    waves: float = 1.0,
) -> np.ndarray:
    """A route from ``start`` to ``end`` bulging sideways, ``slack`` longer than straight.

    The cable leaves along the straight line and bends as
    ``a sin(pi waves s)`` (one arc for ``waves = 1``, an S for ``waves = 2``)
    in the plane perpendicular to ``normal`` (e.g. the board normal).

    Parameters
    ----------
    start, end : (3,) float arrays, metres.
    normal : (3,) float array
        Normal of the plane the bulge lies in.
    slack : float
        Relative extra length (0.15 = 15 % longer than the straight line).
    waves : float
        Half-waves of the bulge.

    Returns
    -------
    (33, 3) float array of route points.
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    axis = end - start
    length = float(np.linalg.norm(axis))
    if length <= 0:
        raise InputError("route_with_slack: start and end coincide")
    side = np.cross(np.asarray(normal, float), axis / length)
    if np.linalg.norm(side) < 1e-9:
        raise InputError("route_with_slack: normal is parallel to the route")
    side /= np.linalg.norm(side)
    s = np.linspace(0.0, 1.0, 33)
    amplitude = _bulge_amplitude(length, slack, waves)
    return start + np.outer(s, axis) + np.outer(amplitude * np.sin(np.pi * waves * s), side)


def _bulge_amplitude(length: float, slack: float, waves: float) -> float:
    """Amplitude ``a`` so that ``y = a sin(pi waves x / L)`` is ``(1 + slack) L`` long."""
    x = np.linspace(0.0, 1.0, 400)
    lo, hi = 0.0, length
    for _ in range(50):
        a = 0.5 * (lo + hi)
        dy = a * np.pi * waves * np.cos(np.pi * waves * x)
        arc = np.trapezoid(np.sqrt(length**2 + dy**2), x)
        lo, hi = (a, hi) if arc < (1.0 + slack) * length else (lo, a)
    return 0.5 * (lo + hi)


def cable_mjcf(spec: CableSpec) -> str:
    """The ``<flexcomp>`` element of one cable, to put inside ``<worldbody>``.

    Ends are fixed with ``<pin>``, stretching is prevented with edge equality
    constraints, bending follows ``<elasticity young poisson>``.
    """
    vertices = spec.rest_vertices()
    points = " ".join(f"{v:.6f}" for v in vertices.ravel())
    elements = " ".join(f"{i} {i + 1}" for i in range(spec.segments))
    n = spec.vertex_count
    pins = list(range(spec.pin_start)) + list(range(n - spec.pin_end, n))
    pin = f'<pin id="{" ".join(map(str, pins))}"/>' if pins else ""
    r, g, b, a = spec.rgba
    return (
        f'<flexcomp name="{spec.name}" type="direct" dim="1" radius="{spec.radius:.6f}" '
        f'point="{points}" element="{elements}" mass="{spec.mass:.6f}" '
        f'rgba="{r:.4f} {g:.4f} {b:.4f} {a:.4f}" group="{HIDDEN_FLEX_GROUP}">'
        f'<elasticity young="{spec.young:.6g}" poisson="{spec.poisson:.4f}" '
        f'damping="{spec.damping:.6g}"/>'
        '<edge equality="true"/>'
        f'<contact selfcollide="none" contype="1" conaffinity="{CABLE_CONAFFINITY}" '
        f'friction="{spec.friction:.4f} 0.005 0.0001" '
        'solref="0.004 1" margin="0.001"/>'
        f"{pin}</flexcomp>"
    )


def bind_cable(model: mujoco.MjModel, spec: CableSpec, index: int = 0) -> CableBinding:
    """Find a compiled cable in ``model`` by its name."""
    flex_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, spec.name)
    if flex_id < 0:
        raise InputError(f"cable {spec.name}: no flex of that name in the model")
    start = int(model.flex_vertadr[flex_id])
    num = int(model.flex_vertnum[flex_id])
    bodies = np.asarray(model.flex_vertbodyid[start : start + num], dtype=np.int64).copy()
    return CableBinding(spec, index, int(flex_id), start, bodies)


def apply_cable_damping(model: mujoco.MjModel, cable: CableBinding) -> None:
    """Damp the cable vertices' translations: ``c = m_vertex / settle_time`` (N s/m).

    Modifies ``model.dof_damping`` of the vertex bodies' slide joints.
    """
    spec = cable.spec
    if spec.settle_time <= 0:
        return
    c = spec.mass / cable.vertex_count / spec.settle_time
    slide = int(mujoco.mjtJoint.mjJNT_SLIDE)
    for body in np.unique(cable.vertex_bodies[cable.vertex_bodies > 0]):
        start, count = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        for j in range(start, start + count):
            if int(model.jnt_type[j]) == slide:
                model.dof_damping[int(model.jnt_dofadr[j])] = c


def bind_cables(model: mujoco.MjModel, specs: Sequence[CableSpec]) -> list[CableBinding]:
    """:func:`bind_cable` for every cable; the list position is the instance id."""
    return [bind_cable(model, s, i) for i, s in enumerate(specs)]


def cable_vertices(data: mujoco.MjData, cable: CableBinding) -> np.ndarray:
    """Current vertex positions of a cable, ``(N, 3)`` world metres (a copy)."""
    start = cable.vertex_start
    return np.array(data.flexvert_xpos[start : start + cable.vertex_count])


def vertex_body(cable: CableBinding, vertex: int) -> int:
    """Body id of a free (not pinned) vertex, e.g. to attach a gripper to."""
    if not 0 <= vertex < cable.vertex_count:
        raise InputError(
            f"cable {cable.spec.name} vertex: expected 0..{cable.vertex_count - 1}, got {vertex}"
        )
    body = int(cable.vertex_bodies[vertex])
    if body == 0:
        raise InputError(f"cable {cable.spec.name} vertex {vertex}: is pinned, cannot be grasped")
    return body


def nearest_vertex(
    data: mujoco.MjData, cables: Sequence[CableBinding], point: np.ndarray
) -> tuple[int, int, float]:
    """The free cable vertex nearest to a 3D point.

    Returns
    -------
    (cable index, vertex index, distance in metres)
    """
    p = np.asarray(point, dtype=np.float64).reshape(3)
    best = (-1, -1, np.inf)
    for cable in cables:
        d = np.linalg.norm(cable_vertices(data, cable) - p, axis=1)
        d[cable.pinned] = np.inf
        i = int(np.argmin(d))
        if d[i] < best[2]:
            best = (cable.index, i, float(d[i]))
    if best[0] < 0:
        raise InputError("nearest_vertex: no free cable vertex")
    return best


def add_cable_capsules(
    scene: mujoco.MjvScene, data: mujoco.MjData, cables: Sequence[CableBinding]
) -> None:
    """Append one capsule per cable element to ``scene`` (after ``mjv_updateScene``).

    Each capsule is tagged ``objtype = mjOBJ_FLEX``, ``objid = flex id`` and
    gets its own ``segid``, so segmentation maps it back to the cable.
    Raises :class:`InputError` when the scene has no room left (``maxgeom``).
    """
    capsule = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
    flex_type = int(mujoco.mjtObj.mjOBJ_FLEX)
    category = int(mujoco.mjtCatBit.mjCAT_DYNAMIC)
    eye = np.eye(3).ravel()
    zero = np.zeros(3)
    for cable in cables:
        verts = cable_vertices(data, cable)
        colors = cable.spec.element_colors()
        if scene.ngeom + len(verts) - 1 > scene.maxgeom:
            raise InputError(f"render scene: maxgeom {scene.maxgeom} too small for the cables")
        for i in range(len(verts) - 1):
            geom = scene.geoms[scene.ngeom]
            mujoco.mjv_initGeom(geom, capsule, zero, zero, eye, colors[i])
            mujoco.mjv_connector(geom, capsule, cable.spec.radius, verts[i], verts[i + 1])
            geom.objtype = flex_type
            geom.objid = cable.flex_id
            geom.category = category
            geom.segid = scene.ngeom
            geom.specular = 0.15
            geom.shininess = 0.3
            scene.ngeom += 1
