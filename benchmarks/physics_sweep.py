"""Experiment 1 (or another experiment) under several physics variants: how the contact model moves the result.

    python benchmarks/physics_sweep.py --out DIR --variant base: --variant patch8:tip_condim=6,tip_rolling_mm=8 \
        [--experiment exp1] [--trials 10] [--max-moves 300]

Each ``--variant NAME:key=value,...`` overrides scalar fields of ``mjx_push.physics.Physics``
(empty after the colon: the defaults; each value is read as a number where it is one, else as text, and
checked against the field's range). Every variant builds and compiles its own
scene (the fields are static model structure), runs the same trials with the same
seed and ``Gains.paper()``, and prints success rate, mean +- sd y_targ over reached
trials, status counts, the mean observed contact depth and the timings. Writes
DIR/physics_sweep.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import _common as C
import jax
import numpy as np

from mjx_push import control, experiments, results, validation
from mjx_push.physics import Physics
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog


def _value(text: str):
    """``text`` as an int, else a float, else itself (Physics validates the type and the range)."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_variant(text: str) -> tuple[str, Physics]:
    """``name:key=value,...`` -> (name, Physics with those fields replaced)."""
    name, _, body = text.partition(":")
    if not name:
        raise SystemExit(f"--variant {text!r}: expected NAME:key=value,...")
    kw = {}
    for item in filter(None, body.split(",")):
        k, _, v = item.partition("=")
        if k not in Physics.model_fields:
            raise SystemExit(f"--variant {name}: unknown Physics field {k!r}; allowed: {sorted(Physics.model_fields)}")
        kw[k] = _value(v)
    try:
        return name, validation.validate(Physics, {**Physics().model_dump(), **kw}, f"--variant {name}")
    except validation.InputError as e:
        raise SystemExit(str(e)) from None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--variant", action="append", required=True, help="NAME:key=value,... (Physics fields)")
    ap.add_argument("--experiment", default="exp1", choices=["exp1", "exp2", "exp3"])
    ap.add_argument("--trials", type=int, default=10, help="trials per cell")
    ap.add_argument("--max-moves", type=int, default=300)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    variants = [parse_variant(v) for v in args.variant]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    device = jax.devices()[0].device_kind
    print(f"device: {device} ({jax.default_backend()}), jax {jax.__version__}", flush=True)
    cfg = C.trial_cfg(args.max_moves)
    rows = []
    for name, phys in variants:
        for b in getattr(experiments, args.experiment)(args.trials):
            res, rec, times = C.run_timed(
                catalog.BUILTIN_OBJECTS[b.object], b.specs, control.Gains.paper(), cfg, phys, Randomization(), args.seed
            )
            s = results.summarize(res)
            active = np.asarray(rec["active"], bool)
            mean_depth = float(np.mean(np.asarray(rec["contact_true"])[..., 0][active]))
            row = {
                "variant": name,
                "physics": phys.to_dict(),
                "object": b.object,
                **s,
                "mean_depth_mm": mean_depth,
                **times,
            }
            rows.append(row)
            m, sd = s["y_targ_mean_mm"], s["y_targ_sd_mm"]
            acc = f"{m:6.2f} +- {sd:5.2f}" if m is not None else "   n/a        "
            bad = {k: v for k, v in s["status_counts"].items() if v and k != "reached"}
            print(
                f"{name:12s} {b.object:14s} success {s['success_rate'] * 100:5.1f}%  y_targ {acc} mm  "
                f"depth {mean_depth:.2f} mm  {bad}  "
                f"(setup {row['setup_s']} s, compile {C.fmt_s(row['compile_s'])}, run {row['run_s']} s)",
                flush=True,
            )
            results.write_json(
                out / "physics_sweep.json",
                {
                    "device": device,
                    "experiment": args.experiment,
                    "max_moves": args.max_moves,
                    "seed": args.seed,
                    "rows": rows,
                },
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
