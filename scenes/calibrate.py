"""Measure the scene's contact softness: foam sink, resting drift and TacTip indentation.

Run ``python -m mjx_push.scenes.calibrate`` (C MuJoCo, a few seconds) or add
``--mjx`` to run the same protocol through ``jax.jit(mjx.step)`` (the
simulator the trials use; compiles for ~15-30 s per object on CPU). The output
is the Markdown table recorded in scenes/README.md.

Protocols (defaults; every number is simulated, nothing is fitted here):

* rest: the object starts on the surface at its default pose with the tip
  clear of it (10 mm back in C, 5 mm in MJX); after ``settle_s`` = 1 s the
  sink is the deepest object-surface contact penetration and the drift is how
  far the object's origin moves over the next ``hold_s`` = 1 s.
* push (planar): the tip starts 5 mm behind the object's near face, waits
  ``settle_s`` (0.5 s in C, 1 s in MJX), then moves along its central axis at
  ``speed`` for ``push_s`` = 2 s; the indentation is the tip-object contact
  penetration averaged over the last half of the push (also its standard
  deviation and the peak over the whole push, which includes the impact).
"""

from __future__ import annotations

import argparse
import datetime
import platform
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_push import mjx_adapter
from mjx_push.physics import Physics
from mjx_push.scenes import builder, footprint


@dataclass(frozen=True)
class RestResult:
    sink_mm: float
    drift_mm: float
    n_contacts: int


@dataclass(frozen=True)
class PushResult:
    speed_mm_s: float
    depth_mean_mm: float
    depth_sd_mm: float
    depth_peak_mm: float
    object_speed_mm_s: float
    object_speed_sd_mm_s: float


def _axis_b(model, idx) -> np.ndarray:
    """The sensor's central axis (S +z) in the base frame."""
    q = model.body_quat[idx.sensor_body_id]
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    return R.reshape(3, 3)[:, 2]


def _contact_stats(m, d, idx):
    tip, surf = [], []
    b = idx.object_body_id
    objg = set(range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b]))  # parts and support feet
    for i in range(d.ncon):
        c = d.contact[i]
        g = {int(c.geom1), int(c.geom2)}
        if not g & objg:
            continue
        if idx.tip_geom_id in g:
            tip.append(-c.dist)
        elif idx.surface_geom_id in g:
            surf.append(-c.dist)
    return (max(tip) if tip else 0.0), (max(surf) if surf else 0.0), len(surf)


def rest_c(obj="blue_square", surface="planar", options=Physics(), settle_s=1.0, hold_s=1.0) -> RestResult:
    """Resting sink and drift in C MuJoCo (tip 10 mm back)."""
    m, idx = builder.build_model(obj, surface, options)
    d = mujoco.MjData(m)
    axis = _axis_b(m, idx)
    d.mocap_pos[idx.mocap_id] = m.body_pos[idx.sensor_body_id] - 0.010 * axis
    for _ in range(int(round(settle_s / m.opt.timestep))):
        mujoco.mj_step(m, d)
    _, sink, n = _contact_stats(m, d, idx)
    p0 = d.qpos[idx.object_qpos_adr : idx.object_qpos_adr + 3].copy()
    for _ in range(int(round(hold_s / m.opt.timestep))):
        mujoco.mj_step(m, d)
    p1 = d.qpos[idx.object_qpos_adr : idx.object_qpos_adr + 3]
    return RestResult(sink * 1000, float(np.linalg.norm(p1 - p0) * 1000), n)


def _summarise_push(speed, depth_m, vel_m_s, n_settle, n_push) -> PushResult:
    tail = slice(n_settle + n_push // 2, n_settle + n_push)
    dep = np.asarray(depth_m) * 1000
    vel = np.asarray(vel_m_s) * 1000
    return PushResult(
        float(speed),
        float(dep[tail].mean()),
        float(dep[tail].std()),
        float(dep[n_settle:].max()),
        float(vel[tail].mean()),
        float(vel[tail].std()),
    )


def push_c(
    obj="blue_square", surface="planar", speed_mm_s=75.0, options=Physics(), settle_s=0.5, push_s=2.0
) -> PushResult:
    """Tip indentation while pushing at constant speed, in C MuJoCo."""
    m, idx = builder.build_model(obj, surface, options)
    d = mujoco.MjData(m)
    axis = _axis_b(m, idx)
    start = m.body_pos[idx.sensor_body_id] - 0.005 * axis
    dt = m.opt.timestep
    n_settle, n_push = int(round(settle_s / dt)), int(round(push_s / dt))
    depth, vel = [], []
    a = idx.object_qvel_adr
    for k in range(n_settle + n_push):
        travel = max(0, k - n_settle + 1) * dt * speed_mm_s / 1000.0
        d.mocap_pos[idx.mocap_id] = start + travel * axis
        mujoco.mj_step(m, d)
        depth.append(_contact_stats(m, d, idx)[0])
        vel.append(float(d.qvel[a : a + 3] @ axis))
    return _summarise_push(speed_mm_s, depth, vel, n_settle, n_push)


@dataclass(frozen=True)
class TurnResult:
    offset_mm: float
    advance_mm: float
    yaw_deg: float
    rate_deg_per_mm: float
    theory_deg_per_mm: float


def _yaw_deg(qpos, adr) -> float:
    q = qpos[adr + 3 : adr + 7]
    return float(np.degrees(2.0 * np.arctan2(q[3], q[0])))


def friction_lever_mm(obj="blue_square", n: int = 200) -> float:
    """Mean distance of the base from its centroid under a uniform pressure (mm): c in the limit-surface model."""
    pts = footprint.footprint_samples_mm(builder.resolve_object(obj), n * n)
    return float(np.linalg.norm(pts - pts.mean(0), axis=1).mean())


def turn_c(
    obj="blue_square", offset_mm=10.0, options=Physics(), speed_mm_s=67.0, push_s=0.6, settle_s=0.5, surface="planar"
) -> TurnResult:
    """How fast a pushed object turns when pushed ``offset_mm`` beside its centre, in C MuJoCo.

    The tip pushes straight along its axis from the work origin with the object
    shifted sideways (work -y) by ``offset_mm``; the yaw gained per mm of object
    advance, over the first ``push_s`` after contact, is compared with the
    quasi-static sticking-contact estimate ``offset / (c^2 + offset^2)`` (rad/mm)
    with ``c`` the base's mean lever arm under uniform pressure
    (:func:`friction_lever_mm`): the pushing mechanics the alignment loop steers by.
    """
    m, idx = builder.build_model(obj, surface, options)
    d = mujoco.MjData(m)
    d.qpos[idx.object_qpos_adr + 1] += offset_mm / 1000.0  # base +y = work -y
    axis = _axis_b(m, idx)
    start = m.body_pos[idx.sensor_body_id].copy()
    dt = m.opt.timestep
    n_settle = int(round(settle_s / dt))
    for _ in range(n_settle):
        mujoco.mj_step(m, d)
    a = idx.object_qpos_adr
    x0, yaw0, k, started = None, None, 0, False
    while True:
        d.mocap_pos[idx.mocap_id] = start + (k + 1) * dt * speed_mm_s / 1000.0 * axis
        mujoco.mj_step(m, d)
        k += 1
        if not started and _contact_stats(m, d, idx)[0] > 0.0005:
            started, k0 = True, k
            x0, yaw0 = d.qpos[a : a + 3] @ axis, _yaw_deg(d.qpos, a)
        if started and (k - k0) * dt >= push_s:
            break
        if k * dt > 5.0:
            raise RuntimeError(f"turn_c: the tip never touched {obj!r}")
    adv = float((d.qpos[a : a + 3] @ axis - x0) * 1000.0)
    yaw = _yaw_deg(d.qpos, a) - yaw0
    c = friction_lever_mm(obj)
    return TurnResult(offset_mm, adv, yaw, yaw / adv, float(np.degrees(offset_mm / (c**2 + offset_mm**2))))


def _mjx_rollout():
    """``jit(run)(mx, start, axis, n_settle, speeds)``: the push protocol in MJX, vmapped over speeds."""

    def run(mx, start, axis, speed, n_settle, n_total, dt, mocap_id, tip_geom, surf_geom, obj_geoms, qvel_adr):
        def body(d, k):
            travel = jnp.maximum(0, k - n_settle + 1) * dt * speed / 1000.0
            d = d.replace(mocap_pos=d.mocap_pos.at[mocap_id].set(start + travel * axis))
            d = mjx.step(mx, d)
            c = mjx_adapter.contacts(d)
            on_obj = jnp.isin(c.geom, obj_geoms).any(1)
            tip = on_obj & (c.geom == tip_geom).any(1)
            surf = on_obj & (c.geom == surf_geom).any(1)
            v = jax.lax.dynamic_slice(d.qvel, (qvel_adr,), (3,))
            rec = jnp.concatenate(
                [
                    jnp.stack(
                        [jnp.max(jnp.where(tip, -c.dist, 0.0)), jnp.max(jnp.where(surf, -c.dist, 0.0)), v @ axis]
                    ),
                    d.qpos[:3],
                ]
            )
            return d, rec

        d0 = mjx.make_data(mx)
        d0 = d0.replace(mocap_pos=d0.mocap_pos.at[mocap_id].set(start))
        return jax.lax.scan(body, d0, jnp.arange(n_total))[1]

    batched = jax.vmap(run, in_axes=(None, None, None, 0) + (None,) * 8)
    return jax.jit(batched, static_argnums=(4, 5, 6, 7, 8, 9, 11))


def push_mjx(
    obj="blue_square", speeds_mm_s=(50.0, 75.0, 100.0), options=Physics(), settle_s=1.0, push_s=2.0, hold_s=1.0
):
    """The rest and push protocols through ``jax.jit(jax.vmap(...mjx.step...))``.

    Returns ``(pushes on planar, {surface: RestResult})``; the three surfaces
    share one compile. For the rest protocol the tip stays 5 mm back
    (``speed = 0``) and the drift is measured over ``hold_s`` after ``settle_s``.
    """

    roll = _mjx_rollout()
    pushes, rests = [], {}
    for surf in ("planar", "convex", "concave"):
        m, idx = builder.build_model(obj, surf, options)
        mx = mjx.put_model(m)
        axis = _axis_b(m, idx)
        start = m.body_pos[idx.sensor_body_id] - 0.005 * axis
        dt = float(m.opt.timestep)
        n_settle = int(round(settle_s / dt))
        n_total = n_settle + int(round(max(push_s, hold_s) / dt))
        speeds = (0.0,) + (tuple(speeds_mm_s) if surf == "planar" else ())
        recs = np.asarray(
            roll(
                mx,
                jnp.asarray(start, jnp.float32),
                jnp.asarray(axis, jnp.float32),
                jnp.asarray(speeds, jnp.float32),
                n_settle,
                n_total,
                dt,
                idx.mocap_id,
                idx.tip_geom_id,
                idx.surface_geom_id,
                jnp.asarray(idx.object_geom_ids),
                idx.object_qvel_adr,
            )
        )
        n_hold = int(round(hold_s / dt))
        r0 = recs[0]
        drift = float(np.linalg.norm(r0[n_settle - 1 + n_hold, 3:6] - r0[n_settle - 1, 3:6]) * 1000)
        rests[surf] = RestResult(float(r0[n_settle - 1, 1] * 1000), drift, 4)
        if surf == "planar":
            n_push = int(round(push_s / dt))
            pushes = [
                _summarise_push(v, r[:, 0], r[:, 2], n_settle, n_push)
                for v, r in zip(speeds[1:], recs[1:], strict=True)
            ]
    return pushes, rests


def _fmt_push(rows, label):
    out = []
    for r in rows:
        out.append(
            f"| {label} | {r.speed_mm_s:.0f} | {r.depth_mean_mm:.2f} | {r.depth_sd_mm:.2f} | {r.depth_peak_mm:.2f} | "
            f"{r.object_speed_mm_s:.1f} +- {r.object_speed_sd_mm_s:.1f} |"
        )
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="blue_square")
    ap.add_argument("--speeds", default="50,75,100", help="push speeds, mm/s, comma separated")
    ap.add_argument("--mjx", action="store_true", help="also run the push protocol through MJX (slow compile)")
    ap.add_argument("--cone", choices=("elliptic", "pyramidal"), default="elliptic", help="friction cone")
    args = ap.parse_args(argv)
    speeds = tuple(float(s) for s in args.speeds.split(","))
    opts = Physics(cone=args.cone)
    print(
        f"# scenes calibration, {datetime.date.today().isoformat()}, {platform.machine()} CPU, "
        f"mujoco {mujoco.__version__}, object {args.object}"
    )
    print(
        f"tip solref {opts.tip_solref} solimp {opts.tip_solimp}; timestep {opts.timestep_s} s, {opts.solver}, "
        f"{opts.iterations}/{opts.ls_iterations} iterations, {opts.cone} cone"
    )
    print()
    print("| surface | backend | sink (mm) | drift over 1 s (mm) | surface contacts |")
    print("|---|---|---|---|---|")
    for surf in ("planar", "convex", "concave"):
        r = rest_c(args.object, surf, opts)
        print(f"| {surf} | C | {r.sink_mm:.3f} | {r.drift_mm:.3f} | {r.n_contacts} |")
    print()
    print(
        "| backend | push speed (mm/s) | tip depth mean (mm) | sd (mm) | peak incl. impact (mm) | object speed (mm/s) |"
    )
    print("|---|---|---|---|---|---|")
    rows = [push_c(args.object, "planar", v, opts) for v in speeds]
    for line in _fmt_push(rows, "C"):
        print(line)
    if args.mjx:
        rows, rests = push_mjx(args.object, speeds, opts)
        for line in _fmt_push(rows, "MJX"):
            print(line)
        print()
        print("| surface | backend | sink (mm) | drift over 1 s (mm) | surface contacts |")
        print("|---|---|---|---|---|")
        for surf, r in rests.items():
            print(
                f"| {surf} | MJX | {r.sink_mm:.3f} | {r.drift_mm:.3f} | {r.n_contacts} (MJX keeps at most 4 per pair) |"
            )


if __name__ == "__main__":
    main()
