"""Documentation figures of the tactile subsystem (``python -m mjx_push.tactile.figures --out docs/img``)."""

from __future__ import annotations

import argparse
import os
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from mjx_push import contact
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd


def example_objects():
    """Flat face, straight edge (object on the sensor's -x side) and corner, all touched at the same label."""

    def box(x0, x1, y0, y1):
        return SimpleNamespace(vertices_mm=[(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z_min_mm=-50.0, z_max_mm=0.0)

    return {
        "flat face": ds.flat_surface(),
        "edge": contact.prism_set([box(-150, 0, -150, 150)]),
        "corner": contact.prism_set([box(-150, 0, -150, 0)]),
    }


def examples_figure(path: str, label=(4.0, 5.0, -3.0), seed: int = 7) -> None:
    """Raw frames, marker displacements and preprocessed images for a flat face, an edge and a corner."""
    cfg, pp = rnd.RenderConfig(), pre.PreprocessParams()
    T = ds.flat_contact_transform(jnp.asarray(label, jnp.float32))
    rest = np.asarray(rnd.project(cfg, jnp.asarray(rnd.marker_rest_positions(cfg), jnp.float32)))
    objs = example_objects()
    fig, axes = plt.subplots(3, len(objs), figsize=(4.2 * len(objs), 10.5))
    x0, y0, x1, y1 = pp.crop
    for j, (name, prisms) in enumerate(objs.items()):
        pose, _ = contact.contact_pose(T, jnp.eye(4), prisms)
        frame = np.asarray(rnd.render(cfg, T, prisms, jnp.zeros(2), jax.random.key(seed)))
        c, _ = rnd.render_markers(cfg, T, prisms, jnp.zeros(2))
        c = np.asarray(c)
        ax = axes[0, j]
        ax.imshow(frame, cmap="gray", vmin=0, vmax=255)
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="tab:orange", lw=1, ls="--"))
        p = np.asarray(pose)
        ax.set_title(f"{name}: label z={p[2]:.2f} mm, a={p[3]:.1f}, b={p[4]:.1f} deg", fontsize=9)
        ax.axis("off")
        ax = axes[1, j]
        ax.imshow(frame[y0:y1, x0:x1], cmap="gray", vmin=0, vmax=255, extent=(x0, x1, y1, y0))
        ax.quiver(
            rest[:, 0],
            rest[:, 1],
            3 * (c[:, 0] - rest[:, 0]),
            3 * (c[:, 1] - rest[:, 1]),
            color="tab:red",
            angles="xy",
            scale_units="xy",
            scale=1,
            width=0.004,
        )
        ax.set_title("marker displacement from rest (x3)", fontsize=9)
        ax.axis("off")
        ax = axes[2, j]
        ax.imshow(np.asarray(pre.preprocess_jax(frame, pp)), cmap="gray", vmin=0, vmax=1)
        ax.set_title(f"preprocessed {pp.size}x{pp.size} (threshold {pp.threshold:g})", fontsize=9)
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--out", default="docs/img")
    a = p.parse_args(argv)
    os.makedirs(a.out, exist_ok=True)
    examples_figure(os.path.join(a.out, "tactile_examples.png"))


if __name__ == "__main__":
    main()
