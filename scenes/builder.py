"""MJCF scene builder: foam heightfield + one pushed object + the TacTip pusher.

The MuJoCo world frame is the robot base frame B (z up, metres). A scene has

* ``surface``: the foam heightfield geom in the world body (one hfield for all
  surfaces, see :mod:`surfaces`);
* ``object``: one body with a free joint whose parts are convex mesh geoms
  (inline vertices) and whose mass properties are an explicit ``<inertial>``
  (uniform density over the parts, :func:`footprint.object_mass_properties`);
  by default it stands on the surface just in front of the tip at the work
  origin, its +x axis along work +z (the trial code sets qpos itself);
* ``sensor``: a mocap body whose frame is the sensor frame S (origin at the
  centre of the hemispherical tip, +z the central / pushing axis) carrying the
  collision sphere ``tip`` and visual-only housing and right-angle mount.

Collisions happen ONLY through explicit ``<pair>`` elements (every geom has
``contype = conaffinity = 0``): tip-part and part-surface. There is no tip-foam pair: the tip is kinematic
and the foam static, so it has no dynamic effect, and in MJX its zero-Jacobian row corrupted the float32
Newton solve once the tip penetrated the foam. Friction, solref and solimp live on the pairs, so randomising
friction edits ``pair_friction`` rows (:class:`SceneIndex` lists them).

Every option comes from one :class:`mjx_push.physics.Physics` (the same the simulator runs).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjx_push import frames, geometry
from mjx_push.physics import Physics
from mjx_push.scenes import catalog, footprint
from mjx_push.scenes import objects as objects_mod
from mjx_push.scenes import surfaces as surfaces_mod
from mjx_push.scenes.objects import ObjectSpec
from mjx_push.scenes.surfaces import SurfaceSpec


@dataclass(frozen=True)
class SceneIndex:
    """Ids into the compiled model that the trial code needs."""

    mocap_id: int  # row of data.mocap_pos / data.mocap_quat for the sensor
    sensor_body_id: int
    object_body_id: int
    object_qpos_adr: int  # qpos[adr:adr+7] = pos (m), quat (w, x, y, z)
    object_qvel_adr: int  # qvel[adr:adr+6] = linear (world), angular (body)
    object_geom_ids: tuple[int, ...]
    tip_geom_id: int
    surface_geom_id: int
    hfield_id: int
    tip_object_pair_ids: tuple[int, ...]
    object_surface_pair_ids: tuple[int, ...]


# --- formatting helpers --------------------------------------------------------


def fmt_numbers(v) -> str:
    """Numbers as MJCF text (7 significant digits)."""
    return " ".join(f"{float(x):.7g}" for x in np.ravel(v))


def resolve_object(obj) -> ObjectSpec:
    """``obj`` itself, or the built-in object of that name."""
    if isinstance(obj, ObjectSpec):
        return obj
    if isinstance(obj, str):
        return catalog.get_object(obj)
    raise ValueError(f"obj: must be an ObjectSpec or a built-in name {sorted(catalog.BUILTIN_OBJECTS)}, got {obj!r}")


def _work_to_base_mm(p_w) -> np.ndarray:
    """Work point (mm) to base point (mm), rounded to 0.1 um to strip float32 noise."""
    return np.round(frames.work_point_to_base_np(p_w), 4)


def default_sensor_pose_b(surface) -> tuple[np.ndarray, np.ndarray]:
    """Sensor at the work origin pointing along work +z, raised by the surface height there: (pos m, quat)."""
    s = surfaces_mod.surface_spec(surface)
    x_w = float(surfaces_mod.height_mm(s, 0.0, 0.0))
    pos = _work_to_base_mm([x_w, 0.0, 0.0]) / 1000.0
    R = np.asarray(frames.work_frame_matrix(), dtype=np.float64)[:3, :3]
    quat = np.round(np.asarray(geometry.matrix_to_quat(R), dtype=np.float64), 7)
    return pos, quat / np.linalg.norm(quat)


def resting_pose_b(obj, surface, y_w_mm: float, z_w_mm: float, yaw_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Object origin over work ``(y_w, z_w)``, tilted to the local surface slope, touching it: (pos m, quat w x y z).

    ``yaw_deg`` turns the object about the surface normal; at 0 its +x axis
    points along work +z. The origin is lifted so that no outline vertex is
    below the foam (on a concave arc the footprint then rests on its ends).
    """
    spec, s = resolve_object(obj), surfaces_mod.surface_spec(surface)
    eps = 0.5
    slope = float(
        (surfaces_mod.height_mm(s, y_w_mm, z_w_mm + eps) - surfaces_mod.height_mm(s, y_w_mm, z_w_mm - eps)) / (2 * eps)
    )
    # Base frame: x = work z, z = work x (up); the surface rises along base x by `slope`.
    phi = -np.arctan(slope)  # rotation about base +y taking +z to the surface normal
    c, si = np.cos(phi), np.sin(phi)
    Ry = np.array([[c, 0, si], [0, 1, 0], [-si, 0, c]])
    yaw = np.deg2rad(yaw_deg)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    R = Ry @ Rz
    origin_w = np.array([surfaces_mod.SURFACE_LEVEL_W_MM + float(surfaces_mod.height_mm(s, y_w_mm, z_w_mm)), y_w_mm, z_w_mm])
    origin_b = frames.work_point_to_base_np(origin_w)
    outline = objects_mod.object_outline_mm(spec)
    pts_b = origin_b + np.column_stack([outline, np.zeros(len(outline))]) @ R.T
    pts_w = frames.base_point_to_work_np(pts_b)
    gap = pts_w[:, 0] - surfaces_mod.surface_x_w_mm(s, pts_w[:, 1], pts_w[:, 2])
    origin_b = origin_b + np.array([0.0, 0.0, max(0.0, -float(gap.min()))])
    quat = np.asarray(geometry.matrix_to_quat(R), dtype=np.float64)
    return np.round(origin_b, 4) / 1000.0, quat / np.linalg.norm(quat)


def default_object_pose_b(obj, surface, tip_radius_mm: float = 20.0) -> tuple[np.ndarray, np.ndarray]:
    """Object just in front of the tip at the work origin, resting on the surface: (pos m, quat).

    Its +x axis points along work +z (the push direction) and its near face
    is ``tip_radius_mm`` ahead of the work origin (touching the tip there).
    """
    spec = resolve_object(obj)
    outline = objects_mod.object_outline_mm(spec)
    return resting_pose_b(spec, surface, 0.0, tip_radius_mm - float(outline[:, 0].min()))


def _max_contact_points(o: Physics, n_parts: int) -> int:
    """MJX's cap on contacts per condim group, for a scene resting on feet.

    Each sphere-hfield pair emits 4 candidate contacts, nearly all duplicates;
    the cap keeps the deepest. A foot has one contact on flat foam and rarely
    two on a curve. When the tip pairs share the feet's condim they compete for
    the same slots, so the cap then leaves room for every foot twice plus one
    contact per part (sphere-mesh: one each), so the tip is never cut.
    """
    n = int(o.support_points)
    if o.tip_condim == o.condim:
        return 2 * n + n_parts + 3
    return max(n + 3, n_parts)


def _feet(spec, o: Physics) -> np.ndarray:
    """Support sphere centres ``(n, 3)`` in metres (object frame); empty unless ``o.support == "feet"``."""
    if o.support != "feet":
        return np.zeros((0, 3))
    xy = footprint.support_points_mm(spec, int(o.support_points))
    z = min(p.z_min_mm for p in spec.parts) + o.foot_radius_mm
    return np.column_stack([xy, np.full(len(xy), z)]) / 1000.0


def prism_mesh_vertices_m(part) -> np.ndarray:
    """Mesh vertices ``(2n, 3)`` in metres (object frame) of a prism: bottom ring, then top ring."""
    v = np.asarray(part.vertices_mm)
    bottom = np.column_stack([v, np.full(len(v), part.z_min_mm)])
    top = np.column_stack([v, np.full(len(v), part.z_max_mm)])
    return np.concatenate([bottom, top]) / 1000.0


def part_geom_attrs(name: str, part) -> str:
    """The geom attributes of one part: a mesh for a prism, a cylinder geom (metres) for a cylinder."""
    if isinstance(part, objects_mod.Cylinder):
        centre_m = np.array([*part.centre_mm, 0.5 * (part.z_min_mm + part.z_max_mm)]) / 1000.0
        return f'type="cylinder" size="{fmt_numbers([part.radius_mm / 1000.0, part.height_mm / 2000.0])}" pos="{fmt_numbers(centre_m)}"'
    return f'type="mesh" mesh="{name}"'


def _hfield_elevation_xml(surface: SurfaceSpec) -> str:
    """The hfield data as an MJCF ``elevation`` list: top row (local +y) first, as MuJoCo reads it."""
    e = surfaces_mod.surface_extent()
    data = surfaces_mod.hfield_data(surface).reshape(e.nrow, e.ncol)[::-1]
    return " ".join(f"{x:.6g}" for x in data.ravel())


def _friction5(mu: float, rolling_m: float = 0.0001) -> str:
    # sliding, sliding, torsional, rolling, rolling (only the first two matter at condim 3)
    return fmt_numbers([mu, mu, 0.005, rolling_m, rolling_m])


# --- the builder ---------------------------------------------------------------


def _head(spec, s: SurfaceSpec, o: Physics, union: bool, most_parts: int) -> list[str]:
    # The model name is static in mjx.Model: keep the surface kind out of it so that scenes differing only in
    # surface share one compiled step.
    L = [f'<mujoco model="mjx_push_{"union" if union else spec.name}">',
         f"  <!-- mjx_push scene: object {spec.name}, {s.kind} surface (python -m mjx_push.scenes.export) -->",
         '  <compiler angle="radian" autolimits="true"/>',
         f'  <option timestep="{o.timestep_s!r}" solver="{o.solver}" iterations="{int(o.iterations)}" '
         f'ls_iterations="{int(o.ls_iterations)}" cone="{o.cone}" impratio="{o.impratio!r}" integrator="{o.integrator}"/>',
         '  <visual><global offwidth="1280" offheight="960"/><quality shadowsize="2048"/></visual>']
    if o.support == "feet":
        L.append(f'  <custom><numeric name="max_contact_points" data="{_max_contact_points(o, most_parts)}"/></custom>')
    return L + ["  <default>", '    <geom contype="0" conaffinity="0"/>',
                '    <default class="visual"><geom group="1" mass="0" density="0"/></default>', "  </default>"]


def _assets(s: SurfaceSpec, named) -> list[str]:
    ext = surfaces_mod.surface_extent()
    L = ["  <asset>", f'    <hfield name="surface" nrow="{ext.nrow}" ncol="{ext.ncol}" size="{fmt_numbers(ext.size_m)}" '
                      f'elevation="{_hfield_elevation_xml(s)}"/>']
    L += [f'    <mesh name="{name}" vertex="{fmt_numbers(prism_mesh_vertices_m(part))}"/>' for name, part, _ in named
          if not isinstance(part, objects_mod.Cylinder)]
    return L + ['    <material name="foam" rgba="0.78 0.8 0.82 1"/>', "  </asset>"]


def _object_body(spec, s: SurfaceSpec, o: Physics, named, feet, visuals: bool) -> list[str]:
    mp = footprint.object_mass_properties(spec)
    I = mp.inertia_com_kg_mm2 * 1e-6  # kg m^2
    obj_pos, obj_quat = default_object_pose_b(spec, s, o.tip_radius_mm)
    L = [f'    <body name="object" pos="{fmt_numbers(obj_pos)}" quat="{fmt_numbers(obj_quat)}">', '      <freejoint name="object"/>',
         f'      <inertial pos="{fmt_numbers(mp.com_mm / 1000.0)}" mass="{mp.mass_kg:.7g}" '
         f'fullinertia="{fmt_numbers([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])}"/>']
    L += [f'      <geom name="{name}" {part_geom_attrs(name, part)} rgba="{fmt_numbers(owner.rgba)}"/>'
          for name, part, owner in named]
    L += [f'      <geom name="foot{i}" type="sphere" group="3" size="{o.foot_radius_mm / 1000.0:.7g}" '
          f'pos="{fmt_numbers(p)}" mass="0" rgba="0.9 0.2 0.2 0.5"/>' for i, p in enumerate(feet)]
    if visuals:
        notch = footprint.object_notch_mm(spec) / 1000.0
        z_top = max(p.z_max_mm for p in spec.parts if p.z_min_mm == 0.0) / 1000.0
        mid = notch.mean(0)
        half = abs(notch[0, 0] - notch[1, 0]) / 2
        L.append(f'      <geom name="notch" class="visual" type="box" pos="{fmt_numbers([mid[0], mid[1], z_top])}" '
                 f'size="{fmt_numbers([half, 0.0015, 0.0005])}" rgba="0.05 0.05 0.05 1"/>')
    return L + ["    </body>"]


def _sensor_body(s: SurfaceSpec, o: Physics, visuals: bool) -> list[str]:
    sensor_pos, sensor_quat = default_sensor_pose_b(s)
    r = o.tip_radius_mm / 1000.0
    L = [f'    <body name="sensor" mocap="true" pos="{fmt_numbers(sensor_pos)}" quat="{fmt_numbers(sensor_quat)}">',
         f'      <geom name="tip" type="sphere" size="{r:.7g}" rgba="0.1 0.1 0.1 1"/>']
    if visuals:  # TacTip skin base, camera housing and the right-angle bracket up (+x_S) to the flange
        L += [f'      <geom name="skin_base" class="visual" type="cylinder" fromto="0 0 0 0 0 {-r:.7g}" '
              f'size="{r:.7g}" rgba="0.1 0.1 0.1 1"/>',
              f'      <geom name="housing" class="visual" type="cylinder" fromto="0 0 {-r:.7g} 0 0 {-r - 0.06:.7g}" '
              'size="0.022" rgba="0.9 0.9 0.9 1"/>',
              f'      <geom name="mount" class="visual" type="box" pos="0.06 0 {-r - 0.07:.7g}" size="0.06 0.022 0.008" '
              'rgba="0.3 0.3 0.35 1"/>',
              '      <geom name="flange" class="visual" type="cylinder" fromto="0.12 0 -0.09 0.14 0 -0.09" '
              'size="0.032" rgba="0.6 0.6 0.65 1"/>']
    return L + ["    </body>"]


def _pairs(spec, s: SurfaceSpec, o: Physics, named, feet) -> list[str]:
    common = f'condim="{o.condim}" margin="0" gap="0"'
    tip_common = f'condim="{o.tip_condim}" margin="0" gap="0"'
    L = ["  <contact>"]
    L += [f'    <pair name="tip_{name}" geom1="tip" geom2="{name}" {tip_common} '
          f'friction="{_friction5(owner.tip_friction, o.tip_rolling_mm / 1000.0)}" '
          f'solref="{fmt_numbers(o.tip_solref)}" solimp="{fmt_numbers(o.tip_solimp)}"/>' for name, _, owner in named]
    support = [f"foot{i}" for i in range(len(feet))] if o.support == "feet" else [n for n, _, _ in named]
    L += [f'    <pair name="{name}_surface" geom1="surface" geom2="{name}" {common} '
          f'friction="{_friction5(spec.friction)}" solref="{fmt_numbers(s.solref)}" solimp="{fmt_numbers(s.solimp)}"/>'
          for name in support]
    return L + ["  </contact>"]


def build_mjcf(obj, surface, physics: Physics = Physics(), also=(), visuals: bool = True) -> str:
    """MJCF text of one scene (self-contained: inline meshes and hfield elevation).

    MuJoCo rescales ``elevation`` data to [0, 1], so the text is exact when the
    surface spans the full elevation range (every built-in surface);
    :func:`build_model` always writes the exact data into ``hfield_data``.

    ``also``: more objects whose collision parts (and tip pairs) join ``obj``'s on the one object body, for a
    union scene (:mod:`mjx_push.scenes.union` moves each trial's parts into place and parks the rest).
    ``visuals``: the visual-only housing, mount, notch, light and camera.
    """
    spec = resolve_object(obj)
    others = [resolve_object(o) for o in also]
    s = surfaces_mod.surface_spec(surface)
    if physics.support != "feet" and objects_mod.has_cylinder(spec):
        raise ValueError(f"physics.support: {spec.name!r} has a cylinder part and MJX has no cylinder-heightfield "
                         f"collider; use support='feet'")
    owners = [spec] + [x for x in others if x.name != spec.name]
    named = [(f"{x.name}_part{i}", part, x) for x in owners for i, part in enumerate(x.parts)]
    feet = _feet(spec, physics)
    ext = surfaces_mod.surface_extent()
    world = ["  <worldbody>"]
    if visuals:
        world += ['    <light name="top" pos="0.1 -0.43 1.2" dir="0 0 -1" directional="true"/>',
                  '    <camera name="overview" pos="0.115 -0.43 1.1" xyaxes="0 -1 0 1 0 0"/>']
    world.append(f'    <geom name="surface" type="hfield" hfield="surface" pos="{fmt_numbers(ext.geom_pos_b_m)}" '
                 'material="foam"/>')
    L = (_head(spec, s, physics, bool(others), max(len(x.parts) for x in owners)) + _assets(s, named) + world
         + _object_body(spec, s, physics, named, feet, visuals) + _sensor_body(s, physics, visuals)
         + ["  </worldbody>"] + _pairs(spec, s, physics, named, feet) + ["</mujoco>"])
    return "\n".join(L) + "\n"


def scene_index(model: mujoco.MjModel) -> SceneIndex:
    """Look up the :class:`SceneIndex` of a model made by :func:`build_mjcf`."""

    def nid(kind, name):
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise ValueError(f"model: no {kind.name} named {name!r} (not a mjx_push scene?)")
        return i

    OBJ = mujoco.mjtObj
    body = nid(OBJ.mjOBJ_BODY, "object")
    sensor = nid(OBJ.mjOBJ_BODY, "sensor")
    jnt = nid(OBJ.mjOBJ_JOINT, "object")
    geoms = tuple(
        g
        for g in range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body])
        if model.geom_group[g] == 0
    )
    tip = nid(OBJ.mjOBJ_GEOM, "tip")
    surface = nid(OBJ.mjOBJ_GEOM, "surface")
    # MuJoCo sorts pairs and may swap geom1/geom2, so match unordered and
    # list the pairs in part order.
    pairs = {frozenset((int(g1), int(g2))): i for i, (g1, g2) in enumerate(zip(model.pair_geom1, model.pair_geom2))}
    tip_obj = tuple(pairs[frozenset((tip, g))] for g in geoms if frozenset((tip, g)) in pairs)
    body_geoms = range(model.body_geomadr[body], model.body_geomadr[body] + model.body_geomnum[body])
    obj_surf = tuple(pairs[frozenset((surface, g))] for g in body_geoms if frozenset((surface, g)) in pairs)
    return SceneIndex(
        mocap_id=int(model.body_mocapid[sensor]),
        sensor_body_id=sensor,
        object_body_id=body,
        object_qpos_adr=int(model.jnt_qposadr[jnt]),
        object_qvel_adr=int(model.jnt_dofadr[jnt]),
        object_geom_ids=geoms,
        tip_geom_id=tip,
        surface_geom_id=surface,
        hfield_id=int(model.geom_dataid[surface]),
        tip_object_pair_ids=tip_obj,
        object_surface_pair_ids=obj_surf,
    )


def build_model(obj, surface, physics: Physics = Physics(), also=(), visuals: bool = True
                ) -> tuple[mujoco.MjModel, SceneIndex]:
    """Compile a scene in C MuJoCo, with the exact (unrescaled) surface elevation in ``hfield_data`` (``also``,
    ``visuals``: :func:`build_mjcf`'s)."""
    s = surfaces_mod.surface_spec(surface)
    model = mujoco.MjModel.from_xml_string(build_mjcf(obj, s, physics, also, visuals))
    idx = scene_index(model)
    adr = model.hfield_adr[idx.hfield_id]
    data = surfaces_mod.hfield_data(s)
    model.hfield_data[adr : adr + data.size] = data
    return model, idx


def with_surface(mjx_model, surface):
    """An MJX model with its heightfield replaced by ``surface`` (same compiled structure, no recompile)."""
    import jax  # noqa: PLC0415 - the C MuJoCo workers that import the builder never load JAX

    old = mjx_model.hfield_data
    # Same dtype and placement (committed, like mjx.put_model's arrays) so that
    # jitted functions hit their cache instead of recompiling.
    data = surfaces_mod.hfield_data(surface).astype(old.dtype)
    data = jax.device_put(data, old.sharding) if isinstance(old, jax.Array) else data
    if data.shape != mjx_model.hfield_data.shape:
        raise ValueError(
            f"mjx_model.hfield_data: shape {mjx_model.hfield_data.shape} does not match the scene hfield {data.shape}"
        )
    return mjx_model.replace(hfield_data=data)
