"""Union scenes (``mjx_push.scenes.union``): every object's parts on one body, one compiled program for all.

A trial in the union scene must be the trial of its object's own scene. Checked against C MuJoCo (the union's
structure holding the object's parts with its variant rows written in, against the object's own model, stepped
side by side), against MJX (one step from the same mid-push state, the union's slots filled by the variant), and
end to end through ``mjx-push reproduce --one-program``.
"""

import json

import jax
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_push import contact, engine, mjx_adapter, trial
from mjx_push.physics import Physics
from mjx_push.reproduce import cli as rcli
from mjx_push.reproduce import units
from mjx_push.scenes import builder, catalog, objects, union

#: C MuJoCo (float64): the union and the own model take the same contacts in the same order, so a push of 300
#: steps ends equal to rounding.
C_QPOS_TOL_M = 1e-9
#: MJX (float32), one step from the same state: the union's parked slots and padded hulls change the order of sums.
MJX_QVEL_TOL_M_S = 1e-4
MJX_QPOS_TOL_M = 1e-6
#: Padding a prism set changes how float32 minima are vectorised: an ulp or so of the distance.
SDF_TOL_MM = 1e-4
PUSH_STEPS = 300
#: A one-part prism, a cylinder + mesh object and a two-mesh object: every slot filled by someone.
UNION_OBJECTS = ("blue_square", "mug", "mustard_bottle")


@pytest.fixture(scope="module")
def all_union():
    return union.build_union(list(catalog.BUILTIN_OBJECTS))


def _pair_ids(m):
    return {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PAIR, i): i for i in range(m.npair)}


def _push(m, d, start, steps):
    """``steps`` steps of ``m`` with the tip moving from the mocap pose ``start`` (pos, quat) into the object."""
    d.mocap_pos[:], d.mocap_quat[:] = start
    for _ in range(steps):
        d.mocap_pos[0, 0] += 0.0002  # 0.2 mm a step along base +x, into the object
        mujoco.mj_step(m, d)


def _copy_frictions(own, union_model, friction):
    """``friction`` (the union's pair frictions) with the object's own: every tip pair takes the own scene's tip
    friction and each foot pair its own (in a trial ``trial_model`` sets them from the trial's draws)."""
    po, pu = _pair_ids(own), _pair_ids(union_model)
    tip = [i for n, i in po.items() if n.startswith("tip_") and n != "tip_surface"]
    for n, i in pu.items():
        if n.startswith("tip_") and n != "tip_surface":
            friction[i] = own.pair_friction[tip[0]]
        elif n in po:
            friction[i] = own.pair_friction[po[n]]
    return friction


@pytest.mark.parametrize("name", list(catalog.BUILTIN_OBJECTS))
def test_c_mujoco_union_push_equals_the_objects_own_scene(all_union, name):
    own, idx = builder.build_model(name, "convex")
    um, _ = union.object_model(all_union, name, "convex")
    _copy_frictions(own, um, um.pair_friction)
    d1, d2 = mujoco.MjData(own), mujoco.MjData(um)
    d1.qpos[:] = d2.qpos[:] = own.qpos0
    start = own.body_pos[idx.sensor_body_id], own.body_quat[idx.sensor_body_id]  # the surface's own start height
    _push(own, d1, start, PUSH_STEPS)
    _push(um, d2, start, PUSH_STEPS)
    assert np.linalg.norm(d1.qpos[:3] - own.qpos0[:3]) > 0.05  # the push moved the object
    assert d1.ncon == d2.ncon  # the parked slots never touch
    np.testing.assert_allclose(d2.qpos, d1.qpos, rtol=0, atol=C_QPOS_TOL_M)


def test_slots_hold_each_objects_parts_and_park_the_rest(all_union):
    """Prisms fill the mesh slots in part order, cylinders the cylinder slots, each where (and as big as) its
    own scene has it; a mesh slot's hull is the one MJX builds for the object's own mesh; empty slots park."""
    m = all_union.mj_model
    park = np.asarray(union.PARK_OFFSET_M)
    assert (all_union.mesh_slots, all_union.cylinder_slots) == (2, 1) and m.nmesh == 2  # mustard bottle: 2 prisms
    slots = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"union_part{k}") for k in range(3)]
    seen_parked = set()
    for name, spec in catalog.BUILTIN_OBJECTS.items():
        own, _ = builder.build_model(name, "planar")
        rows = all_union.rows[name]
        prisms = [i for i, p in enumerate(spec.parts) if not isinstance(p, objects.Cylinder)]
        cyls = [i for i, p in enumerate(spec.parts) if isinstance(p, objects.Cylinder)]
        hulls = mjx_adapter.mesh_convex(mjx.put_model(own))
        for k, g in enumerate(slots):
            part = (prisms + [None] * (2 - len(prisms)))[k] if k < 2 else (cyls + [None])[0]
            if part is None:
                np.testing.assert_allclose(rows["geom_pos"][g], m.geom_pos[g] + park, rtol=0, atol=1e-12)
                seen_parked.add(k)
                continue
            og = mujoco.mj_name2id(own, mujoco.mjtObj.mjOBJ_GEOM, f"{name}_part{part}")
            np.testing.assert_array_equal(rows["geom_pos"][g], own.geom_pos[og])
            np.testing.assert_array_equal(rows["geom_quat"][g], own.geom_quat[og])
            np.testing.assert_array_equal(rows["geom_size"][g], own.geom_size[og])
            if k < 2:
                face = np.asarray(hulls[own.geom_dataid[og]].face)
                normal = np.asarray(hulls[own.geom_dataid[og]].face_normal)
                f, p = face.shape[:2]
                np.testing.assert_allclose(rows["mesh_face"][k][:f, :p], face, rtol=0, atol=1e-7)
                np.testing.assert_allclose(rows["mesh_face_normal"][k][:f], normal, rtol=0, atol=1e-7)
                # the padding repeats real points and faces
                assert (rows["mesh_face"][k][:f, p:] == rows["mesh_face"][k][:f, p - 1 : p]).all()
                assert (rows["mesh_face"][k][f:] == rows["mesh_face"][k][f - 1]).all()
        for i in range(len(own.geom_pos)):
            gname = mujoco.mj_id2name(own, mujoco.mjtObj.mjOBJ_GEOM, i)
            if gname and gname.startswith("foot"):
                np.testing.assert_array_equal(
                    rows["geom_pos"][mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, gname)], own.geom_pos[i]
                )
    assert seen_parked == {0, 1, 2}  # every slot is left empty by some object
    assert all_union.max_parts == max(len(o.parts) for o in catalog.BUILTIN_OBJECTS.values())


def test_pad_hull_rejects_a_hull_too_big():
    face, normal = np.zeros((6, 4, 3)), np.zeros((6, 3))
    assert [x.shape for x in union.pad_hull(face, normal, 8, 5)] == [(8, 5, 3), (8, 3)]
    with pytest.raises(ValueError, match="pad_hull: a hull of 6 faces x 4 points does not fit 5 x 4"):
        union.pad_hull(face, normal, 5, 4)


def test_mjx_step_in_the_union_equals_the_own_scene():
    """One MJX step from a mid-push C MuJoCo state (tip in contact), in each object's own scene and the union."""
    scene = engine.build_union_scene(list(UNION_OBJECTS))
    step = jax.jit(mjx.step)
    for name in UNION_OBJECTS[1:]:  # a cylinder + mesh object, and two meshes (the C test covers every object)
        own, idx = builder.build_model(name, "planar", Physics(), visuals=False)
        d = mujoco.MjData(own)
        d.qpos[:] = own.qpos0
        _push(own, d, (own.body_pos[idx.sensor_body_id], own.body_quat[idx.sensor_body_id]), 200)
        assert idx.tip_geom_id in {int(g) for c in d.contact[: d.ncon] for g in (c.geom1, c.geom2)}  # pushing
        mu = trial.with_variant(scene.mjx_model, scene.static.object_body_id, scene.variants[name])
        friction = _copy_frictions(own, scene.mj_model, np.asarray(mu.pair_friction).copy())
        mu = mu.replace(pair_friction=friction.astype(np.float32))
        mo = mjx.put_model(own)

        def state(m, d=d):
            f32 = lambda x: np.asarray(x, np.float32)  # noqa: E731
            return mjx.make_data(m).replace(
                qpos=f32(d.qpos), qvel=f32(d.qvel), mocap_pos=f32(d.mocap_pos), mocap_quat=f32(d.mocap_quat)
            )

        a, b = step(mo, state(mo)), step(mu, state(mu))
        assert float(np.abs(np.asarray(a.qvel)).max()) > 1e-3  # a state that moves
        np.testing.assert_allclose(np.asarray(b.qvel), np.asarray(a.qvel), rtol=0, atol=MJX_QVEL_TOL_M_S)
        np.testing.assert_allclose(np.asarray(b.qpos), np.asarray(a.qpos), rtol=0, atol=MJX_QPOS_TOL_M)


def test_padded_prisms_have_the_same_signed_distance():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-120, 120, (64, 3)).astype(np.float32)
    pts[:, 2] = rng.uniform(-10, 120, 64)
    sdf = jax.jit(contact.sdf)
    for name in ("blue_square", "mug", "yellow_triangle"):
        parts = catalog.BUILTIN_OBJECTS[name].parts
        d0, n0 = sdf(contact.prism_set(parts), pts)
        d1, n1 = sdf(contact.prism_set(parts, max_verts=12, max_parts=3), pts)
        np.testing.assert_allclose(np.asarray(d1), np.asarray(d0), rtol=0, atol=SDF_TOL_MM)
        np.testing.assert_allclose(np.asarray(n1), np.asarray(n0), rtol=0, atol=SDF_TOL_MM)
    with pytest.raises(ValueError, match="max_parts=1 is smaller than the object's 2 parts"):
        contact.prism_set(catalog.BUILTIN_OBJECTS["mug"].parts, max_parts=1)


def test_union_inputs_are_checked():
    with pytest.raises(ValueError, match="objects: each object once"):
        union.build_union(["mug", "mug"])
    with pytest.raises(ValueError, match="objects: need at least one object"):
        union.build_union([])
    with pytest.raises(ValueError, match="physics.support: a union scene needs 'feet'"):
        union.build_union(["blue_square"], Physics(support="mesh"))


def test_with_variant_names_the_union_objects():
    scene = engine.build_union_scene(list(UNION_OBJECTS))
    fake = trial.TrialParams(*([np.zeros((3, 4, 4), np.float32)] * 11))  # only the batch size matters here
    v = engine.with_variant(fake, scene, "mug")
    assert v.variant.geom_pos.shape == (3,) + scene.mjx_model.geom_pos.shape
    assert v.variant.prisms.verts_mm.shape[0] == 3
    with pytest.raises(ValueError, match=r"object: 'circle' is not in this union scene; its objects: \['blue_square'"):
        engine.with_variant(fake, scene, "circle")


def test_for_timestep_keeps_each_phase_duration():
    cfg = trial.TrialConfig()
    c10 = trial.for_timestep(cfg, 0.010)
    assert (
        c10.move_substeps,
        c10.tap_substeps,
        c10.settle_substeps,
        c10.back_substeps,
        c10.initial_settle_substeps,
    ) == (4, 15, 3, 4, 20)
    assert trial.for_timestep(cfg, trial.BASE_TIMESTEP_S) == cfg


def test_one_program_run_saves_each_object_and_says_so(tmp_path):
    """Experiment 2 (blue square, planar) and 3 (mug, mustard bottle: every slot) in one compiled union program
    through a pool of 2 slots."""
    out = tmp_path / "rep"
    argv = [
        "--out",
        str(out),
        "--experiment",
        "2",
        "3",
        "--objects",
        *UNION_OBJECTS,
        "--surfaces",
        "planar",
        "--trials",
        "1",
        "--max-moves",
        "3",
        "--pool-slots",
        "2",
        "--one-program",
        "--compile-workers",
        "0",
        "--no-progress",
    ]
    assert rcli.main(argv) == 0
    doc = json.loads((out / "results.json").read_text())
    assert [(t["experiment"], t["object"]) for t in doc["trials"]] == (
        [("exp2", "blue_square")] * 3 + [("exp3", "mustard_bottle"), ("exp3", "mug")]
    )
    assert all(t["status"] in trial.STATUS_NAMES[1:] and 1 <= t["moves"] <= 3 for t in doc["trials"])
    for key, n in (("oracle_exp2_blue_square", 3), ("oracle_exp3_mug", 1), ("oracle_exp3_mustard_bottle", 1)):
        unit = units.load_unit(out / "raw" / f"{key}.npz")
        assert unit.meta["one_program"] is True and unit.meta["n_trials"] == n
        assert unit.meta["physics"]["timestep_s"] == pytest.approx(0.005)
    text = (out / "report.md").read_text()
    assert "pool of 2" in text and "one program for all objects" in text and "physics 5 ms" not in text
