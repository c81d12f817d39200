"""A training run's report: the loss curves and ``report.md`` (test MAE beside the paper's), from ``config.json``."""

from __future__ import annotations

import datetime
import json
import os
import platform
import sys

import jax
import numpy as np
from flax import nnx

from mjx_push.tactile import cnn as cnn_mod
from mjx_push.tactile.checkpoint import npz_to_orbax

#: The paper's test MAE of its pose CNN (z mm, alpha deg, beta deg).
PAPER_TEST_MAE = (0.1, 0.39, 0.34)


def plot_curves(hist: dict, path: str) -> None:
    import matplotlib  # noqa: PLC0415 - matplotlib loads only for the plot

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - after choosing the Agg backend

    ep = np.arange(1, len(hist["loss"]) + 1)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(ep, hist["loss"], label="train loss (MSE + L1/L2)")
    ax.semilogy(ep, hist["val_loss"], label="validation loss")
    if "mse" in hist and "val_mse" in hist:
        ax.semilogy(ep, hist["mse"], ls="--", color="C0", alpha=0.6, label="train MSE (dropout on)")
        ax.semilogy(ep, hist["val_mse"], ls="--", color="C1", alpha=0.6, label="validation MSE")
    ax.axvline(hist["best_epoch"], color="k", ls=":", lw=1, label=f"best epoch {hist['best_epoch']}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (CNNConfig.loss_units)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(path: str, meta: dict) -> None:
    t = meta["training"]
    mae = meta["test"]["mae"]
    rmse = meta["test"]["rmse"]
    lines = [
        "# Tactile pose CNN: training report",
        "",
        f"- date: {t['date']}, machine: {t['machine']}, jax {t['jax']} ({t['backend']})",
        f"- config: {t['config_name']} ({meta['n_params']} parameters), seed {t['seed']}",
        f"- data: {t['n_train']} train / {t['n_val']} validation / {t['n_test']} held-back test images "
        f"(simulated flat-surface contacts, render {t['render_s']:.1f} s)",
        f"- epochs run: {t['epochs_run']} (best {t['best_epoch']}, stopped by {t['stopped']}), "
        f"training {t['train_s']:.1f} s",
        f"- best validation {t.get('monitor', 'val_loss')}: {t['best_val_loss']:.5f} "
        f"(loss units: {meta['cnn_config'].get('loss_units', 'standardized')})",
        f"- command: `{t['command']}`",
        "",
        "| output | test MAE | test RMSE | paper's test MAE |",
        "|---|---|---|---|",
    ]
    units = {"z_mm": "mm", "alpha_deg": "deg", "beta_deg": "deg"}
    for k, p in zip(cnn_mod.OUTPUT_NAMES, PAPER_TEST_MAE, strict=True):
        lines.append(f"| {k} | {mae[k]:.3f} {units[k]} | {rmse[k]:.3f} {units[k]} | {p} {units[k]} |")
    lines += ["", "![training curves](curves.png)", ""]
    with open(path, "w") as f:
        f.write("\n".join(lines))


def best_val_mse(meta: dict) -> float | None:
    """Validation MSE at the best epoch of a checkpoint's ``config.json`` (``None`` before any epoch)."""
    t = meta["training"]
    return t["history"]["val_mse"][t["best_epoch"] - 1] if t["best_epoch"] >= 1 else None


def finalize(directory: str) -> None:
    """Complete a run directory written elsewhere: Orbax ``state/`` from ``weights.npz`` if missing, curves, report."""
    with open(os.path.join(directory, "config.json")) as f:
        meta = json.load(f)
    if not os.path.isdir(os.path.join(directory, "state")):
        npz_to_orbax(directory)
    plot_curves(
        dict(meta["training"]["history"], best_epoch=meta["training"]["best_epoch"]),
        os.path.join(directory, "curves.png"),
    )
    write_report(os.path.join(directory, "report.md"), meta)


def run_meta(args, argv, cfg, pre_params, render_cfg, data_cfg, model, hist: dict, test: dict, render_s: float) -> dict:
    """``config.json`` of a ``train-tactile`` run: configs, label normalisation, test scores, training record."""
    return {
        "cnn_config": cfg.to_dict(),
        "preprocess": pre_params.to_dict(),
        "render": cfg_dict(render_cfg),
        "data": data_cfg.to_dict(),
        "label_normalisation": {
            "names": list(cnn_mod.OUTPUT_NAMES),
            "mean": np.asarray(model.label_mean[...]).tolist(),
            "std": np.asarray(model.label_std[...]).tolist(),
        },
        "n_params": cnn_mod.n_params(nnx.state(model, nnx.Param)),
        "test": {
            "mae": test["mae"],
            "rmse": test["rmse"],
            "paper_mae": dict(zip(cnn_mod.OUTPUT_NAMES, PAPER_TEST_MAE, strict=True)),
        },
        "training": {
            "config_name": args.config,
            "seed": args.seed,
            "n_train": args.n_train,
            "n_val": args.n_val,
            "n_test": args.n_test,
            "max_epochs": args.epochs,
            "patience": args.patience,
            "epochs_run": hist["epochs_run"],
            "best_epoch": hist["best_epoch"],
            "best_val_loss": hist["best_val_loss"],
            "monitor": hist["monitor"],
            "stopped": hist["stopped"],
            "train_s": hist["train_s"],
            "render_s": render_s,
            "history": {k: hist[k] for k in ("loss", "mse", "val_loss", "val_mse", "epoch_s")},
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
            "machine": machine(),
            "backend": jax.default_backend(),
            "jax": jax.__version__,
            "command": "python -m mjx_push.tactile.train " + " ".join(sys.argv[1:] if argv is None else argv),
        },
    }


def cfg_dict(c) -> dict:
    """A frozen config dataclass as JSON-ready fields (tuples as lists)."""
    return {f: (list(v) if isinstance(v, tuple) else v) for f in c.__dataclass_fields__ for v in [getattr(c, f)]}


def machine() -> str:
    """The first JAX device's kind, the host name and its CPU count, for the report."""
    dev = jax.devices()[0]
    kind = getattr(dev, "device_kind", str(dev))
    return f"{kind} ({platform.node() or 'host'}, {os.cpu_count()} CPUs)"
