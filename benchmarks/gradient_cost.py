"""Cost of one gradient of the batch-mean tuning loss w.r.t. n free gain entries: forward against reverse mode.

Forward mode (``tuning.programs.jvp_program``) takes one jvp pass of the batch per free entry, so a
gradient is n calls; reverse mode (``vjp_program``: fixed-trip solver loop, each move rematerialised, with
``--checkpoint-steps`` each physics step too) gives every entry from one backward pass. For each n in
``--gains`` this times both on the same ``--batch`` Experiment 1 trials (blue square, default elliptic
physics, Table 1's gains) and checks that they agree (in float32 the two programs' realisations part by
rounding, which the closed loop amplifies: compare in ``--precision float64``); memory is XLA's accounting of
each compiled program (``memory_analysis``) and, on a GPU, the device's peak. Compile times are separate (the
persistent compilation cache of ``benchmarks/_common.py`` may hold the programs). Prints JSON (and writes it
with ``--out``):

    python benchmarks/gradient_cost.py --batch 2 --moves 4 --out /tmp/gradient_cost_cpu.json        # CPU, tiny
    python benchmarks/gradient_cost.py --batch 256 --moves 60 --checkpoint-steps --out gradient_cost.json   # GPU
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _common  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from mjx_push import schedule, trial  # noqa: E402
from mjx_push.tuning import loss, programs  # noqa: E402
from mjx_push.tuning import spec as spec_mod  # noqa: E402

#: The free entries, in the order they are freed: the servo's PID and clip (6 channels each), then the alignment PID.
ENTRIES = [(f, c) for f in ("kp", "ki", "kd", "int_clip") for c in range(6)] + [
    (f, None) for f in ("align_kp", "align_ki", "align_kd", "align_clip")
]


def _flat_index(field, channel) -> int:
    return schedule.field_offset(field) + (0 if channel is None else channel)


def _median_time(fn, reps: int, warm: bool = True):
    """``(median seconds of reps calls, last output)``, after one untimed call if ``warm``."""
    out = _common.block(fn()) if warm else None
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        out = _common.block(fn())
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def _memory(compiled) -> dict:
    m = compiled.memory_analysis()
    keys = ("temp_size_in_bytes", "argument_size_in_bytes", "output_size_in_bytes", "generated_code_size_in_bytes")
    return {k: int(getattr(m, k)) for k in keys if m is not None and hasattr(m, k)}


def _device_peak() -> int | None:
    stats = jax.devices()[0].memory_stats() or {}
    return stats.get("peak_bytes_in_use")


def _setup(args):
    scene = _common.blue_scene()
    params = trial.params_as(_common.draw(scene, args.batch, seed=args.seed), scene.mjx_model.opt.timestep.dtype)
    cfg = _common.trial_cfg(args.moves)
    ls = spec_mod.LossSpec()
    lp = loss.LossParams.from_spec(ls)
    w = jnp.asarray(loss.weights(ls), jnp.float32)
    return scene, params, cfg, lp, w


def measure(args) -> dict:
    scene, params, cfg, lp, w = _setup(args)
    dtype = scene.mjx_model.opt.timestep.dtype
    fwd = jax.jit(programs.jvp_program(scene.static, cfg, False))
    rev = jax.jit(programs.vjp_program(scene.static, cfg, False, checkpoint_steps=args.checkpoint_steps))

    def tangent(j):
        e = jnp.zeros(schedule.FLAT_SIZE, dtype).at[_flat_index(*ENTRIES[j])].set(1.0)
        return jax.tree.map(lambda x: jnp.broadcast_to(x, (args.batch,) + x.shape), schedule.flat_to_gains(e))

    f_args = (scene.mjx_model, scene.prisms, params, tangent(0), lp)
    r_args = (scene.mjx_model, scene.prisms, params, lp, w)
    f_c, f_lower, f_compile = _common.compile_timed(fwd, *f_args)
    r_c, r_lower, r_compile = _common.compile_timed(rev, *r_args)
    out = {
        "compile_s": {"forward": f_lower + f_compile, "reverse": r_lower + r_compile},
        "memory_bytes": {"forward_call": _memory(f_c), "reverse_call": _memory(r_c)},
    }
    t_rev, (comps, _, dg) = _median_time(lambda: r_c(*r_args), args.repeat)
    out["device_peak_bytes_after_reverse"] = _device_peak()
    g_rev = np.asarray(jax.vmap(schedule.gains_to_flat)(dg), np.float64).mean(0)
    # forward mode: one call per entry, each timed once; a gradient over the first n entries costs their sum
    t_entry, g_fwd_all = [], []
    for j in range(max(args.gains)):
        tj = tangent(j)
        t, res = _median_time(
            lambda tj=tj: f_c(scene.mjx_model, scene.prisms, params, tj, lp), args.repeat, warm=j == 0
        )
        t_entry.append(t)
        g_fwd_all.append(float(np.mean(np.asarray(res[2], np.float64) @ np.asarray(w, np.float64))))
    rows = []
    for n in args.gains:
        t_fwd, g_fwd = float(np.sum(t_entry[:n])), np.asarray(g_fwd_all[:n])
        g_r = g_rev[[_flat_index(*ENTRIES[j]) for j in range(n)]]
        rows.append(
            {
                "free_gains": n,
                "forward_s": t_fwd,
                "reverse_s": t_rev,
                "forward_over_reverse": t_fwd / t_rev,
                "reverse_vs_forward_rel_error": float(np.linalg.norm(g_r - g_fwd) / max(np.linalg.norm(g_fwd), 1e-300)),
                "reverse_vs_forward_cosine": float(
                    g_r @ g_fwd / max(np.linalg.norm(g_r) * np.linalg.norm(g_fwd), 1e-300)
                ),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    out["device_peak_bytes_after_forward"] = _device_peak()
    out["rows"] = rows
    out["objective"] = float(np.mean(np.asarray(comps, np.float64) @ np.asarray(w, np.float64)))
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=2, help="trials per gradient")
    ap.add_argument("--moves", type=int, default=4, help="max_moves of each trial")
    ap.add_argument("--gains", type=int, nargs="+", default=[1, 2, 4, 8, 16, 28], help="numbers of free entries")
    ap.add_argument("--repeat", type=int, default=1, help="timed calls per measurement (median)")
    ap.add_argument("--checkpoint-steps", action="store_true", help="reverse mode: rematerialise each physics step")
    ap.add_argument("--out", default=None, help="JSON file to write")
    ap.add_argument("--precision", default="float32", choices=["float32", "float64"])
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    bad = [n for n in args.gains if not 1 <= n <= len(ENTRIES)]
    if bad:
        ap.error(f"--gains: {bad} outside 1..{len(ENTRIES)} (the entries: {len(ENTRIES)})")
    info = _common.device_info()
    _common.print_device(info)
    names = [f"{f}.{schedule.CHANNELS[c]}" if c is not None else f for f, c in ENTRIES]
    config = {
        "batch": args.batch,
        "moves": args.moves,
        "repeat": args.repeat,
        "precision": args.precision,
        "checkpoint_steps": args.checkpoint_steps,
        "entries": names,
    }
    with jax.enable_x64(args.precision == "float64"):
        res = {"device": info, "config": config, **measure(args)}
    print(json.dumps(res, indent=1, default=str))
    _common.write_json(args.out, res)
    return res


if __name__ == "__main__":
    main()
