"""Simulated TacTip camera frames from the actual contact geometry, in pure JAX.

The model, step by step (all lengths in mm, sensor frame S: origin at the
centre of the 20 mm hemispherical tip, +z the central axis pointing out of the
tip, x "up" when the sensor is level):

1. **Skin.** The undeformed skin is the hemisphere of radius ``R``. It is
   parametrised by the azimuthal-equidistant map ``(u, v) -> X(u, v)``: the
   point at arc length ``rho = |(u, v)|`` from the pole along the azimuth
   ``atan2(v, u)``. A regular ``skin_grid x skin_grid`` grid in ``(u, v)``
   carries the skin fields; the markers sit in the same ``(u, v)`` plane
   (:mod:`~mjx_push.tactile.layout`: the 127-pin hexagonal lattice by default,
   or concentric rings), the outermost at the polar angle
   ``marker_max_polar_deg``.
2. **Indentation from the geometry.** Each skin grid point is moved into the
   object frame with ``T_OS`` and a ray is cast along the skin's inward normal
   by sphere tracing ``contact.sdf`` (``trace_iters`` fixed steps of the
   interior distance, which never overshoot the exit point): the result
   ``delta`` is how far the undeformed skin lies inside the object. Faces,
   edges and corners of the prisms therefore give different fields even
   where the contact label ``(z, alpha, beta)`` is the same.
3. **Gel spreading.** The skin conforms to the object inside the contact and
   sags smoothly around it: ``w = max(delta, G_c * delta)`` (``G_c`` a
   Gaussian of ``conform_sigma_mm`` over the skin). The incompressible gel
   pushes markers sideways away from the contact: lateral displacement
   ``-bulge_gain_mm * grad(G_b * delta)``. The skin normal tilts with
   ``grad(w)``, and the pins (``pin_length_mm`` long, inward from the skin)
   tilt with it, which amplifies the lateral motion of their tips as on the
   real sensor.
4. **Shear.** ``shear_mm`` is the tangential motion of the tip over the
   surface (sensor x, y) since the contact was made. Skin that sticks to the
   object lags behind: the contact markers move by
   ``-shear_limit_mm * tanh(|s| / shear_limit_mm) * s / |s|`` (stick, then
   slip at the limit), weighted by a smoothed contact mask; a twist about the
   axis turns the stuck skin the other way, saturating at ``twist_limit_deg``.
   The skin's response can be passed traced (:class:`Skin`, per image).
5. **Camera.** A pinhole inside the sensor at ``z = -camera_offset_mm`` looks
   along +z. Image columns run along +y_S and rows along -x_S (sensor "up" is
   image up), turned by ``camera_roll_deg``. Each pin tip is a disc of radius ``pin_radius_mm`` facing the
   camera along the deformed normal; its projected ellipse is splatted into a
   ``window_px`` square around its centre (markers x window^2 evaluations, not
   640 x 480 x markers).
6. **Nuisance** (from the PRNG key): per-marker size and brightness jitter,
   a random lighting gradient and vignetting, a global gain and Gaussian
   pixel noise, then rounding to uint8, so a threshold has real work to do.

:func:`render` returns a **uint8 grayscale frame of shape (480, 640)**, i.e.
what ``cv2.cvtColor(camera_frame, cv2.COLOR_BGR2GRAY)`` gives on the real
sensor: white pins on a dark skin. Everything is jit-, vmap- and
batch-friendly; the config is static (all fields are pytree metadata).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from mjx_push import contact, geometry
from mjx_push.tactile import layout
from mjx_push.tactile.render_config import RenderConfig, Skin  # noqa: F401  (RenderConfig: rnd.RenderConfig)

# --- constant skin geometry (NumPy, evaluated once per trace) ------------------------


def marker_rest_uv(cfg: RenderConfig) -> np.ndarray:
    """Marker rest positions in skin arc coordinates ``(n_markers, 2)`` (mm), in the config's layout."""
    return layout.rest_uv(
        cfg.marker_layout, cfg.n_rings, cfg.marker_max_polar_deg, cfg.tip_radius_mm, cfg.ring_phase_deg
    )


def marker_rest_positions(cfg: RenderConfig) -> np.ndarray:
    """Marker (pin-tip) rest positions in the sensor frame ``(n_markers, 3)`` (mm)."""
    X, n, _, _ = layout.embed(marker_rest_uv(cfg), cfg.tip_radius_mm)
    return X - cfg.pin_length_mm * n


def _skin_grid(cfg: RenderConfig):
    g = np.linspace(-cfg.skin_half_extent_mm, cfg.skin_half_extent_mm, cfg.skin_grid)
    uv = np.stack(np.meshgrid(g, g, indexing="ij"), -1)  # [i, j] = (u_i, v_j)
    X, n, _, _ = layout.embed(uv, cfg.tip_radius_mm)
    on_dome = np.hypot(uv[..., 0], uv[..., 1]) <= cfg.tip_radius_mm * math.pi / 2
    return g[1] - g[0], X, n, on_dome


def _gauss_matrix(n: int, h: float, sigma: float) -> np.ndarray:
    """Row-normalised Gaussian smoothing matrix on a regular 1-D grid of spacing ``h``."""
    x = np.arange(n) * h
    K = np.exp(-0.5 * ((x[:, None] - x[None, :]) / sigma) ** 2)
    return (K / K.sum(1, keepdims=True)).astype(np.float32)


def _smooth(K, f):
    return K @ f @ K.T


def _bilinear(field, ij):
    """Sample grid ``field (G, G, ...)`` at fractional indices ``ij (M, 2)`` (clamped at the border)."""
    G = field.shape[0]
    ij = jnp.clip(ij, 0.0, G - 1.0 - 1e-4)
    i0 = jnp.floor(ij).astype(jnp.int32)
    f = ij - i0
    i, j = i0[:, 0], i0[:, 1]
    fi, fj = f[:, 0], f[:, 1]
    ex = (slice(None),) + (None,) * (field.ndim - 2)
    fi, fj = fi[ex], fj[ex]
    return (
        (1 - fi) * (1 - fj) * field[i, j]
        + fi * (1 - fj) * field[i + 1, j]
        + (1 - fi) * fj * field[i, j + 1]
        + fi * fj * field[i + 1, j + 1]
    )


# --- the model -----------------------------------------------------------------------


def skin_indentation(cfg: RenderConfig, T_OS_mm, prisms: contact.PrismSet):
    """Depth (mm, >= 0) of the undeformed skin inside the object on the ``(u, v)`` grid, ``(G, G)``.

    Ray from each skin point along the inward normal, sphere-traced through
    ``contact.sdf`` in the object frame for ``trace_iters`` steps.
    """
    _, X, n, on_dome = _skin_grid(cfg)
    T = jnp.asarray(T_OS_mm, jnp.float32)
    p0 = geometry.transform_points(T, jnp.asarray(X, jnp.float32))
    d = -(jnp.asarray(n, jnp.float32) @ T[:3, :3].T)

    def step(t, _):
        s, _ = contact.sdf(prisms, p0 + t[..., None] * d)
        return jnp.minimum(t + jnp.maximum(-s, 0.0), cfg.max_indent_mm), None

    t, _ = jax.lax.scan(step, jnp.zeros(X.shape[:-1], jnp.float32), None, length=cfg.trace_iters)
    return jnp.where(jnp.asarray(on_dome), t, 0.0)


def _saturate(shear_mm, limit):
    s = jnp.asarray(shear_mm, jnp.float32)
    mag2 = jnp.sum(s * s)
    mag = jnp.sqrt(jnp.where(mag2 > 0, mag2, 1.0))
    return jnp.where(mag2 > 0, limit * jnp.tanh(mag / limit) / mag, 1.0 / limit) * s


def _twist(twist_deg, limit_deg, X):
    """Tangential skin motion ``(M, 3)`` of a stuck skin under a tip twist about its axis (stick, then slip)."""
    t = jnp.asarray(twist_deg, jnp.float32)
    th = -jnp.radians(limit_deg * jnp.tanh(t / limit_deg))
    c, s = jnp.cos(th), jnp.sin(th)
    x, y = X[:, 0], X[:, 1]
    return jnp.stack([c * x - s * y - x, s * x + c * y - y, jnp.zeros_like(x)], -1)


def _gauss_matrix_jax(n: int, h: float, sigma):
    """:func:`_gauss_matrix` with a traced ``sigma``."""
    x = jnp.arange(n, dtype=jnp.float32) * h
    K = jnp.exp(-0.5 * ((x[:, None] - x[None, :]) / sigma) ** 2)
    return K / K.sum(1, keepdims=True)


def _kernels(cfg: RenderConfig, skin: Skin | None, h: float):
    """The conform, bulge and stick smoothing matrices (NumPy constants for the config's own skin)."""
    if skin is None:
        return tuple(
            jnp.asarray(_gauss_matrix(cfg.skin_grid, h, s))
            for s in (cfg.conform_sigma_mm, cfg.bulge_sigma_mm, cfg.stick_sigma_mm)
        )
    return tuple(
        _gauss_matrix_jax(cfg.skin_grid, h, s)
        for s in (skin.conform_sigma_mm, skin.bulge_sigma_mm, skin.stick_sigma_mm)
    )


def marker_positions(
    cfg: RenderConfig, T_OS_mm, prisms: contact.PrismSet, shear_mm, twist_deg=0.0, skin: Skin | None = None
):
    """Deformed pin tips ``(M, 3)`` and deformed skin normals ``(M, 3)`` in the sensor frame (mm).

    ``shear_mm (2,)``: tangential tip motion over the surface in sensor (x, y) since contact;
    ``twist_deg``: the tip's rotation about its axis since contact (the stuck skin turns the other way);
    ``skin``: a traced skin response in place of the config's (:class:`Skin`).
    """
    k = cfg if skin is None else skin
    h, _, _, _ = _skin_grid(cfg)
    delta = skin_indentation(cfg, T_OS_mm, prisms)
    Kc, Kb, Ks = _kernels(cfg, skin, h)
    w = jnp.maximum(delta, _smooth(Kc, delta))
    phi = _smooth(Kb, delta)
    stick = jnp.clip(_smooth(Ks, (delta > 0).astype(jnp.float32)) * k.stick_gain, 0.0, 1.0)
    gw = jnp.stack(jnp.gradient(w, h), -1)
    gphi = jnp.stack(jnp.gradient(phi, h), -1)
    fields = jnp.concatenate([w[..., None], gw, gphi, stick[..., None]], -1)  # (G, G, 6)

    uv = marker_rest_uv(cfg)
    X, n, Tu, Tv = (jnp.asarray(a, jnp.float32) for a in layout.embed(uv, cfg.tip_radius_mm))
    ij = jnp.asarray((uv + cfg.skin_half_extent_mm) / h, jnp.float32)
    f = _bilinear(fields, ij)
    w_m, gw_m, gphi_m, stick_m = f[:, 0], f[:, 1:3], f[:, 3:5], f[:, 5]

    lateral = -k.bulge_gain_mm * (Tu * gphi_m[:, :1] + Tv * gphi_m[:, 1:2])
    s = _saturate(shear_mm, k.shear_limit_mm)
    s3 = jnp.concatenate([s, jnp.zeros(1, jnp.float32)])
    s_tan = s3 - jnp.sum(s3 * n, -1, keepdims=True) * n
    stuck = _twist(twist_deg, k.twist_limit_deg, X) - s_tan
    pos = (cfg.tip_radius_mm - w_m)[:, None] * n + lateral + stick_m[:, None] * stuck
    if skin is not None or cfg.indent_axial:  # static: the config's default (along the normal) stays to the bit
        pos = pos + k.indent_axial * w_m[:, None] * (n - jnp.array([0.0, 0.0, 1.0]))
    n_def = n + Tu * gw_m[:, :1] + Tv * gw_m[:, 1:2]
    n_def = n_def / jnp.linalg.norm(n_def, axis=-1, keepdims=True)
    return pos - k.pin_length_mm * n_def, n_def


def _image_axes(cfg: RenderConfig) -> np.ndarray:
    """2x2 map from the camera's (y_S, -x_S) image offsets to (col, row): the camera roll."""
    r = math.radians(cfg.camera_roll_deg)
    return np.array([[math.cos(r), -math.sin(r)], [math.sin(r), math.cos(r)]], np.float32)


def project(cfg: RenderConfig, p_S):
    """Pinhole projection of sensor-frame points ``(..., 3)`` to pixels ``(..., 2)`` = (col, row)."""
    depth = p_S[..., 2] + cfg.camera_offset_mm
    off = jnp.stack([cfg.focal_px * p_S[..., 1] / depth, -cfg.focal_px * p_S[..., 0] / depth], -1)
    centre = jnp.array(
        [0.5 * cfg.width_px + cfg.principal_offset_px[0], 0.5 * cfg.height_px + cfg.principal_offset_px[1]], jnp.float32
    )
    return centre + off @ jnp.asarray(_image_axes(cfg)).T


def marker_ellipses(cfg: RenderConfig, pins, normals, radius_mm):
    """Image centres ``(M, 2)`` (col, row) and 2x2 axis matrices ``(M, 2, 2)`` (px) of the pin tips."""
    c = project(cfg, pins)
    depth = pins[:, 2] + cfg.camera_offset_mm
    f = cfg.focal_px / depth
    zeros = jnp.zeros_like(f)
    J = jnp.stack(
        [jnp.stack([zeros, f, -f * pins[:, 1] / depth], -1), jnp.stack([-f, zeros, f * pins[:, 0] / depth], -1)], -2
    )  # d(offset)/dp
    J = jnp.asarray(_image_axes(cfg)) @ J  # d(col,row)/dp
    ref = jnp.where(jnp.abs(normals[:, :1]) < 0.9, jnp.array([[1.0, 0.0, 0.0]]), jnp.array([[0.0, 1.0, 0.0]]))
    e1 = ref - jnp.sum(ref * normals, -1, keepdims=True) * normals
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = jnp.cross(normals, e1)
    A = jnp.stack([J @ e1[..., None], J @ e2[..., None]], -1)[..., 0, :] * radius_mm[:, None, None]
    return c, A


def render_markers(
    cfg: RenderConfig, T_OS_mm, prisms: contact.PrismSet, shear_mm, twist_deg=0.0, skin: Skin | None = None
):
    """Noise-free marker image centres ``(M, 2)`` (col, row px) and pin tips ``(M, 3)`` (mm, sensor frame)."""
    pins, _ = marker_positions(cfg, T_OS_mm, prisms, shear_mm, twist_deg, skin)
    return project(cfg, pins), pins


def render(
    cfg: RenderConfig, T_OS_mm, prisms: contact.PrismSet, shear_mm, key, twist_deg=0.0, skin: Skin | None = None
):
    """Simulated TacTip frame: **uint8 grayscale (height_px, width_px)**, white pins on a dark skin.

    ``T_OS_mm (4, 4)``: sensor pose in the object frame (mm); ``prisms``: the
    object; ``shear_mm (2,)``: tangential tip motion over the surface in
    sensor (x, y) since the contact was made; ``key``: PRNG key of the
    nuisance (noise, lighting, marker jitter); ``twist_deg``: the tip's turn
    about its axis since contact; ``skin``: a traced skin response in place of
    the config's (:class:`Skin`). Deterministic for a fixed key.
    """
    M, W, H, Wd = cfg.n_markers, cfg.window_px, cfg.height_px, cfg.width_px
    k_size, k_bright, k_gain, k_grad, k_vig, k_noise = jax.random.split(key, 6)
    pins, normals = marker_positions(cfg, T_OS_mm, prisms, shear_mm, twist_deg, skin)
    radius = cfg.pin_radius_mm * (1.0 + cfg.size_jitter * jax.random.normal(k_size, (M,)))
    radius = jnp.maximum(radius, 0.3 * cfg.pin_radius_mm)
    peak = cfg.marker_level * (1.0 + cfg.brightness_jitter * jax.random.normal(k_bright, (M,)))
    centre, A = marker_ellipses(cfg, pins, normals, radius)

    # Splat: evaluate each pin on a W x W window of pixel centres around it.
    half = W // 2
    base = jnp.floor(centre).astype(jnp.int32) - half  # (M, 2) top-left (col, row)
    off = jnp.arange(W, dtype=jnp.int32)
    cols = base[:, 0, None, None] + off[None, None, :]  # (M, 1, W)
    rows = base[:, 1, None, None] + off[None, :, None]  # (M, W, 1)
    dx = cols + 0.5 - centre[:, 0, None, None]
    dy = rows + 0.5 - centre[:, 1, None, None]
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    det = jnp.where(jnp.abs(det) > 1e-6, det, 1e-6)
    inv = jnp.stack([jnp.stack([A[:, 1, 1], -A[:, 0, 1]], -1), jnp.stack([-A[:, 1, 0], A[:, 0, 0]], -1)], -2)
    inv = inv / det[:, None, None]
    a = inv[:, 0, 0, None, None] * dx + inv[:, 0, 1, None, None] * dy
    b = inv[:, 1, 0, None, None] * dx + inv[:, 1, 1, None, None] * dy
    rho = jnp.sqrt(a * a + b * b)  # 1 on the rim of the pin's ellipse
    r_eff = jnp.sqrt(jnp.abs(det))[:, None, None]
    val = peak[:, None, None] * jax.nn.sigmoid((1.0 - rho) * r_eff / cfg.edge_px)
    val = val + cfg.halo_level * jnp.exp(-rho * rho)
    cols_b = jnp.broadcast_to(cols, (M, W, W))
    rows_b = jnp.broadcast_to(rows, (M, W, W))
    inside = (cols_b >= 0) & (cols_b < Wd) & (rows_b >= 0) & (rows_b < H)
    flat = jnp.where(inside, rows_b * Wd + cols_b, H * Wd)
    img = jnp.zeros(H * Wd, jnp.float32).at[flat.ravel()].add(val.ravel(), mode="drop").reshape(H, Wd)

    # Lighting: global gain, a linear gradient in a random direction, vignetting; then noise.
    gain = jax.random.uniform(k_gain, (), minval=cfg.gain_range[0], maxval=cfg.gain_range[1])
    kg1, kg2 = jax.random.split(k_grad)
    ang = jax.random.uniform(kg1, (), maxval=2 * jnp.pi)
    slope = cfg.gradient_max * jax.random.uniform(kg2, ())
    vig = cfg.vignetting * jax.random.uniform(k_vig, (), minval=0.5, maxval=1.0)
    x = (jnp.arange(Wd, dtype=jnp.float32) + 0.5 - 0.5 * Wd) / (0.5 * Wd)
    y = (jnp.arange(H, dtype=jnp.float32) + 0.5 - 0.5 * H) / (0.5 * Wd)
    r2 = x[None, :] ** 2 + y[:, None] ** 2
    light = gain * (1.0 + slope * (jnp.cos(ang) * x[None, :] + jnp.sin(ang) * y[:, None])) * (1.0 - vig * r2 / 1.5625)
    frame = light * (_background(cfg) + img) + cfg.noise_std * jax.random.normal(k_noise, (H, Wd))
    return jnp.clip(jnp.round(frame), 0, 255).astype(jnp.uint8)


def _background(cfg: RenderConfig):
    """The skin's grey level: uniform, or ``(H, W)`` darkening beyond ``background_radius_px``."""
    if not cfg.background_radius_px:
        return cfg.background_level
    cx = 0.5 * cfg.width_px + cfg.principal_offset_px[0]
    cy = 0.5 * cfg.height_px + cfg.principal_offset_px[1]
    x = np.arange(cfg.width_px) + 0.5 - cx
    y = np.arange(cfg.height_px) + 0.5 - cy
    r = np.hypot(x[None, :], y[:, None])
    fall = 1.0 / (1.0 + np.exp((r - cfg.background_radius_px) / cfg.background_edge_px))
    return jnp.asarray(cfg.background_level * fall, jnp.float32)


def flops_estimate(cfg: RenderConfig, n_prisms: int, n_verts: int) -> dict:
    """Rough per-frame operation counts of :func:`render` (for batch cost planning).

    ``sdf``: skin grid points x trace steps x prism edges (each edge ~30 flops);
    ``splat``: markers x window pixels (~40 flops each); ``frame``: full-frame
    lighting and noise (~20 flops per pixel, one normal draw each).
    """
    sdf = cfg.skin_grid**2 * cfg.trace_iters * n_prisms * (n_verts * 30 + 20)
    splat = cfg.n_markers * cfg.window_px**2 * 40
    frame = cfg.width_px * cfg.height_px * 20
    return {
        "sdf": sdf,
        "splat": splat,
        "frame": frame,
        "total": sdf + splat + frame,
        "bytes_out": cfg.width_px * cfg.height_px,
    }
