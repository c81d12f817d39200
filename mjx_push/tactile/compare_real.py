"""Rendered against real TacTip images at the same label: marker positions and displacement fields.

    python -m mjx_push.tactile.compare_real --data SENSOR_DIR --split val --n 100 --figure docs/img/x.png

For each chosen real image the profile renders a frame at the image's label (pose, shear and twist
through the profile's label convention), both binary images are tracked from the same rest layout
(:func:`.markers.track`), and the script reports, over the markers found in both: the median distance
between real and rendered marker positions, the RMS difference of their displacement fields against
the RMS of the real field itself (what "no deformation" would leave), and the cosine between the
fields. Prints one JSON line with those numbers; the figure shows three labels (real image, rendered
image, marker positions, displacement fields).
"""

from __future__ import annotations

import argparse
import json
import sys

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push.tactile import adaptive, markers, profiles, real
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import render as rnd

#: Displacement arrows are drawn this many times longer than they are.
ARROW_GAIN = 3.0


def rest_layout(profile: profiles.SensorProfile) -> np.ndarray:
    """The profile's rest marker centres ``(M, 2)`` in the binary image's pixels (no contact)."""
    cfg = profile.render
    c, _ = rnd.render_markers(
        cfg, ds.flat_contact_transform(jnp.array([-5.0, 0.0, 0.0]), cfg.tip_radius_mm), ds.flat_surface(), jnp.zeros(2)
    )
    x0, y0 = profile.preprocess.bbox[:2]
    return np.asarray(c) - np.array([x0, y0])


def render_binary_fn(profile: profiles.SensorProfile):
    """Jitted ``(label6, key) -> binary image`` (float 0/1, the crop's shape) of the profile."""
    flat = ds.flat_surface()

    def one(label6, key):
        contact = profile.to_contact(label6[:3])
        shear, twist = profile.sensor_shear(label6[3:5], label6[5])
        T = ds.flat_contact_transform(contact, profile.render.tip_radius_mm)
        frame = rnd.render(profile.render, T, flat, shear, key, twist)
        return adaptive.binary_jax(frame, profile.preprocess)

    return jax.jit(one)


def field_stats(rest, real_pos, sim_pos) -> dict:
    """Marker distance and field agreement over the markers tracked in both images."""
    ok = ~(np.isnan(real_pos[:, 0]) | np.isnan(sim_pos[:, 0]))
    u, v = real_pos[ok] - rest[ok], sim_pos[ok] - rest[ok]
    return {
        "markers": int(ok.sum()),
        "median_dist_px": float(np.median(np.hypot(*(u - v).T))),
        "rms_diff_px": float(np.sqrt(np.mean(np.sum((u - v) ** 2, -1)))),
        "rms_real_px": float(np.sqrt(np.mean(np.sum(u**2, -1)))),
        "cosine": float(np.sum(u * v) / np.sqrt(np.sum(u * u) * np.sum(v * v) + 1e-12)),
    }


def compare(profile, split: real.RealSplit, rows, seed: int = 0):
    """Per image: the real and rendered binary images, tracked positions and :func:`field_stats`."""
    rest = rest_layout(profile)
    pitch = float(np.hypot(*(rest[1] - rest[0])))
    fn = render_binary_fn(profile)
    out = []
    for k, i in enumerate(rows):
        img = real.load_image(split.folder, split.names[i], i + 1, split.params.crop_shape)
        label6 = np.r_[split.labels[i], split.shear[i]].astype(np.float32)
        sim = (np.asarray(fn(jnp.asarray(label6), jax.random.PRNGKey(seed + k))) * 255).astype(np.uint8)
        rp, sp = markers.track(rest, img, pitch), markers.track(rest, sim, pitch)
        out.append(
            {
                "row": int(i),
                "label": label6.tolist(),
                "real": img,
                "sim": sim,
                "real_pos": rp,
                "sim_pos": sp,
                **field_stats(rest, rp, sp),
            }
        )
    return rest, out


def summary(items) -> dict:
    """Medians over the compared images."""
    keys = ("median_dist_px", "rms_diff_px", "rms_real_px", "cosine")
    return {"images": len(items), **{k: float(np.median([it[k] for it in items])) for k in keys}}


def figure(path: str, rest, items, title: str) -> None:
    """Three labels: real and rendered images, tracked markers, displacement fields (x ``ARROW_GAIN``)."""
    import matplotlib  # noqa: PLC0415 - matplotlib loads only for the figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415 - after choosing the Agg backend

    fig, axs = plt.subplots(len(items), 4, figsize=(15, 3.9 * len(items)))
    for row, it in zip(np.atleast_2d(axs), items, strict=True):
        z, rx, ry, sx, sy, rz = it["label"]
        row[0].imshow(it["real"], cmap="gray")
        row[0].set_title(
            f"real: z {z:.1f} mm, Rx {rx:.0f}, Ry {ry:.0f} deg\nshear ({sx:.1f}, {sy:.1f}) mm, Rz {rz:.1f} deg",
            fontsize=8,
        )
        row[1].imshow(it["sim"], cmap="gray")
        row[1].set_title("rendered at the same label", fontsize=8)
        row[2].plot(*it["real_pos"].T, "o", ms=2.5, mfc="none", c="C0", label="real")
        row[2].plot(*it["sim_pos"].T, "x", ms=2.5, c="C3", label="rendered")
        row[2].set_title(f"marker positions: median distance {it['median_dist_px']:.1f} px", fontsize=8)
        row[2].legend(fontsize=7, loc="upper right")
        for pos, c, name in ((it["real_pos"], "C0", "real"), (it["sim_pos"], "C3", "rendered")):
            d = (pos - rest) * ARROW_GAIN
            row[3].quiver(
                rest[:, 0],
                rest[:, 1],
                d[:, 0],
                d[:, 1],
                color=c,
                angles="xy",
                scale_units="xy",
                scale=1,
                width=0.003,
                label=name,
            )
        row[3].set_title(
            f"displacement x{ARROW_GAIN:.0f}: RMS real {it['rms_real_px']:.1f} px, "
            f"difference {it['rms_diff_px']:.1f} px, cos {it['cosine']:.2f}",
            fontsize=8,
        )
        row[3].legend(fontsize=7, loc="upper right")
        h, w = it["real"].shape
        for ax in row:
            ax.set_xlim(0, w)
            ax.set_ylim(h, 0)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _pick(split: real.RealSplit, n: int, seed: int) -> np.ndarray:
    return np.sort(np.random.default_rng(seed).choice(len(split.names), min(n, len(split.names)), replace=False))


def _examples(split: real.RealSplit) -> list[int]:
    """Three rows for the figure: shallow, middle and deep presses, each with a moderate tilt and shear."""
    lab, sh = split.labels, split.shear
    tilt, shear = np.hypot(lab[:, 1], lab[:, 2]), np.hypot(sh[:, 0], sh[:, 1])
    out = []
    for z in (1.5, 3.5, 5.5):
        score = np.abs(lab[:, 0] - z) + np.abs(tilt - 12.0) / 10.0 + np.abs(shear - 2.0) / 2.0
        out.append(int(np.argmin(score)))
    return out


def main(argv=None) -> dict:
    p = argparse.ArgumentParser(prog="python -m mjx_push.tactile.compare_real", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, help="sensor folder of the shear data set")
    p.add_argument("--split", default="val", choices=sorted(real.SPLIT_DIRS))
    p.add_argument("--profile", default="franka_tactip", choices=sorted(profiles.PROFILES))
    p.add_argument("--n", type=int, default=100, help="images compared (random, seeded)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--figure", default=None, help="PNG of three example labels")
    args = p.parse_args(argv)
    profile = profiles.get(args.profile)
    split = real.read_labels(args.data, args.split)
    folder = split.folder
    _, items = compare(profile, split, _pick(split, args.n, args.seed), args.seed)
    res = {"profile": args.profile, "data": folder, **summary(items)}
    print(json.dumps(res), flush=True)
    if args.figure:
        rest, ex = compare(profile, split, _examples(split), args.seed)
        figure(
            args.figure,
            rest,
            ex,
            f"{args.profile} against {folder.split('data' + '/')[-1]} "
            f"(median over {res['images']} images: marker distance "
            f"{res['median_dist_px']:.1f} px, field RMS {res['rms_diff_px']:.1f} of "
            f"{res['rms_real_px']:.1f} px)",
        )
    return res


if __name__ == "__main__":
    sys.exit(0 if main() else 1)
