"""Do the two engines agree trial by trial? The same Experiment 1 trials in MJX and in C MuJoCo.

    python benchmarks/engine_agreement.py --n 32 --out agreement.json
    python benchmarks/engine_agreement.py --n 32 --ablate none condim3 plane slow_tip --out ablations.json
    python benchmarks/engine_agreement.py --n 32 --x64 --out agreement_x64.json     # MJX in float64

Both engines run the same trials through ``engine.run_trials`` (``backend="mjx"`` and ``backend="mujoco"``):
the same placements, randomisation and perception-noise draws (``fold_in(key, move)``), the same controller and
move. Reported per configuration: the share of trials with the same status, the final object position
difference (median, mean), each engine's status counts and y_targ, the first move's contact depth in each
(one tap, from the same state: the physics alone), and for ``--trace`` trials the per-move divergence of the
sensor and object poses while both run.

``--ablate`` changes one factor at a time, in both engines alike (``ABLATIONS``); ``--x64`` runs MJX in
float64 (``jax_enable_x64``, set before anything is built). C MuJoCo is float64 always.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time

import numpy as np

# JAX loads in main(): --x64 must be set before anything JAX is created.

#: Moves at which the per-move divergence is reported.
TRACE_MOVES = (1, 2, 5, 10, 20, 50, 100, 150, 200, 300)


def plane_scene(scene, physics):
    """``scene`` with its planar heightfield swapped for a plane at the same height (both engines)."""
    import mujoco  # noqa: PLC0415 - JAX and the engine load in main() (--x64, module comment)
    from mujoco import mjx  # noqa: PLC0415

    from mjx_push.engine import scene as scene_mod  # noqa: PLC0415
    from mjx_push.scenes import builder  # noqa: PLC0415

    xml = builder.build_mjcf(scene.object, "planar", physics)
    line = next(ln for ln in xml.splitlines() if 'name="surface" type="hfield"' in ln)
    pos = line.split('pos="')[1].split('"')[0]
    xml = xml.replace(line, f'    <geom name="surface" type="plane" size="0.4 0.4 0.01" pos="{pos}"/>')
    m = mujoco.MjModel.from_xml_string(xml)
    idx = builder.scene_index(m)
    return dataclasses.replace(
        scene, mj_model=m, mjx_model=mjx.put_model(m), static=scene_mod.scene_static(idx, physics)
    )


def box_scene(scene, physics):
    """``scene`` with the blue square's prism mesh swapped for a box primitive of the same size (both engines)."""
    import mujoco  # noqa: PLC0415 - see plane_scene
    from mujoco import mjx  # noqa: PLC0415

    from mjx_push.scenes import builder  # noqa: PLC0415

    (part,) = scene.object.parts
    v = np.asarray(part.vertices_mm)
    half = np.array([*(v.max(0) - v.min(0)) / 2, (part.z_max_mm - part.z_min_mm) / 2]) / 1000.0
    centre = np.array([*(v.max(0) + v.min(0)) / 2, (part.z_max_mm + part.z_min_mm) / 2]) / 1000.0
    xml = builder.build_mjcf(scene.object, "planar", physics)
    name = f"{scene.object.name}_part0"
    xml = xml.replace(
        f'type="mesh" mesh="{name}"',
        f'type="box" size="{builder.fmt_numbers(half)}" pos="{builder.fmt_numbers(centre)}"',
    )
    m = mujoco.MjModel.from_xml_string(xml)
    m.hfield_data[:] = scene.mj_model.hfield_data
    return dataclasses.replace(scene, mj_model=m, mjx_model=mjx.put_model(m))


def with_tolerance(scene, tol: float):
    """``scene`` with the solver's tolerance set to ``tol`` (both engines)."""
    from mujoco import mjx  # noqa: PLC0415 - see plane_scene

    scene.mj_model.opt.tolerance = tol
    return dataclasses.replace(scene, mjx_model=mjx.put_model(scene.mj_model))


def slow_cfg(cfg):
    """Every motion phase twice as many steps: the tip moves half as far a physics step."""
    return dataclasses.replace(
        cfg,
        move_substeps=2 * cfg.move_substeps,
        tap_substeps=2 * cfg.tap_substeps,
        settle_substeps=2 * cfg.settle_substeps,
        back_substeps=2 * cfg.back_substeps,
    )


#: name -> (what it changes, physics changes, scene transform or None, config transform or None)
ABLATIONS = {
    "none": ("the default scene", {}, None, None),
    "iterations": ("Newton iterations and line search 10 -> 50", {"iterations": 50, "ls_iterations": 50}, None, None),
    "tolerance": (
        "solver tolerance 1e-8 -> 1e-12 (and 50 iterations)",
        {"iterations": 50, "ls_iterations": 50},
        lambda s, p: with_tolerance(s, 1e-12),
        None,
    ),
    "condim3": ("tip-object contact condim 4 (torsion) -> 3", {"tip_condim": 3}, None, None),
    "pyramidal": ("friction cone elliptic -> pyramidal", {"cone": "pyramidal"}, None, None),
    "slow_tip": ("the mocap tip moves half as far a step (every phase 2x the substeps)", {}, None, slow_cfg),
    "plane": ("the planar heightfield -> a plane at its height", {}, plane_scene, None),
    "box": ("the blue square's mesh -> a box primitive", {}, box_scene, None),
    "mesh_support": ("support on the mesh footprint instead of 9 feet", {"support": "mesh"}, None, None),
    "all_contacts": (
        "MJX keeps every foot contact (support_contacts all), as C MuJoCo does",
        {"support_contacts": "all"},
        None,
        None,
    ),
    "all_contacts_plane": (
        "every foot contact, and a plane for the heightfield",
        {"support_contacts": "all"},
        plane_scene,
        None,
    ),
}


def divergence(c_rec: dict, m_rec: dict, trials) -> dict:
    """Per-move |difference| of sensor and object position (mm), heading (deg) and depth (mm) while both run:
    the median over ``trials`` at each of :data:`TRACE_MOVES` (and per trial, every move)."""
    both = c_rec["active"][trials] & m_rec["active"][trials]
    d = {
        "sensor_mm": np.linalg.norm(c_rec["sensor_pos_w"][trials] - m_rec["sensor_pos_w"][trials], axis=-1),
        "object_mm": np.linalg.norm(c_rec["object_pos_w"][trials] - m_rec["object_pos_w"][trials], axis=-1),
        "heading_deg": np.abs(c_rec["object_heading_deg"][trials] - m_rec["object_heading_deg"][trials]),
        "depth_mm": np.abs(c_rec["contact_true"][trials, :, 0] - m_rec["contact_true"][trials, :, 0]),
    }
    out = {}
    for k, v in d.items():
        v = np.where(both, v, np.nan)
        out[k] = {
            str(m): (float(np.nanmedian(v[:, m - 1])) if np.any(both[:, m - 1]) else None)
            for m in TRACE_MOVES
            if m <= v.shape[1]
        }
    return out


def compare(c, m, trace: int) -> dict:
    """Agreement of two engines' Results on the same trials."""
    from mjx_push import results as results_mod  # noqa: PLC0415 - see plane_scene
    from mjx_push import trial  # noqa: PLC0415

    sc, sm = np.asarray(c.results["status"]), np.asarray(m.results["status"])
    obj = np.linalg.norm(
        np.asarray(c.results["T_object_w"])[:, :3, 3] - np.asarray(m.results["T_object_w"])[:, :3, 3], axis=-1
    )
    both = (sc == trial.REACHED) & (sm == trial.REACHED)
    first = {e: float(np.mean(np.asarray(r.records["contact_true"])[:, 0, 0])) for e, r in (("mujoco", c), ("mjx", m))}
    obj1 = np.linalg.norm(
        np.asarray(c.records["object_pos_w"])[:, 0] - np.asarray(m.records["object_pos_w"])[:, 0], axis=-1
    )
    summ = {e: results_mod.summarize(r.results) for e, r in (("mujoco", c), ("mjx", m))}
    return {
        "same_status_fraction": float(np.mean(sc == sm)),
        "final_object_diff_mm": {
            "median": float(np.median(obj)),
            "mean": float(np.mean(obj)),
            "p90": float(np.percentile(obj, 90)),
        },
        "final_object_diff_mm_reached_both": float(np.median(obj[both])) if both.any() else None,
        "status_counts": {e: s["status_counts"] for e, s in summ.items()},
        "y_targ_mean_mm": {e: s["y_targ_mean_mm"] for e, s in summ.items()},
        "moves_mean": {e: float(np.mean(r.results["moves"])) for e, r in (("mujoco", c), ("mjx", m))},
        "first_move_depth_mm": first,
        "first_move_object_diff_mm": float(np.median(obj1)),
        "divergence": divergence(c.records, m.records, np.arange(min(trace, len(sc)))),
    }


def run_one(name: str, a, C) -> dict:
    """Both engines on the same trials under ablation ``name``."""
    import jax.numpy as jnp  # noqa: PLC0415 - see plane_scene

    from mjx_push import engine, trial  # noqa: PLC0415
    from mjx_push.engine.options import RunOptions  # noqa: PLC0415
    from mjx_push.physics import Physics  # noqa: PLC0415

    what, phys, scene_fn, cfg_fn = ABLATIONS[name]
    physics = Physics(**phys)
    scene = C.blue_scene(physics)
    scene = scene_fn(scene, physics) if scene_fn else scene
    cfg = trial.TrialConfig(max_moves=a.max_moves)
    cfg = cfg_fn(cfg) if cfg_fn else cfg
    params = C.draw(scene, a.n, a.seed)
    if a.x64:
        params = trial.params_as(params, jnp.float64)
    dtype = str(scene.mjx_model.opt.timestep.dtype)
    out = {"ablation": name, "what": what, "physics": physics.to_dict(), "mjx_dtype": dtype}
    runs = {}
    for backend in ("mujoco", "mjx"):
        t = time.perf_counter()
        runs[backend] = engine.run_trials(scene, params, cfg, RunOptions(backend=backend, progress=False))
        out[f"{backend}_wall_s"] = round(time.perf_counter() - t, 1)
    out.update(compare(runs["mujoco"], runs["mjx"], a.trace))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=None, help="JSON file to write")
    ap.add_argument("--n", type=int, default=32, help="Experiment 1 trials (the 21 cells in turn)")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--trace", type=int, default=4, help="trials whose per-move divergence is reported")
    ap.add_argument("--ablate", nargs="+", default=["none"], choices=sorted(ABLATIONS))
    ap.add_argument("--x64", action="store_true", help="MJX in float64 (jax_enable_x64)")
    a = ap.parse_args(argv)
    if a.n < 1 or a.max_moves < 1:
        ap.error("--n and --max-moves: must be >= 1")
    import jax  # noqa: PLC0415 - see the module comment above

    jax.config.update("jax_enable_x64", bool(a.x64))
    import _common as C  # noqa: PLC0415 - imports JAX and the engine (after --x64)

    info = C.device_info()
    C.print_device(info)
    doc = {
        "benchmark": "engine_agreement",
        "info": info,
        "n": a.n,
        "max_moves": a.max_moves,
        "seed": a.seed,
        "x64": a.x64,
        "runs": [],
    }
    for name in a.ablate:
        r = run_one(name, a, C)
        doc["runs"].append(r)
        C.write_json(a.out, doc)
        print(
            f"{name} ({r['what']}; MJX {r['mjx_dtype']}): same status {100 * r['same_status_fraction']:.1f} %, "
            f"final object diff median {r['final_object_diff_mm']['median']:.1f} mean "
            f"{r['final_object_diff_mm']['mean']:.1f} mm; first-move depth C {r['first_move_depth_mm']['mujoco']:.2f}"
            f" MJX {r['first_move_depth_mm']['mjx']:.2f} mm; statuses C {_counts(r, 'mujoco')} MJX "
            f"{_counts(r, 'mjx')}; wall C {r['mujoco_wall_s']} s MJX {r['mjx_wall_s']} s",
            flush=True,
        )
    return 0


def _counts(r, e) -> dict:
    return {k: v for k, v in r["status_counts"][e].items() if v}


if __name__ == "__main__":
    sys.exit(main())
