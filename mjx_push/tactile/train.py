"""Train the pose CNN on simulated flat-surface contacts, as in Section III.D; checkpoints with Orbax.

Adam (lr 1e-4, Keras-style inverse-time decay ``lr / (1 + 1e-6 * iteration)``)
on the MSE of standardised targets plus the L1/L2 penalty of the dense
kernels, dropout on the dense layers, batch 16, up to 100 epochs with early
stopping after 10 epochs without a better validation loss, keeping the best
weights. Each epoch is one jitted ``lax.scan`` over its batches.

CLI (``mjx-push train-tactile`` calls :func:`main`)::

    python -m mjx_push.tactile.train --out runs/tactile --config default \\
        --n-train 2000 --n-val 2000 --n-test 2000 --epochs 100 --patience 10 --seed 0

writes ``DIR/{train,val,test}.npz`` (unless ``--no-save-data``), the best
weights as an Orbax checkpoint ``DIR/state/`` (or ``DIR/weights.npz`` with
``--npz`` or where Orbax is missing), ``DIR/config.json`` (CNN config,
preprocessing, render config, label normalisation, training metadata),
``DIR/report.md`` (held-back test MAE per output) and ``DIR/curves.png``.
:func:`load_checkpoint` reads either form back.
"""

from __future__ import annotations

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import nnx
from tqdm.auto import tqdm

from mjx_push.tactile import cnn as cnn_mod
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd
from mjx_push.tactile.checkpoint import load_checkpoint as load_checkpoint
from mjx_push.tactile.checkpoint import npz_to_orbax as npz_to_orbax
from mjx_push.tactile.checkpoint import save_checkpoint
from mjx_push.tactile.train_report import PAPER_TEST_MAE as PAPER_TEST_MAE
from mjx_push.tactile.train_report import best_val_mse as best_val_mse
from mjx_push.tactile.train_report import cfg_dict, plot_curves, run_meta, write_report
from mjx_push.tactile.train_report import finalize as finalize

EVAL_BATCH = 100
MONITORS = ("val_loss", "val_mse")


# --- optimisation -------------------------------------------------------------------


def keras_inverse_time_decay(lr: float, decay: float):
    """``lr / (1 + decay * iteration)``: the schedule of Keras' legacy ``Adam(decay=...)``."""
    return lambda count: lr / (1.0 + decay * count)


def make_optimizer(cfg: cnn_mod.CNNConfig):
    """Adam with the Keras-style decay and epsilon."""
    return optax.adam(keras_inverse_time_decay(cfg.learning_rate, cfg.lr_decay), eps=cfg.adam_eps)


def regularization(model: cnn_mod.PoseCNN):
    """``l1 * sum|W| + l2 * sum W^2`` over the dense kernels (Keras kernel_regularizer)."""
    ks = model.dense_kernels()
    l1 = sum(jnp.sum(jnp.abs(k)) for k in ks)
    l2 = sum(jnp.sum(k * k) for k in ks)
    return model.cfg.l1 * l1 + model.cfg.l2 * l2


def make_steps(graphdef, cfg: cnn_mod.CNNConfig, optimizer):
    """``train_epoch`` (shuffled batches: one jitted scan, or on a CPU a loop of jitted steps) and the jitted
    ``eval_batch`` for one graph."""

    def scale(model):  # per-output factor of the loss: 1 (standardised) or the label std (mm, deg)
        return model.label_std[...] if cfg.loss_units == "physical" else jnp.ones(3, jnp.float32)

    def loss_fn(params, rest, x, y, key):
        model = nnx.merge(graphdef, params, rest)
        pred = model.standardized(x, deterministic=False, rngs=nnx.Rngs(dropout=key))
        mse = jnp.mean(((pred - y) * scale(model)) ** 2)
        return mse + regularization(model), mse

    def step(carry, batch):
        params, opt_state, rest = carry
        x, y, key = batch
        (loss, mse), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, rest, x, y, key)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        params = optax.apply_updates(params, updates)
        return (params, opt_state, rest), (loss, mse)

    def batches(key, n):
        nb = n // cfg.batch_size
        k_perm, k_drop = jax.random.split(key)
        idx = jax.random.permutation(k_perm, n)[: nb * cfg.batch_size].reshape(nb, cfg.batch_size)
        return idx, jax.random.split(k_drop, nb)

    @jax.jit
    def scan_epoch(params, opt_state, rest, images_u8, labels_std, key):
        idx, keys = batches(key, images_u8.shape[0])
        x = images_u8[idx].astype(jnp.float32) / 255.0
        (params, opt_state, rest), (loss, mse) = jax.lax.scan(
            step, (params, opt_state, rest), (x, labels_std[idx], keys)
        )
        return params, opt_state, jnp.mean(loss), jnp.mean(mse)

    one_step = jax.jit(lambda carry, x_u8, y, key: step(carry, (x_u8.astype(jnp.float32) / 255.0, y, key)))

    def loop_epoch(params, opt_state, rest, images_u8, labels_std, key):
        # XLA's CPU backend runs convolutions inside a scan several times slower than as their own programs.
        idx, keys = batches(key, images_u8.shape[0])
        carry, losses = (params, opt_state, rest), []
        for b in range(idx.shape[0]):
            carry, lm = one_step(carry, images_u8[idx[b]], labels_std[idx[b]], keys[b])
            losses.append(lm)
        loss, mse = jnp.mean(jnp.asarray(losses), 0)
        return carry[0], carry[1], loss, mse

    train_epoch = loop_epoch if jax.default_backend() == "cpu" else scan_epoch

    @jax.jit
    def eval_batch(params, rest, images_u8, labels_std, mask):
        model = nnx.merge(graphdef, params, rest)
        pred = model.standardized(images_u8.astype(jnp.float32) / 255.0)
        se = jnp.sum(jnp.mean(((pred - labels_std) * scale(model)) ** 2, -1) * mask)
        return se, regularization(model), pred * model.label_std[...] + model.label_mean[...]

    return train_epoch, eval_batch


def _batched_eval(eval_batch, params, rest, images_u8, labels_std):
    """MSE (in the loss units), penalty and physical predictions over a whole split, in fixed-size batches."""
    n = len(images_u8)
    b = min(EVAL_BATCH, n)
    se, preds, reg = 0.0, [], 0.0
    for i in range(0, n, b):
        j = min(i + b, n)
        pad = b - (j - i)
        x = np.concatenate([images_u8[i:j], np.repeat(images_u8[j - 1 : j], pad, 0)])
        y = np.concatenate([labels_std[i:j], np.repeat(labels_std[j - 1 : j], pad, 0)])
        m = np.r_[np.ones(j - i), np.zeros(pad)].astype(np.float32)
        s, reg, p = eval_batch(params, rest, jnp.asarray(x), jnp.asarray(y), jnp.asarray(m))
        se += float(s)
        preds.append(np.asarray(p)[: j - i])
    return se / n, float(reg), np.concatenate(preds)


def _check_fit_inputs(cfg: cnn_mod.CNNConfig, train: dict, monitor: str) -> None:
    if monitor not in MONITORS:
        raise ValueError(f"monitor={monitor!r}: must be one of {MONITORS}")
    S = train["images"].shape[-1]
    if S != cfg.input_size:
        raise ValueError(f"images are {S} x {S}, but CNNConfig.input_size={cfg.input_size}")
    if len(train["images"]) < cfg.batch_size:
        raise ValueError(f"{len(train['images'])} training images: fewer than CNNConfig.batch_size={cfg.batch_size}")


def _initial_model(cfg: cnn_mod.CNNConfig, train: dict, seed: int, init):
    """``(model, label mean, label std)``: a new network normalised to ``train``'s labels, or ``init``'s."""
    if init is None:
        mean = np.asarray(train["labels"], np.float64).mean(0)
        std = np.asarray(train["labels"], np.float64).std(0)
        std = np.where(std > 0, std, 1.0)
        return cnn_mod.create(cfg, seed, label_mean=mean, label_std=std), mean, std
    model = nnx.merge(*init)
    model.cfg = cfg  # the fine-tuning's hyperparameters (the architecture must match)
    return model, np.asarray(model.label_mean[...]), np.asarray(model.label_std[...])


def _epochs(steps, params, opt_state, rest, data, seed, epochs, patience, time_limit_s, progress, log, monitor):
    """The epoch loop with early stopping; returns ``(history, best params, best value, best epoch, stopped)``."""
    train_epoch, eval_batch = steps
    xs, ys, val_images, val_std = data
    key = jax.random.key(seed + 1)
    hist = {"loss": [], "mse": [], "val_loss": [], "val_mse": [], "epoch_s": []}
    best, best_val, best_epoch, wait, stopped = None, np.inf, -1, 0, "epochs"
    t_start = time.time()
    bar = tqdm(total=epochs, desc="train", unit="epoch") if progress else None
    for epoch in range(epochs):
        t0 = time.time()
        key, k = jax.random.split(key)
        params, opt_state, loss, mse = train_epoch(params, opt_state, rest, xs, ys, k)
        val_mse, reg, _ = _batched_eval(eval_batch, params, rest, val_images, val_std)
        val_loss = val_mse + reg
        for name, v in (("loss", loss), ("mse", mse), ("val_loss", val_loss), ("val_mse", val_mse)):
            hist[name].append(float(v))
        hist["epoch_s"].append(time.time() - t0)
        watched = val_loss if monitor == "val_loss" else val_mse
        if watched < best_val:
            best_val, best_epoch, wait = watched, epoch, 0
            best = jax.tree_util.tree_map(lambda a: np.asarray(a), params)
        else:
            wait += 1
        if bar is not None:
            bar.set_postfix(loss=f"{float(loss):.4f}", val=f"{val_loss:.4f}", best=f"{best_val:.4f}@{best_epoch + 1}")
            bar.update(1)
        elif log is not None:
            log(f"epoch {epoch + 1}: loss {float(loss):.4f} val {val_loss:.4f} ({time.time() - t0:.1f} s)")
        if wait >= patience:
            stopped = "patience"
            break
        if time_limit_s is not None and time.time() - t_start > time_limit_s and epoch < epochs - 1:
            stopped = "time_limit"
            break
    if bar is not None:
        bar.close()
    hist["train_s"] = time.time() - t_start
    return hist, best, best_val, best_epoch, stopped


def fit(
    cfg: cnn_mod.CNNConfig,
    train: dict,
    val: dict,
    epochs: int = 100,
    patience: int = 10,
    seed: int = 0,
    time_limit_s: float | None = None,
    progress: bool = True,
    log=print,
    monitor: str = "val_loss",
    init=None,
):
    """Train from a random initialisation (or from ``init = (graphdef, state)``, keeping its label
    normalisation: fine-tuning); returns ``(graphdef, best_state, history)``.

    ``train`` / ``val``: dicts with ``images`` uint8 ``(N, S, S)`` and ``labels``
    ``(N, 3)``. The label mean/std of the training set go into the model.
    ``history``: per-epoch ``loss`` (train MSE + penalty), ``mse``,
    ``val_loss`` (MSE + penalty, as Keras reports it), ``val_mse``, plus
    ``best_epoch``, ``stopped`` (``"patience" | "epochs" | "time_limit"``).
    ``monitor``: what early stopping and the best-weights choice watch:
    ``"val_loss"`` (MSE + penalty, Keras' ``val_loss``) or ``"val_mse"``.
    Losses are in ``cfg.loss_units``.
    """
    _check_fit_inputs(cfg, train, monitor)
    model, mean, std = _initial_model(cfg, train, seed, init)
    graphdef, params, rest = nnx.split(model, nnx.Param, ...)
    optimizer = make_optimizer(cfg)
    opt_state = optimizer.init(params)
    steps = make_steps(graphdef, cfg, optimizer)
    data = (
        jnp.asarray(train["images"]),
        jnp.asarray(((train["labels"] - mean) / std).astype(np.float32)),
        val["images"],
        ((val["labels"] - mean) / std).astype(np.float32),
    )
    hist, best, best_val, best_epoch, stopped = _epochs(
        steps, params, opt_state, rest, data, seed, epochs, patience, time_limit_s, progress, log, monitor
    )
    train_s = hist.pop("train_s")
    hist.update(
        best_epoch=best_epoch + 1,
        best_val_loss=float(best_val),
        monitor=monitor,
        epochs_run=len(hist["loss"]),
        stopped=stopped,
        train_s=train_s,
    )
    best_model = nnx.merge(graphdef, jax.tree_util.tree_map(jnp.asarray, best), rest)
    graphdef, state = nnx.split(best_model)
    return graphdef, state, hist


def evaluate(graphdef, state, data: dict, batch: int = EVAL_BATCH) -> dict:
    """Predictions and MAE per output (z mm, alpha deg, beta deg) on a split of uint8 images."""
    fn = jax.jit(lambda s, x: cnn_mod.predict(graphdef, s, x.astype(jnp.float32) / 255.0))
    imgs = data["images"]
    n = len(imgs)
    b = min(batch, n)
    preds = []
    for i in range(0, n, b):
        j = min(i + b, n)
        x = np.concatenate([imgs[i:j], np.repeat(imgs[j - 1 : j], b - (j - i), 0)])
        preds.append(np.asarray(fn(state, jnp.asarray(x)))[: j - i])
    pred = np.concatenate(preds)
    err = pred - np.asarray(data["labels"])
    mae = np.abs(err).mean(0)
    return {
        "pred": pred,
        "mae": {k: float(v) for k, v in zip(cnn_mod.OUTPUT_NAMES, mae, strict=True)},
        "rmse": {k: float(v) for k, v in zip(cnn_mod.OUTPUT_NAMES, np.sqrt((err**2).mean(0)), strict=True)},
    }


# --- CLI ----------------------------------------------------------------------------


def _parser():
    p = argparse.ArgumentParser(prog="mjx-push train-tactile", description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, help="output directory (checkpoint, data, report)")
    p.add_argument(
        "--config",
        choices=("default", "small"),
        default="default",
        help="CNN: 'default' = the paper's Table 2 (128 x 128), 'small' = tiny CPU net (64 x 64)",
    )
    p.add_argument("--n-train", type=int, default=2000)
    p.add_argument("--n-val", type=int, default=2000)
    p.add_argument("--n-test", type=int, default=2000)
    p.add_argument("--epochs", type=int, default=100)
    p.add_argument("--patience", type=int, default=10)
    p.add_argument("--seed", type=int, default=0, help="seeds the Sobol scrambles, offsets, nuisance, init, dropout")
    p.add_argument(
        "--loss-units",
        choices=cnn_mod.LOSS_UNITS,
        default="standardized",
        help="MSE of standardised outputs (shipped checkpoint) or of the pose in mm / deg",
    )
    p.add_argument(
        "--monitor",
        choices=MONITORS,
        default="val_loss",
        help="early stopping on Keras-style val_loss (MSE + L1/L2) or on the validation MSE alone",
    )
    p.add_argument("--data", default=None, help="directory with train/val/test.npz to reuse instead of rendering")
    p.add_argument("--samples", default=None, help=".npz of precomputed labels/shears (dataset.save_samples)")
    p.add_argument("--time-limit-s", type=float, default=None, help="stop training (keeping the best) after this")
    p.add_argument("--npz", action="store_true", help="also write weights.npz next to the Orbax checkpoint")
    p.add_argument("--no-orbax", action="store_true", help="write weights.npz only")
    p.add_argument("--no-save-data", action="store_true", help="do not write the rendered splits")
    p.add_argument("--no-progress", action="store_true", help="plain log lines instead of a tqdm bar")
    return p


def _splits(args, cfg, render_cfg, pre_params, data_cfg):
    """The train/val/test splits, read from ``--data`` or rendered (and saved); returns ``(splits, render seconds,
    the preprocessing they had)``."""
    n = {"train": args.n_train, "val": args.n_val, "test": args.n_test}
    splits, render_s = {}, 0.0
    for split in ds.SPLITS:
        path = os.path.join(args.data or args.out, f"{split}.npz")
        if args.data is not None:
            splits[split] = ds.load_split(path)
            if len(splits[split]["images"]) < n[split]:
                raise SystemExit(f"{path}: {len(splits[split]['images'])} images, fewer than --n-{split}={n[split]}")
            splits[split] = {k: (v[: n[split]] if isinstance(v, np.ndarray) else v) for k, v in splits[split].items()}
            if "preprocess" in splits[split]["meta"]:  # e.g. collect-tactile's real images: record their preprocessing
                pre_params = pre.PreprocessParams.from_dict(splits[split]["meta"]["preprocess"])
                if pre_params.size != cfg.input_size:
                    raise SystemExit(
                        f"{path}: images preprocessed to {pre_params.size} px, but --config "
                        f"{args.config} takes {cfg.input_size} px"
                    )
            continue
        samples = ds.load_samples(args.samples, split) if args.samples else None
        splits[split] = ds.make_split(
            n[split], args.seed, split, render_cfg, pre_params, data_cfg, samples, progress=not args.no_progress
        )
        render_s += splits[split]["render_s"]
        print(f"rendered {split}: {n[split]} images in {splits[split]['render_s']:.1f} s", flush=True)
        if not args.no_save_data:
            ds.save_split(
                path,
                splits[split],
                {
                    "seed": args.seed,
                    "split": split,
                    "render": cfg_dict(render_cfg),
                    "preprocess": pre_params.to_dict(),
                },
            )
    return splits, render_s, pre_params


def main(argv=None) -> dict:
    """``mjx-push train-tactile``: render the three splits, train, test, checkpoint, report. Returns ``meta``."""
    args = _parser().parse_args(argv)
    for name in ("n_train", "n_val", "n_test", "epochs", "patience"):
        if getattr(args, name) < 1:
            raise SystemExit(f"--{name.replace('_', '-')}={getattr(args, name)}: must be >= 1")
    cfg = cnn_mod.CNNConfig.small() if args.config == "small" else cnn_mod.CNNConfig.default()
    cfg = cfg.replace(loss_units=args.loss_units)
    render_cfg = rnd.RenderConfig()
    pre_params = pre.PreprocessParams(size=cfg.input_size)
    data_cfg = ds.DataConfig()
    os.makedirs(args.out, exist_ok=True)
    splits, render_s, pre_params = _splits(args, cfg, render_cfg, pre_params, data_cfg)
    graphdef, state, hist = fit(
        cfg,
        splits["train"],
        splits["val"],
        args.epochs,
        args.patience,
        args.seed,
        args.time_limit_s,
        progress=not args.no_progress,
        monitor=args.monitor,
    )
    test = evaluate(graphdef, state, splits["test"])
    model = nnx.merge(graphdef, state)
    meta = run_meta(args, argv, cfg, pre_params, render_cfg, data_cfg, model, hist, test, render_s)
    save_checkpoint(args.out, state, meta, orbax=not args.no_orbax, npz=args.npz or args.no_orbax)
    try:
        plot_curves(hist, os.path.join(args.out, "curves.png"))
    except ImportError as e:  # matplotlib missing (e.g. a bare GPU image): plot later from config.json
        print(f"curves.png not written ({e}); plot_curves(meta['training']['history'] | best_epoch) later")
    write_report(os.path.join(args.out, "report.md"), meta)
    print("test MAE: " + ", ".join(f"{k} {v:.4f}" for k, v in test["mae"].items()), flush=True)
    return meta


if __name__ == "__main__":
    main()
