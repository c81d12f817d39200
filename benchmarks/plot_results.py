"""Combine the benchmark JSON files into one, derive the headline ratios, and plot throughput vs batch size.

    python benchmarks/plot_results.py step.json closed.json cbase.json memory.json tuning.json \\
        --combined OUT/bench_results.json --png-dir OUT
    python benchmarks/plot_results.py OUT/bench_results.json --png-dir figs     # re-plot a combined file

Inputs are the scripts' ``--out`` files (or a combined file). Derived
figures (``derived`` in the combined JSON): closed-loop trials/s of full
``ref_moves`` trials at the best batch over the C MuJoCo baseline's trials/s
(oracle and CNN; the issue's targets are 5x and 20x), and the closed loop's
fraction of the raw ``mjx.step`` ceiling at each batch size measured by both
(target 80 %). PNGs (at most four): ``throughput.png`` (physics steps/s vs
batch), ``trials.png`` (trials/s vs batch with the C baseline),
``memory.png`` and ``speed_tuning.png`` when those benchmarks are present.
Without matplotlib only the JSON is written.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt

matplotlib.use("Agg")  # PNG files only, whatever the display

TARGETS = {"oracle_vs_c": 5.0, "cnn_vs_c": 20.0, "ceiling_fraction": 0.8}


def load(paths) -> dict:
    benches = {}
    for p in paths:
        d = json.loads(Path(p).read_text())
        if "benchmarks" in d:  # a combined file
            benches.update(d["benchmarks"])
        elif "benchmark" in d:
            name = d["benchmark"]
            benches[name if name not in benches else f"{name}:{Path(p).stem}"] = d
        else:
            raise SystemExit(f"{p}: not a benchmark JSON")
    return benches


def baselines(b: dict) -> dict:
    """The C MuJoCo baselines' ``c_mujoco`` results by perception (a JSON without the field is the oracle's)."""
    out = {}
    for name, d in b.items():
        if name.split(":")[0] == "c_mujoco_baseline" and d.get("c_mujoco"):
            out.setdefault(d.get("perception", "oracle"), d["c_mujoco"])
    return out


def derive(b: dict) -> dict:
    out = {}
    cl = b.get("closed_loop", {}).get("rows", [])
    bases = baselines(b)
    base = bases.get("oracle", {})
    c_tps = base.get("trials_per_s")
    for perc in ("oracle", "cnn"):
        rows = [r for r in cl if r.get("perception") == perc and r.get("trials_per_s_ref")]
        if not rows:
            continue
        best = max(rows, key=lambda r: r["trials_per_s_ref"])
        d = {
            "best_batch": best["batch"],
            "mjx_trials_per_s": best["trials_per_s_ref"],
            "ref_moves": b["closed_loop"].get("ref_moves"),
            "target": TARGETS[f"{perc}_vs_c"],
        }
        if c_tps:
            d.update(c_trials_per_s=c_tps, c_workers=base.get("workers"), speedup=best["trials_per_s_ref"] / c_tps)
            d["target_met"] = d["speedup"] >= d["target"]
        same = bases.get(perc, {}) if perc != "oracle" else {}
        if same.get("trials_per_s"):
            # like for like: the C trials run the same CNN on the CPU; the target is judged on this one
            d.update(
                speedup_vs_c_oracle=d.get("speedup"),
                c_same_perception_trials_per_s=same["trials_per_s"],
                speedup=best["trials_per_s_ref"] / same["trials_per_s"],
                baseline="C MuJoCo + CNN on CPU",
            )
            d["target_met"] = d["speedup"] >= d["target"]
        out[f"{perc}_vs_c"] = d
    pool = b.get("pool_throughput", {}).get("pool", {})
    if pool.get("trials_per_s"):
        # real trials on both sides: a pool's trials, like C MuJoCo's, cost the moves they take
        d = {
            "width": b["pool_throughput"].get("width"),
            "pool_trials_per_s": pool["trials_per_s"],
            "utilisation": pool.get("utilisation"),
            "pool_vs_batch": b["pool_throughput"].get("speedup"),
            "target": TARGETS["oracle_vs_c"],
        }
        if c_tps:
            d.update(c_trials_per_s=c_tps, speedup=pool["trials_per_s"] / c_tps)
            d["target_met"] = d["speedup"] >= d["target"]
        out["oracle_pool_vs_c"] = d
    st = b.get("step_throughput", {})
    same_moves = st.get("moves") is not None and st.get("moves") == b.get("closed_loop", {}).get("max_moves")
    steps = {r["batch"]: r["steps_per_s"] for r in st.get("rows", []) if r.get("steps_per_s")} if same_moves else {}
    frac = [
        {
            "batch": r["batch"],
            "closed_steps_per_s": r["steps_per_s"],
            "raw_steps_per_s": steps[r["batch"]],
            "fraction": r["steps_per_s"] / steps[r["batch"]],
        }
        for r in cl
        if r.get("perception") == "oracle" and r.get("steps_per_s") and r["batch"] in steps and r.get("devices", 1) == 1
    ]
    if frac:
        out["oracle_ceiling_fraction"] = {
            "rows": frac,
            "target": TARGETS["ceiling_fraction"],
            "best": max(f["fraction"] for f in frac),
        }
    return out


def plot(b: dict, png_dir: Path) -> list[str]:
    png_dir.mkdir(parents=True, exist_ok=True)
    written = []
    dev = next((v.get("info", {}).get("device") for v in b.values() if v.get("info")), "?")

    def save(fig, name):
        p = png_dir / name
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(str(p))

    st = [r for r in b.get("step_throughput", {}).get("rows", []) if r.get("steps_per_s")]
    cl = [r for r in b.get("closed_loop", {}).get("rows", []) if r.get("steps_per_s")]
    if st or cl:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        if st:
            ax.plot([r["batch"] for r in st], [r["steps_per_s"] for r in st], "o-", label="raw mjx.step (ceiling)")
        for perc, mk in (("oracle", "s-"), ("cnn", "^-")):
            rows = sorted(
                (r for r in cl if r["perception"] == perc and r.get("devices", 1) == 1), key=lambda r: r["batch"]
            )
            if rows:
                ax.plot([r["batch"] for r in rows], [r["steps_per_s"] for r in rows], mk, label=f"closed loop, {perc}")
        cb = baselines(b).get("oracle", {})
        if cb.get("steps_per_s"):
            ax.axhline(
                cb["steps_per_s"], color="k", ls="--", lw=1, label=f"C MuJoCo + NumPy, {cb.get('workers')} cores"
            )
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="batch size (trials)",
            ylabel="physics steps / s",
            title=f"Push scene on {dev}",
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "throughput.png")
    if cl:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        ref = b["closed_loop"].get("ref_moves")
        for perc, mk in (("oracle", "s-"), ("cnn", "^-")):
            rows = sorted(
                (r for r in cl if r["perception"] == perc and r.get("devices", 1) == 1), key=lambda r: r["batch"]
            )
            if rows:
                ax.plot([r["batch"] for r in rows], [r["trials_per_s_ref"] for r in rows], mk, label=f"MJX, {perc}")
        bases = baselines(b)
        cb, cc = bases.get("oracle", {}), bases.get("cnn", {})
        if cb.get("trials_per_s"):
            c = cb["trials_per_s"]
            ax.axhline(c, color="k", ls="--", lw=1, label=f"C MuJoCo + NumPy, {cb.get('workers')} cores")
            ax.axhline(5 * c, color="C1", ls=":", lw=1, label="5x C (oracle target)")
        if cc.get("trials_per_s"):
            c = cc["trials_per_s"]
            ax.axhline(c, color="0.4", ls="-.", lw=1, label=f"C MuJoCo + CNN on CPU, {cc.get('workers')} cores")
            ax.axhline(20 * c, color="C2", ls=":", lw=1, label="20x C + CNN (CNN target)")
        elif cb.get("trials_per_s"):
            ax.axhline(20 * cb["trials_per_s"], color="C2", ls=":", lw=1, label="20x C (CNN target)")
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="batch size (trials)",
            ylabel=f"trials / s ({ref}-move trials)",
            title=f"Closed-loop push trials on {dev}",
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "trials.png")
    mem = b.get("memory", {})
    mrows = [r for r in mem.get("analysis", []) if r.get("total_bytes")]
    if mrows:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        ax.plot(
            [r["batch"] for r in mrows],
            [r["total_bytes"] / 2**30 for r in mrows],
            "o-",
            label="compiled: args + out + temp",
        )
        probes = mem.get("bisection", {}).get("probes", [])
        for ok, mk, lab in ((True, "g^", "ran"), (False, "rx", "out of memory")):
            pts = [p for p in probes if p.get("fits") is ok]
            if pts:
                ax.plot(
                    [p["batch"] for p in pts], [p.get("peak_bytes", 0) / 2**30 for p in pts], mk, label=f"probe: {lab}"
                )
        model = mem.get("model", {})
        per_full = model.get("bytes_per_trial", {}).get(str(mem.get("max_moves")))
        if per_full:
            bs = [r["batch"] for r in mrows]
            ax.plot(
                bs,
                [(per_full * b + max(model.get("fixed_bytes", 0), 0)) / 2**30 for b in bs],
                "--",
                label=f"model, {mem.get('max_moves')}-move trials",
            )
        if mem.get("bytes_limit"):
            ax.axhline(mem["bytes_limit"] / 2**30, color="k", ls="--", lw=1, label="device limit")
        ax.set(
            xscale="log",
            yscale="log",
            xlabel="batch size (trials)",
            ylabel="GiB",
            title=f"Closed-loop memory ({mem.get('analysis_moves')} moves compiled) on {dev}",
        )
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, "memory.png")
    tu = [r for r in b.get("speed_tuning", {}).get("rows", []) if r.get("trials_per_s")]
    if tu:
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        for r in tu:
            dev_mm = r.get("final_object_dev_mm_mean")
            ax.plot(r["trials_per_s"], dev_mm if dev_mm is not None else 0.0, "o")
            ax.annotate(
                r["name"], (r["trials_per_s"], dev_mm or 0.0), fontsize=7, xytext=(3, 3), textcoords="offset points"
            )
        ax.set(
            xscale="log",
            xlabel="trials / s (this batch)",
            ylabel="mean final object deviation vs reference (mm)",
            title=f"MJX speed settings on {dev}",
        )
        ax.grid(True, alpha=0.3)
        save(fig, "speed_tuning.png")
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="+", help="benchmark JSON files (missing ones are skipped)")
    ap.add_argument("--combined", default=None, help="write the combined JSON here")
    ap.add_argument("--png-dir", default=None, help="write the PNGs here")
    a = ap.parse_args(argv)
    paths = [p for p in a.inputs if Path(p).is_file()]
    for p in sorted(set(a.inputs) - set(paths)):
        print(f"plot_results: {p} missing, skipped", file=sys.stderr)
    b = load(paths)
    combined = {"benchmarks": b, "derived": derive(b)}
    if a.combined:
        Path(a.combined).parent.mkdir(parents=True, exist_ok=True)
        Path(a.combined).write_text(json.dumps(combined, indent=1) + "\n")
    print(json.dumps(combined["derived"], indent=1))
    if a.png_dir:
        for p in plot(b, Path(a.png_dir)):
            print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
