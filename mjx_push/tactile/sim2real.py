"""Sim-to-real pose networks for a real sensor: rendered training sets, and training on renders, real or both.

    python -m mjx_push.tactile.sim2real render --profile franka_tactip --out SIM_DIR [--n-train 8000 --n-val 2000]
    python -m mjx_push.tactile.sim2real train --sim SIM_DIR --out CKPT            # (a) renders only
    python -m mjx_push.tactile.sim2real train --real-data PATH --init CKPT --out CKPT2   # (b) fine-tuned on real
    python -m mjx_push.tactile.sim2real train --real-data PATH --out CKPT3         # (c) real only

``render`` draws the data set's label distribution (:class:`.domain.LabelSampler`) and renders it with
the profile and the domain randomisation (:mod:`.domain`); ``train`` fits the CPU-sized network
(:data:`CPU_NET`) on the rendered ``train.npz`` / ``val.npz`` or on the real ``train`` / ``val`` splits
(validation picks the best epoch; the test split is never read here). Checkpoints are
``train.save_checkpoint`` folders whose ``config.json`` also holds the profile, the training range
(``label_range``, for ``mjx-push eval-tactile``) and where the data came from (``--data-commit``).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time

import jax
import numpy as np
from flax import nnx

from mjx_push.tactile import cnn as cnn_mod
from mjx_push.tactile import domain, profiles, real, train

#: The network trained on the CPU for all three sim-to-real variants (Table 2's pattern, slimmer).
CPU_NET = cnn_mod.CNNConfig(
    input_size=128,
    conv_layers=5,
    filters=12,
    dense_layers=2,
    dense_units=128,
    dropout=0.05,
    l1=0.0,
    l2=1e-5,
    batch_size=32,
    learning_rate=1e-3,
    lr_decay=5e-4,
)
#: The shipped network trained on rendered frames of the franka_tactip profile only (variant (a)).
SIM_CHECKPOINT = os.path.join(os.path.dirname(__file__), "checkpoints", "franka_tactip_sim")
#: Real-trained networks cover the training labels' range widened by this share of its span.
RANGE_MARGIN = 0.02


def real_label_range(labels: np.ndarray) -> dict:
    """The training range of a network trained on real ``labels (N, 3)``: min / max widened by ``RANGE_MARGIN``."""
    lo, hi = labels.min(0), labels.max(0)
    pad = RANGE_MARGIN * (hi - lo)
    out = {name: [float(a), float(b)] for name, a, b in zip(cnn_mod.OUTPUT_NAMES, lo - pad, hi + pad, strict=True)}
    out["tilt_deg"] = float(np.hypot(labels[:, 1], labels[:, 2]).max() * (1 + RANGE_MARGIN))
    return out


def render_sets(
    profile_name: str,
    out: str,
    n_train: int,
    n_val: int,
    seed: int,
    sampler=domain.LabelSampler(),
    rand=domain.Randomisation(),
    progress: bool = True,
) -> dict:
    """Render ``train.npz`` and ``val.npz`` (uint8 images, labels (N, 6)) and ``meta.json`` into ``out``."""
    profile = profiles.get(profile_name)
    os.makedirs(out, exist_ok=True)
    meta = {
        "profile": profile_name,
        "sampler": sampler.__dict__,
        "randomisation": rand.to_dict(),
        "seed": seed,
        "label_range": sampler.label_range(),
        "render_s": {},
    }
    for split, n, s in (("train", n_train, 2 * seed), ("val", n_val, 2 * seed + 1)):
        labels6 = sampler.sample(n, s)
        t0 = time.time()
        images = domain.render_set(profile, labels6, s, rand, progress=progress)
        meta["render_s"][split] = time.time() - t0
        np.savez(os.path.join(out, f"{split}.npz"), images=images, labels=labels6)
        print(f"rendered {split}: {n} images in {meta['render_s'][split]:.0f} s", flush=True)
    with open(os.path.join(out, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    return meta


def load_sim(folder: str, split: str) -> dict:
    """A rendered split as ``{"images", "labels" (N, 3)}`` (the pose labels; shear and twist dropped)."""
    path = os.path.join(folder, f"{split}.npz")
    if not os.path.exists(path):
        raise FileNotFoundError(f"{path}: missing (python -m mjx_push.tactile.sim2real render ... --out {folder})")
    with np.load(path) as z:
        return {"images": z["images"], "labels": z["labels"][:, :3].astype(np.float32)}


def train_network(
    train_set: dict,
    val_set: dict,
    epochs: int,
    patience: int,
    seed: int,
    init=None,
    learning_rate: float | None = None,
    progress: bool = False,
):
    """``(graphdef, state, history)`` of :data:`CPU_NET` (from ``init`` with ``learning_rate``: fine-tuning)."""
    cfg = CPU_NET if learning_rate is None else CPU_NET.replace(learning_rate=learning_rate)
    return train.fit(cfg, train_set, val_set, epochs, patience, seed, progress=progress, init=init)


def _parser():
    p = argparse.ArgumentParser(prog="python -m mjx_push.tactile.sim2real", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render the training and validation sets of a profile")
    r.add_argument("--profile", default="franka_tactip", choices=sorted(profiles.PROFILES))
    r.add_argument("--out", required=True)
    r.add_argument("--n-train", type=int, default=8000)
    r.add_argument("--n-val", type=int, default=2000)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--no-randomisation", action="store_true", help="the profile's look only (for comparison)")
    t = sub.add_parser("train", help="train (or fine-tune) the CPU network")
    src = t.add_mutually_exclusive_group(required=True)
    src.add_argument("--sim", help="folder written by render")
    src.add_argument("--real-data", help="sensor folder of the shear data set (train/ and val/ inside)")
    t.add_argument("--init", default=None, help="checkpoint to start from (fine-tuning)")
    t.add_argument("--out", required=True, help="checkpoint folder")
    t.add_argument("--epochs", type=int, default=25)
    t.add_argument("--patience", type=int, default=6)
    t.add_argument("--lr", type=float, default=None, help="learning rate (default: the CPU network's)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--cache-dir", default=None, help="cache for the resized real images")
    t.add_argument("--data-commit", default=None, help="commit of the data set read (recorded in config.json)")
    return p


def _training_data(args, init_meta):
    """``(train, val, profile name, data source, label range)`` from ``--sim`` renders or ``--real-data``."""
    if args.sim:
        with open(os.path.join(args.sim, "meta.json")) as f:
            sim_meta = json.load(f)
        tr, va = load_sim(args.sim, "train"), load_sim(args.sim, "val")
        profile, source = sim_meta["profile"], {"kind": "rendered", "folder": os.path.abspath(args.sim), **sim_meta}
        rng = sim_meta["label_range"]
    else:
        splits = [real.read_split(args.real_data, s, CPU_NET.input_size, args.cache_dir) for s in ("train", "val")]
        tr, va = (s.as_training_set() for s in splits)
        profile = init_meta["profile"] if init_meta else "franka_tactip"
        source = {"kind": "real", "train": splits[0].folder, "val": splits[1].folder, "commit": args.data_commit}
        rng = real_label_range(tr["labels"])
        if init_meta:  # fine-tuned: the rendered range and the real one
            old = init_meta["label_range"]
            rng = {
                k: (
                    [min(old[k][0], rng[k][0]), max(old[k][1], rng[k][1])]
                    if isinstance(rng[k], list)
                    else max(old[k], rng[k])
                )
                for k in rng
            }
    return tr, va, profile, source, rng


def _train_cmd(args) -> dict:
    init_meta = None
    init = None
    if args.init:
        graphdef, state, init_meta = train.load_checkpoint(args.init)
        init = (graphdef, state)
    tr, va, profile, source, rng = _training_data(args, init_meta)
    t0 = time.time()
    graphdef, state, hist = train_network(tr, va, args.epochs, args.patience, args.seed, init, args.lr)
    val = train.evaluate(graphdef, state, va)
    prof = profiles.get(profile)
    meta = {
        "cnn_config": (CPU_NET if args.lr is None else CPU_NET.replace(learning_rate=args.lr)).to_dict(),
        "preprocess": {"kind": "adaptive", **prof.preprocess.to_dict()},
        "render": {
            f: (list(v) if isinstance(v, tuple) else v)
            for f in prof.render.__dataclass_fields__
            for v in [getattr(prof.render, f)]
        },
        "profile": profile,
        "label_convention": {"pivot_mm": prof.pivot_mm, "z_offset_mm": prof.z_offset_mm},
        "label_range": rng,
        "label_normalisation": {
            "names": list(cnn_mod.OUTPUT_NAMES),
            "mean": np.asarray(nnx.merge(graphdef, state).label_mean[...]).tolist(),
            "std": np.asarray(nnx.merge(graphdef, state).label_std[...]).tolist(),
        },
        "data": source,
        "init": os.path.abspath(args.init) if args.init else None,
        "val": {"mae": val["mae"], "rmse": val["rmse"], "n": int(len(va["labels"]))},
        "training": {
            "epochs_run": hist["epochs_run"],
            "best_epoch": hist["best_epoch"],
            "stopped": hist["stopped"],
            "train_s": time.time() - t0,
            "seed": args.seed,
            "monitor": hist["monitor"],
            "best_val_loss": hist["best_val_loss"],
            "history": {k: hist[k] for k in ("loss", "mse", "val_loss", "val_mse", "epoch_s")},
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "backend": jax.default_backend(),
            "jax": jax.__version__,
            "command": "python -m mjx_push.tactile.sim2real " + " ".join(sys.argv[1:]),
        },
    }
    train.save_checkpoint(args.out, state, meta, orbax=False, npz=True)
    print("val MAE: " + ", ".join(f"{k} {v:.4f}" for k, v in val["mae"].items()), flush=True)
    return meta


def main(argv=None):
    args = _parser().parse_args(argv)
    if args.command == "render":
        rand = domain.NO_RANDOMISATION if args.no_randomisation else domain.Randomisation()
        return render_sets(args.profile, args.out, args.n_train, args.n_val, args.seed, rand=rand)
    return _train_cmd(args)


if __name__ == "__main__":
    main()
