"""Cost of the discriminative SE(3) filter (``mjx_push.continuous.filter``) in a batched control loop.

    python benchmarks/filter_throughput.py --sizes 1 710 8192 --steps 100 --out filter.json
    python benchmarks/filter_throughput.py --quick                       # CPU smoke run

A batch of independent filters runs ``--steps`` predict-update steps at 20 Hz as one jitted ``lax.scan`` of
``jax.vmap(filter.step)``. The twists and predictions are random (the cost does not depend on them). Prints
and writes, per batch size, the compile time, the best of three warm runs, and the microseconds per filter
step (best run / (batch x steps)): what the filter adds to a continuous trial's control step.
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import jax.numpy as jnp

from mjx_push.continuous import filter as flt
from mjx_push.continuous import se3

DT = 0.05


def _inputs(batch: int, steps: int, key):
    k1, k2 = jax.random.split(key)
    twists = jax.random.normal(k1, (steps, batch, 6)) * jnp.array([10.0, 10.0, 2.0, 0.2, 0.2, 0.3])
    noise = jax.random.normal(k2, (steps, batch, 6)) * jnp.array([0.5, 0.5, 0.5, 0.02, 0.02, 0.02])
    Zs = jax.vmap(jax.vmap(se3.exp))(noise)
    R = jnp.diag(jnp.array([0.25, 0.25, 0.25, 4e-4, 4e-4, 4e-4]))
    return twists, Zs, jnp.broadcast_to(R, (steps, batch, 6, 6))


def _program(params):
    def run(belief, twists, Zs, Rs):
        def body(b, xs):
            tw, z, r = xs
            return jax.vmap(flt.step, in_axes=(None, 0, 0, None, 0, 0))(params, b, tw, DT, z, r), None

        return jax.lax.scan(body, belief, (twists, Zs, Rs))[0]

    return jax.jit(run)


def measure(batch: int, steps: int) -> dict:
    params = flt.FilterParams.make()
    twists, Zs, Rs = _inputs(batch, steps, jax.random.key(0))
    belief = flt.Belief(jnp.broadcast_to(jnp.eye(4), (batch, 4, 4)), jnp.broadcast_to(0.1 * jnp.eye(6), (batch, 6, 6)))
    run = _program(params)
    t0 = time.perf_counter()
    compiled = run.lower(belief, twists, Zs, Rs).compile()
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(belief, twists, Zs, Rs))
        times.append(time.perf_counter() - t0)
    best = min(times)
    return {"batch": batch, "steps": steps, "compile_s": round(compile_s, 3), "best_run_s": round(best, 4),
            "us_per_filter_step": round(1e6 * best / (batch * steps), 3)}  # fmt: skip


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 710, 8192])
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--quick", action="store_true", help="CPU smoke run: batches 1 and 64, 20 steps")
    ap.add_argument("--out", default=None, help="also write the JSON here")
    a = ap.parse_args(argv)
    sizes, steps = ([1, 64], 20) if a.quick else (a.sizes, a.steps)
    rows = [measure(b, steps) for b in sizes]
    out = {"device": str(jax.devices()[0].device_kind), "rows": rows}
    print(json.dumps(out, indent=1))
    if a.out:
        with open(a.out, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
