"""``mjx-push eval-tactile``: score a pose CNN checkpoint on real TacTip images (the shear data set's format).

    mjx-push eval-tactile --checkpoint DIR --real-data PATH [--split test] [--plot FILE.png]

``PATH`` is a sensor folder holding ``train``/``val``/``test`` (or ``*_data``) split folders, or with
``--split none`` one split folder itself (:mod:`.real`). Labels outside the checkpoint's training range
(``config.json``'s ``label_range``, else its ``data`` box) are counted and left out of the scores, since
the network was never asked to reach them. Prints one JSON line per output: ``mae``, ``rmse`` and
``count`` (scored images), ``outside`` (this output's labels out of range), then writes a scatter plot
of predicted against true values (out-of-range images grey).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from mjx_push.tactile import cnn as cnn_mod
from mjx_push.tactile import real, train

UNITS = {"z_mm": "mm", "alpha_deg": "deg", "beta_deg": "deg"}
#: Data set column names beside the network's outputs, for the plot.
COLUMN = {"z_mm": "pose_z", "alpha_deg": "pose_Rx", "beta_deg": "pose_Ry"}


def label_range(meta: dict) -> dict:
    """A checkpoint's training range ``{output: [lo, hi], (tilt_deg)}``: its ``label_range``, else its data box."""
    if "label_range" in meta:
        return meta["label_range"]
    d = meta.get("data", {})
    keys = {"z_mm": "z_range_mm", "alpha_deg": "alpha_range_deg", "beta_deg": "beta_range_deg"}
    if not all(k in d for k in keys.values()):
        raise ValueError("checkpoint config.json: no label_range and no data ranges (z_range_mm, ...)")
    return {name: list(d[k]) for name, k in keys.items()}


def scores(pred: np.ndarray, labels: np.ndarray, inside: np.ndarray) -> dict:
    """``{output: {"mae", "rmse", "count"}}`` over the rows ``inside`` the range."""
    err = pred[inside] - labels[inside]
    n = int(inside.sum())
    out = {}
    for j, name in enumerate(cnn_mod.OUTPUT_NAMES):
        mae = float(np.abs(err[:, j]).mean()) if n else float("nan")
        rmse = float(np.sqrt((err[:, j] ** 2).mean())) if n else float("nan")
        out[name] = {"mae": mae, "rmse": rmse, "count": n}
    return out


def evaluate(graphdef, state, meta: dict, split: real.RealSplit) -> dict:
    """Predictions, the in-range mask, out-of-range counts and the scores of a checkpoint on a split."""
    pred = train.evaluate(graphdef, state, split.as_training_set())["pred"]
    inside, outside = real.in_range(split.labels, label_range(meta))
    return {"pred": pred, "inside": inside, "outside": outside, "scores": scores(pred, split.labels, inside)}


def plot(path: str, labels: np.ndarray, pred: np.ndarray, inside: np.ndarray, title: str) -> None:
    """Predicted against true, one panel per output; out-of-range images grey."""
    import matplotlib  # noqa: PLC0415 - matplotlib loads only for the plot

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - after choosing the Agg backend

    fig, axs = plt.subplots(1, 3, figsize=(12, 4.2))
    for j, (ax, name) in enumerate(zip(axs, cnn_mod.OUTPUT_NAMES, strict=True)):
        t, p = labels[:, j], pred[:, j]
        ax.scatter(t[~inside], p[~inside], s=3, c="0.7", label="outside training range")
        ax.scatter(t[inside], p[inside], s=3, c="C0", alpha=0.6, label="scored")
        lo, hi = float(min(t.min(), p.min())), float(max(t.max(), p.max()))
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        mae = np.abs(p[inside] - t[inside]).mean() if inside.any() else float("nan")
        ax.set_title(f"{name}: MAE {mae:.3g} {UNITS[name]}")
        ax.set_xlabel(f"true {COLUMN[name]} ({UNITS[name]})")
        ax.set_ylabel(f"predicted ({UNITS[name]})")
        ax.set_aspect("equal", "datalim")
    axs[0].legend(loc="upper left", fontsize=7, markerscale=3)
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parser():
    p = argparse.ArgumentParser(prog="mjx-push eval-tactile", description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", required=True, help="checkpoint folder (config.json + state/ or weights.npz)")
    p.add_argument("--real-data", required=True, help="sensor folder with split folders, or one split folder")
    p.add_argument(
        "--split",
        default="test",
        choices=[*real.SPLIT_DIRS, "none"],
        help="split folder under --real-data (none: --real-data is the split folder)",
    )
    p.add_argument("--plot", default=None, help="scatter plot PNG (default: eval_<sensor>_<split>.png here)")
    p.add_argument("--cache-dir", default=None, help="keep the resized images here as .npz for the next call")
    return p


def main(argv=None) -> int:
    """The ``mjx-push eval-tactile`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        graphdef, state, meta = train.load_checkpoint(args.checkpoint)
        size = int(meta["cnn_config"]["input_size"])
        split = real.read_split(args.real_data, None if args.split == "none" else args.split, size, args.cache_dir)
        res = evaluate(graphdef, state, meta, split)
    except (FileNotFoundError, ValueError) as e:
        print(f"mjx-push eval-tactile: error: {e}", file=sys.stderr)
        return 2
    for name, s in res["scores"].items():
        print(
            json.dumps(
                {
                    "output": name,
                    "column": COLUMN[name],
                    "unit": UNITS[name],
                    **s,
                    "outside": res["outside"][name],
                    "total": len(split.labels),
                    "data": split.folder,
                    "checkpoint": os.path.abspath(args.checkpoint),
                }
            ),
            flush=True,
        )
    if "tilt_deg" in res["outside"]:
        print(json.dumps({"outside_tilt": res["outside"]["tilt_deg"], "total": len(split.labels)}), flush=True)
    parts = split.folder.rstrip(os.sep).split(os.sep)
    path = args.plot or f"eval_{parts[-3] if len(parts) >= 3 else 'data'}_{parts[-1]}.png"
    plot(
        path,
        split.labels,
        res["pred"],
        res["inside"],
        f"{os.path.basename(os.path.abspath(args.checkpoint))} on {os.sep.join(parts[-3:])}",
    )
    print(f"wrote {path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
