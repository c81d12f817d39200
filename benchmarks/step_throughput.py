"""Raw ``mjx.step`` throughput of the push scene vs batch size: the ceiling for the closed loop.

    python benchmarks/step_throughput.py --sizes 1 64 1024 8192 65536 --moves 4 --out step.json
    python benchmarks/step_throughput.py --quick --out /tmp/step.json        # CPU smoke run

The scene is the trial's own (``engine.build_scene``: the blue square on
planar foam, ``scenario.Physics()`` defaults), each trial with its randomised
physics applied exactly as in the trial (``trial.trial_model``: friction,
mass, centre of mass, heightfield as per-trial model fields). A rollout is
the trial's physics without its controller, perception and records: the
trial's initial settle (``trial.initial_data``), then ``--moves`` of the
trial's move played open-loop (``mjx.step`` per waypoint of the trial's
cosine profile, ``motion.profile``: move, 10 mm tap, settle, 5 mm back-off,
``steps_per_move`` physics steps), advancing 5 mm a move straight into the
object, so contacts and the solver work as in a push. It runs no trial (no
controller, no perception), so it is the one program here that the engine
does not build. The physics steps of a rollout are those
of a ``--moves``-move trial, so ``closed_loop.py --max-moves`` with the same
number compares like with like. Prints and writes, per batch size: compile
time, first-run and best-run time, physics steps/s (batch x steps / best run).

``--scene union`` pushes the same blue-square trials in the union scene of every
built-in object (``engine.build_union_scene``, the blue square's variant: what
``mjx-push reproduce --one-program`` steps), ``--scene both`` runs each batch size
in both and reports the union's step time over the own scene's (``union_over_own``).

    python benchmarks/step_throughput.py --scene both --sizes 710 --moves 3 --out union_step.json
"""

from __future__ import annotations

import argparse
import sys
import time

import _common as C
import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_push import engine, geometry, motion, trial
from mjx_push.engine import sharding
from mjx_push.physics import Physics
from mjx_push.scenes import catalog


def along_z(T, dz):
    """``T`` moved ``dz`` mm along its own z axis (the sensor's central axis)."""
    return T.at[:3, 3].add(dz * T[:3, 2])


def straight_move(T0, T1, n: int):
    """Mocap positions (m) and quaternions of ``n`` substeps from T0 to T1 (mm): the trial's cosine profile."""
    s = jnp.asarray(motion.profile(n), T0.dtype)[:, None]
    p0, q0 = geometry.matrix_mm_to_mujoco(T0)
    p1, q1 = geometry.matrix_mm_to_mujoco(T1)
    q1 = jnp.where(jnp.dot(q0, q1) < 0, -q1, q1)
    q = (1 - s) * q0 + s * q1
    return (1 - s) * p0 + s * p1, q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def follow(model, d, mocap_id: int, pos, quat):
    """One ``mjx.step`` per waypoint, the tip's mocap body on the waypoints."""

    def sub(d, wp):
        p, q = wp
        d = d.replace(mocap_pos=d.mocap_pos.at[mocap_id].set(p), mocap_quat=d.mocap_quat.at[mocap_id].set(q))
        return mjx.step(model, d), None

    return jax.lax.scan(sub, d, (pos, quat))[0]


def make_rollout(static: trial.SceneStatic, cfg: trial.TrialConfig, n_moves: int):
    """jit(vmap(one trial's open-loop taps)): ``(model, params) -> final qpos``."""

    def one(model, p: trial.TrialParams):
        model = trial.trial_model(model, static, p)
        d = trial.initial_data(model, static, p, cfg)  # object placed, tip at the start, settled: as the trial
        dt = p.T_start.dtype
        adv = jnp.asarray(cfg.tap_forward_mm - cfg.tap_back_mm, dt)

        def move(d, k):
            T_cmd = along_z(p.T_start, adv * k.astype(dt))
            T_fwd = along_z(T_cmd, jnp.asarray(cfg.tap_forward_mm, dt))
            T_back = along_z(T_fwd, jnp.asarray(-cfg.tap_back_mm, dt))
            parts = [
                straight_move(T_cmd, T_cmd, cfg.move_substeps),
                straight_move(T_cmd, T_fwd, cfg.tap_substeps),
                straight_move(T_fwd, T_fwd, cfg.settle_substeps),
                straight_move(T_fwd, T_back, cfg.back_substeps),
            ]
            pos = jnp.concatenate([q[0] for q in parts])
            quat = jnp.concatenate([q[1] for q in parts])
            return follow(model, d, static.mocap_id, pos, quat), None

        d, _ = jax.lax.scan(move, d, jnp.arange(n_moves))
        return d.qpos

    return jax.jit(jax.vmap(one, in_axes=(None, 0)))


def main(argv=None) -> int:
    ap = C.base_args(argparse.ArgumentParser(description=__doc__.split("\n\n")[0]))
    ap.add_argument(
        "--sizes",
        type=int,
        nargs="+",
        default=[1, 16, 256, 4096, 65536],
        help="batch sizes, run in this order (put the important ones first when on a budget)",
    )
    ap.add_argument(
        "--moves", type=int, default=3, help="open-loop moves after the settle (steps_per_move physics steps each)"
    )
    ap.add_argument("--reps", type=int, default=2, help="timed runs after the first (best is reported)")
    ap.add_argument("--distinct", type=int, default=21, help="distinct drawn trials, tiled to the batch size")
    ap.add_argument(
        "--scene",
        choices=("own", "union", "both"),
        default="own",
        help="the blue square's own scene, the union scene of every built-in object, or both",
    )
    a = ap.parse_args(argv)
    if a.quick:
        a.sizes, a.moves, a.reps, a.distinct = [2, 8], 2, 1, 4
    budget = C.Budget(a.budget_s)
    info = C.device_info()
    C.print_device(info)
    cfg = C.trial_cfg(a.moves)
    spm = C.steps_per_move(cfg)
    t = time.perf_counter()
    own = C.blue_scene()
    base = C.draw(own, min(a.distinct, max(a.sizes)), a.seed)
    scenes = {}
    if a.scene in ("own", "both"):
        scenes["own"] = (own, base)
    if a.scene in ("union", "both"):
        union = engine.build_union_scene(list(catalog.BUILTIN_OBJECTS), Physics())
        scenes["union"] = (union, engine.with_variant(base, union, "blue_square"))
    setup_s = time.perf_counter() - t
    steps = C.steps_per_trial(cfg)
    out = {
        "benchmark": "step_throughput",
        "info": info,
        "moves": a.moves,
        "steps_per_move": spm,
        "steps_per_rollout": steps,
        "setup_s": setup_s,
        "scene": C.scene_info(own),
        "rows": [],
        "skipped": [],
    }
    if "union" in scenes:
        out["union_scene"] = C.scene_info(scenes["union"][0])
    print(
        f"setup {setup_s:.1f} s; {steps} physics steps a rollout ({cfg.initial_settle_substeps} settling + "
        f"{a.moves} moves x {spm})",
        flush=True,
    )
    est = 0.0
    for B in a.sizes:
        for name, (scene, scene_base) in scenes.items():
            if not budget.allows(est):
                out["skipped"].append(
                    {"batch": B, "scene": name, "reason": f"budget ({budget.left():.0f} s left, ~{est:.0f} s needed)"}
                )
                print(f"batch {B} ({name}): skipped (budget)", flush=True)
                continue
            t_item = time.perf_counter()
            fn = make_rollout(scene.static, cfg, a.moves)
            try:
                p = jax.device_put(sharding.tile(scene_base, B))
                compiled, lower_s, compile_s = C.compile_timed(fn, scene.mjx_model, p)
                first_s, best_s, _ = C.timed(compiled, scene.mjx_model, p, reps=a.reps)
            except Exception as e:  # noqa: BLE001
                if not C.is_oom(e):
                    raise
                out["rows"].append({"batch": B, "scene": name, "oom": True, "error": str(e)[:300]})
                print(f"batch {B} ({name}): out of memory", flush=True)
                continue
            row = {
                "batch": B,
                "scene": name,
                "lower_s": lower_s,
                "compile_s": compile_s,
                "first_run_s": first_s,
                "run_s": best_s,
                "steps_per_s": B * steps / best_s,
                "step_latency_ms": 1e3 * best_s / steps,
            }
            out["rows"].append(row)
            print(
                f"batch {B:6d} {name:5s}: lower {lower_s:5.1f} s  compile {compile_s:6.1f} s  first run "
                f"{first_s:7.3f} s  run {best_s:7.3f} s  {row['steps_per_s']:12.4g} steps/s  "
                f"({row['step_latency_ms']:.3f} ms a batched step)",
                flush=True,
            )
            C.write_json(a.out, out)
            est = (time.perf_counter() - t_item) * 1.3 + best_s * (a.reps + 1) * 3  # next size: bigger runs
        got = {r["scene"]: r for r in out["rows"] if r["batch"] == B and not r.get("oom")}
        if len(got) == 2:
            ratio = got["union"]["run_s"] / got["own"]["run_s"]
            out.setdefault("union_over_own", []).append({"batch": B, "run_s_ratio": ratio})
            print(f"batch {B:6d}: the union scene's step takes {ratio:.2f}x the own scene's", flush=True)
    out["rows"].sort(key=lambda r: (r["batch"], r["scene"]))
    out["wall_s"] = budget.elapsed()
    C.write_json(a.out, out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
