"""Fit a renderer profile to real TacTip images of the shear data set (marker layout, camera, skin, labels).

Three steps, each on the training split only:

1. :func:`fit_rest`: the markers of the least-pressed images (``pose_z`` near its minimum) pooled
   and fitted by a ring model: ring ``k`` of ``6 k`` markers at the polar angle ``k * pitch``, seen
   by a pinhole ``distance_ratio`` pin-tip radii behind the tip centre (centre, focal length, ratio,
   pitch and the rings' spoke azimuth; robust least squares on the distance to the nearest blob).
2. :func:`track_split`: every chosen image's markers tracked from that rest layout
   (:func:`~.markers.track`), i.e. a displacement field per image at its label.
3. :func:`fit_skin`: for a tip radius, pin length and camera roll (static: a grid), the traced skin
   response (:class:`~.render_config.Skin`) and the label mapping (pivot and zero of ``z``, shear
   rotation, twist scale) minimising the robust mean distance between rendered and tracked markers
   over all images, by L-BFGS on JAX gradients.

CLI: ``python -m mjx_push.tactile.fit_profile --data SENSOR_DIR --out DIR`` writes ``DIR/fit.json``.
Set ``OPENBLAS_NUM_THREADS=1`` on a small machine: the registration's solves are many and small.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import least_squares, minimize
from scipy.spatial import cKDTree

from mjx_push.tactile import dataset as ds
from mjx_push.tactile import layout, markers, profiles, real
from mjx_push.tactile import render as rnd

#: The label mapping's parameters fitted beside the skin (profiles.SensorProfile's fields).
MAPPING = ("pivot_mm", "z_offset_mm", "shear_rotation_deg", "twist_scale")
#: Box bounds of the fitted values: (lo, hi).
BOUNDS = {
    "conform_sigma_mm": (0.5, 6.0),
    "bulge_sigma_mm": (1.0, 20.0),
    "bulge_gain_mm": (0.0, 30.0),
    "indent_axial": (0.0, 1.0),
    "shear_limit_mm": (0.1, 6.0),
    "twist_limit_deg": (0.05, 10.0),
    "stick_sigma_mm": (0.5, 25.0),
    "stick_gain": (0.2, 20.0),
    "pin_length_mm": (0.0, 6.0),
    "pivot_mm": (-10.0, 30.0),
    "z_offset_mm": (-2.0, 2.0),
    "shear_rotation_deg": (-360.0, 360.0),
    "twist_scale": (-3.0, 3.0),
}
#: Huber scale (px) of the marker distance: tracking slips beyond it count linearly.
HUBER_PX = 4.0
#: Weight of the response fields' mismatch (px^2 per feature spread) beside the per-image distance.
RESPONSE_WEIGHT = 10.0
LOW_Z_IMAGES = 20


def ring_model(p: np.ndarray, n_rings: int = 10) -> np.ndarray:
    """Image positions ``(M, 2)`` (col, row) of the ring layout for ``p`` = (cx, cy, f, ratio, pitch, spoke) (rad)."""
    cx, cy, f, ratio, pitch, spoke = p
    uv = layout.ring_lattice(n_rings)
    k, ang = np.hypot(uv[:, 0], uv[:, 1]), np.arctan2(uv[:, 1], uv[:, 0])
    th = k * pitch
    r = f * np.sin(th) / (ratio + np.cos(th))
    return np.stack([cx + r * np.cos(ang + spoke), cy + r * np.sin(ang + spoke)], -1)


def fit_rest(split: real.RealSplit, n_images: int = LOW_Z_IMAGES) -> dict:
    """Ring model of the rest layout from the ``n_images`` least-pressed images (module doc, step 1)."""
    order = np.argsort(split.labels[:, 0])[:n_images]
    pts = [
        markers.detect(real.load_image(split.folder, split.names[i], i + 1, split.params.crop_shape))[0] for i in order
    ]
    h, w = split.params.crop_shape
    best = None
    for spoke in np.radians(np.arange(0.0, 60.0, 3.0)):
        for ratio in (1.0, 2.0, 4.0):
            pitch = np.radians(6.0)
            f = 20.0 * (ratio + np.cos(pitch)) / np.sin(pitch)
            res = least_squares(
                lambda p: np.concatenate([cKDTree(q).query(ring_model(p))[0] for q in pts]),
                [w / 2, h / 2, f, ratio, pitch, spoke],
                loss="soft_l1",
                f_scale=2.0,
            )
            if best is None or res.cost < best.cost:
                best = res
    cx, cy, f, ratio, pitch, spoke = best.x
    if pitch < 0:  # the same rings with the other sign of the pitch: turn the spokes by half a turn
        pitch, spoke = -pitch, spoke + np.pi
        best.x[4:] = pitch, spoke
    d = np.concatenate([cKDTree(q).query(ring_model(best.x))[0] for q in pts])
    return {
        "centre_px": [float(cx), float(cy)],
        "focal_px": float(f),
        "distance_ratio": float(ratio),
        "ring_pitch_deg": float(np.degrees(pitch)),
        "spoke_deg": float(np.degrees(spoke) % 360.0),
        "median_px": float(np.median(d)),
        "p90_px": float(np.percentile(d, 90)),
        "images": [int(i) for i in order],
    }


def track_split(split: real.RealSplit, rest: np.ndarray, rows: np.ndarray, pitch_px: float) -> np.ndarray:
    """Tracked marker positions ``(len(rows), M, 2)`` (NaN: lost) of the split's images ``rows``."""
    out = np.empty((len(rows), len(rest), 2))
    for k, i in enumerate(rows):
        img = real.load_image(split.folder, split.names[i], i + 1, split.params.crop_shape)
        out[k] = markers.track(rest, img, pitch_px)
    return out


def _render_positions(cfg: rnd.RenderConfig, labels6, theta: dict):
    """Rendered marker displacements ``(N, M, 2)`` (crop px) at data set labels ``(N, 6)`` for traced ``theta``."""
    skin = rnd.Skin(**{f: theta[f] for f in rnd.Skin.__dataclass_fields__})
    prof = profiles.SensorProfile("fit", "", cfg, None, theta["pivot_mm"], theta["z_offset_mm"], 0.0, 1.0)
    contact = prof.to_contact(labels6[:, :3])
    c, s = jnp.cos(jnp.radians(theta["shear_rotation_deg"])), jnp.sin(jnp.radians(theta["shear_rotation_deg"]))
    shear = labels6[:, 3:5] @ jnp.stack([jnp.stack([c, s]), jnp.stack([-s, c])])
    twist = labels6[:, 5] * theta["twist_scale"]
    flat = ds.flat_surface()

    def one(lab, sh, tw):
        T = ds.flat_contact_transform(lab, cfg.tip_radius_mm)
        return rnd.render_markers(cfg, T, flat, sh, tw, skin)[0]

    rest = one(jnp.array([-5.0, 0.0, 0.0]), jnp.zeros(2), jnp.float32(0.0))
    return jax.vmap(one)(contact, shear, twist) - rest


def design(labels6: np.ndarray) -> np.ndarray:
    """Label features ``(N, F)`` whose linear fields :func:`make_loss` matches: depth, tilt and shear, their
    products with depth (the responses grow with the press), the twist."""
    z, rx, ry, sx, sy, rz = np.asarray(labels6, np.float64).T
    return np.stack([np.ones_like(z), z, z * z, rx, ry, z * rx, z * ry, sx, sy, z * sx, z * sy, rz], -1)


def response_fields(X: np.ndarray, disp: np.ndarray) -> np.ndarray:
    """Least-squares fields ``(F, M, 2)``: each marker's displacement as a linear function of the features."""
    out = np.zeros((X.shape[1],) + disp.shape[1:])
    for m in range(disp.shape[1]):
        ok = ~np.isnan(disp[:, m, 0])
        out[:, m] = np.linalg.lstsq(X[ok], disp[ok, m], rcond=None)[0]
    return out


def make_loss(cfg: rnd.RenderConfig, labels6: np.ndarray, disp: np.ndarray, resp_weight: float = RESPONSE_WEIGHT):
    """Jitted ``loss(theta) -> (value, grad)``: robust mean marker distance (px) between render and images,
    plus ``resp_weight`` times the mean squared difference of the response fields (:func:`response_fields`,
    each feature scaled by its spread), which weighs the tilt's small share of the motion as the shear's."""
    lab = jnp.asarray(labels6, jnp.float32)
    ok = jnp.asarray(~np.isnan(disp[..., 0]))
    target = jnp.asarray(np.nan_to_num(disp), jnp.float32)
    X = design(labels6)
    spread = np.where(X.std(0) > 0, X.std(0), 1.0)[1:]
    real_fields = jnp.asarray(response_fields(X, disp)[1:] * spread[:, None, None], jnp.float32)
    pinv = jnp.asarray(np.linalg.pinv(X)[1:] * spread[:, None], jnp.float32)

    def loss(theta):
        V = _render_positions(cfg, lab, theta)
        d2 = jnp.sum((V - target) ** 2, -1)
        hub = HUBER_PX**2 * (jnp.sqrt(1.0 + d2 / HUBER_PX**2) - 1.0)
        fields = jnp.einsum("fn,nmc->fmc", pinv, V)
        resp = jnp.mean(jnp.sum((fields - real_fields) ** 2, -1))
        return jnp.sum(jnp.where(ok, hub, 0.0)) / jnp.sum(ok) + resp_weight * resp

    return jax.jit(jax.value_and_grad(loss))


def fit_skin(
    cfg: rnd.RenderConfig,
    labels6: np.ndarray,
    disp: np.ndarray,
    start: dict,
    iters: int = 60,
    resp_weight: float = RESPONSE_WEIGHT,
):
    """L-BFGS-B of the skin and the label mapping (module doc, step 3); returns ``(theta, loss)``."""
    names = [*rnd.Skin.__dataclass_fields__, *MAPPING]
    vg = make_loss(cfg, labels6, disp, resp_weight)
    x0 = np.array([start[n] for n in names], np.float64)
    scale = np.array([max(abs(b[1] - b[0]) / 10.0, 1e-3) for b in (BOUNDS[n] for n in names)])

    def f(x):
        theta = {n: jnp.float32(v) for n, v in zip(names, x0 + x * scale, strict=True)}
        val, g = vg(theta)
        return float(val), np.array([float(g[n]) for n in names]) * scale

    bounds = [((BOUNDS[n][0] - x0[k]) / scale[k], (BOUNDS[n][1] - x0[k]) / scale[k]) for k, n in enumerate(names)]
    res = minimize(f, np.zeros(len(names)), jac=True, method="L-BFGS-B", bounds=bounds, options={"maxiter": iters})
    theta = {n: float(v) for n, v in zip(names, x0 + res.x * scale, strict=True)}
    return theta, float(res.fun)


def _parser():
    p = argparse.ArgumentParser(prog="python -m mjx_push.tactile.fit_profile", description=__doc__.split("\n\n")[0])
    p.add_argument("--data", required=True, help="sensor folder (train/ inside), e.g. .../franka_tactip_1/surface_3d")
    p.add_argument("--out", required=True, help="output folder (fit.json, tracked fields)")
    p.add_argument("--n", type=int, default=400, help="training images tracked and fitted")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tip-radius", type=float, nargs="+", default=[20.0], help="tip radii tried (mm)")
    p.add_argument("--pin-length", type=float, nargs="+", default=[2.5], help="pin lengths tried (mm)")
    p.add_argument("--roll", type=float, nargs="+", default=[30.0], help="camera rolls tried (deg)")
    p.add_argument("--start", default=None, help="JSON of starting values (skin and mapping)")
    p.add_argument("--iters", type=int, default=60)
    return p


def _tracked(args, split, rest, pitch_px):
    """``(rows, marker positions)`` of ``--n`` images drawn with ``--seed``, tracked once and cached in ``--out``."""
    rows = np.sort(np.random.default_rng(args.seed).choice(len(split.names), min(args.n, len(split.names)), False))
    cache = os.path.join(args.out, f"tracked_{len(rows)}_{args.seed}.npz")
    if os.path.exists(cache):
        pos = np.load(cache)["pos"]
    else:
        t0 = time.time()
        pos = track_split(split, rest, rows, pitch_px)
        np.savez(cache, pos=pos, rest=rest, rows=rows)
        print(f"tracked {len(rows)} images in {time.time() - t0:.0f} s", flush=True)
    return rows, pos


def main(argv=None) -> dict:
    args = _parser().parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    split = real.read_labels(args.data, "train")
    rest_fit = fit_rest(split)
    print("rest layout:", json.dumps({k: v for k, v in rest_fit.items() if k != "images"}), flush=True)
    p = rest_fit
    rest = ring_model(
        np.array(
            [
                *p["centre_px"],
                p["focal_px"],
                p["distance_ratio"],
                np.radians(p["ring_pitch_deg"]),
                np.radians(p["spoke_deg"]),
            ]
        )
    )
    pitch_px = float(np.hypot(*(rest[1] - rest[0])))  # centre to the first ring
    rows, pos = _tracked(args, split, rest, pitch_px)
    labels6 = np.c_[split.labels[rows], split.shear[rows]]
    disp = pos - rest
    start = {
        **{f: float(getattr(rnd.RenderConfig(), f)) for f in rnd.Skin.__dataclass_fields__},
        "pivot_mm": 0.0,
        "z_offset_mm": 0.0,
        "shear_rotation_deg": 0.0,
        "twist_scale": 1.0,
    }
    if args.start:
        with open(args.start) as f:
            start.update(json.load(f))
    results = []
    for R in args.tip_radius:
        for L in args.pin_length:
            for roll in args.roll:
                cfg = profiles.franka_render(rest_fit, roll, R, L)
                t0 = time.time()
                theta, val = fit_skin(cfg, labels6, disp, dict(start, pin_length_mm=L), args.iters)
                results.append({"tip_radius_mm": R, "pin_length_mm": L, "roll_deg": roll, "loss_px2": val, **theta})
                print(json.dumps(results[-1]), f"({time.time() - t0:.0f} s)", flush=True)
    best = min(results, key=lambda r: r["loss_px2"])
    out = {
        "rest": rest_fit,
        "best": best,
        "all": results,
        "n_images": int(len(rows)),
        "seed": args.seed,
        "data": split.folder,
        "zero_field_loss_px2": float(_zero_loss(disp)),
    }
    with open(os.path.join(args.out, "fit.json"), "w") as f:
        json.dump(out, f, indent=1)
    return out


def _zero_loss(disp: np.ndarray) -> float:
    d2 = np.nansum(disp**2, -1)[~np.isnan(disp[..., 0])]
    return float(np.mean(HUBER_PX**2 * (np.sqrt(1.0 + d2 / HUBER_PX**2) - 1.0)))


if __name__ == "__main__":
    main()
