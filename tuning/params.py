"""The tuned parameters: an unconstrained vector ``theta`` mapped onto per-trial controller gains.

``theta`` has one block per gain set (one set, or one per training surface with
``per_surface``), each block one coordinate per free entry (a gain field's
channel, or a scalar gain; with a schedule, each entry once per tuned set
``near``/``far``, plus the blend radius and width). ``theta = 0`` is the start
point (``base_gains``, with the spec's ``init`` values). Each coordinate maps to
its gain through a transform that is normalised so that a unit of ``theta`` is
"an order-one relative change":

=========== ==========================================================  ==================
transform   gain                                                        keeps
=========== ==========================================================  ==================
log         ``g0 * exp(t)``                                              g > 0 (default)
softplus    ``s * softplus(t + softplus^-1(g0 / s))``, ``s`` = scale        g > 0
bounded     ``lo + (hi - lo) * sigmoid(t + logit((g0 - lo) / (hi - lo)))``   lo < g < hi
identity    ``g0 + s * t``                                               (none)
=========== ==========================================================  ==================

``bounds`` on a non-``bounded`` transform clip ``theta`` after each optimiser
step (a projection). ``g0`` is the start value. Every array here is a
``jax.Array`` leaf of :class:`ParamArrays` (tunable values are never baked into
a compiled function); :func:`gains_from_theta` is pure and differentiable.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_push import control
from mjx_push import schedule as schedule_mod

T_LOG, T_SOFTPLUS, T_BOUNDED, T_IDENTITY = range(4)
_CODES = {"log": T_LOG, "softplus": T_SOFTPLUS, "bounded": T_BOUNDED, "identity": T_IDENTITY}
F = schedule_mod.FLAT_SIZE  # flat gain entries per set
#: With a schedule, the flat layout is near (F), far (F), blend radius, blend width.
SCHED_FLAT = 2 * F + 2


@dataclasses.dataclass(frozen=True)
class Entry:
    """One coordinate of a ``theta`` block."""

    name: str  # e.g. "kp.z", "far.align_kp", "blend_radius_mm"
    flat_index: int
    transform: str
    init: float
    lo: float
    hi: float
    scale: float


@struct.dataclass
class ParamArrays:
    """Everything :func:`gains_from_theta` needs, as arrays (passed to jitted code, never baked in)."""

    base: jax.Array  # (flat,) start gains (the untuned values too)
    index: jax.Array  # (d0,) int32 flat indices of the free entries
    code: jax.Array  # (d0,) int32 transform codes
    init: jax.Array  # (d0,) start values g0
    lo: jax.Array  # (d0,)
    hi: jax.Array  # (d0,)
    scale: jax.Array  # (d0,)
    offset: jax.Array  # (d0,) precomputed softplus^-1 / logit offsets (finite everywhere)


def _softplus_inv(y):
    return y + math.log(-math.expm1(-y)) if y < 30 else y


def _transform(a: ParamArrays, t):
    """Gains of the free entries at block ``t`` (d0,)."""
    code = a.code
    log_v = a.init * jnp.exp(jnp.where(code == T_LOG, t, 0.0))
    sp_v = a.scale * jax.nn.softplus(t + a.offset)
    span = jnp.where(code == T_BOUNDED, a.hi - a.lo, 1.0)
    lo = jnp.where(code == T_BOUNDED, a.lo, 0.0)
    b_v = lo + span * jax.nn.sigmoid(t + a.offset)
    id_v = a.init + a.scale * t
    return jnp.select([code == T_LOG, code == T_SOFTPLUS, code == T_BOUNDED], [log_v, sp_v, b_v], id_v)


def _theta_bounds(e: Entry) -> tuple[float, float]:
    """Interval of ``theta`` that keeps the entry's gain inside its clip bounds (bounded: unlimited)."""
    lo, hi = e.lo, e.hi
    if e.transform == "bounded" or (lo == -math.inf and hi == math.inf):
        return -math.inf, math.inf
    if e.transform == "log":
        tl = math.log(lo / e.init) if lo > 0 else -math.inf
        th = math.log(hi / e.init) if math.isfinite(hi) else math.inf
        return tl, th
    if e.transform == "softplus":
        off = _softplus_inv(e.init / e.scale)
        tl = _softplus_inv(lo / e.scale) - off if lo > 0 else -math.inf
        th = _softplus_inv(hi / e.scale) - off if math.isfinite(hi) else math.inf
        return tl, th
    return (lo - e.init) / e.scale, (hi - e.init) / e.scale


@dataclasses.dataclass(frozen=True)
class Parametrization:
    """Static structure of ``theta`` (sets, entries, schedule) plus its arrays."""

    sets: tuple[str, ...]  # ("all",) or surfaces, in set-index order
    entries: tuple[Entry, ...]
    scheduled: bool
    base_flat: tuple[float, ...]
    theta_lo: tuple[float, ...]  # (d0,) projection bounds
    theta_hi: tuple[float, ...]

    @property
    def d0(self) -> int:
        return len(self.entries)

    @property
    def n_sets(self) -> int:
        return len(self.sets)

    @property
    def d(self) -> int:
        return self.n_sets * self.d0

    def names(self) -> list[str]:
        """Coordinate names of the flat ``theta``, e.g. ``convex:kp.z``."""
        if self.n_sets == 1:
            return [e.name for e in self.entries]
        return [f"{s}:{e.name}" for s in self.sets for e in self.entries]

    def arrays(self, dtype=jnp.float32) -> ParamArrays:
        es = self.entries
        off = []
        for e in es:
            if e.transform == "softplus":
                off.append(_softplus_inv(e.init / e.scale))
            elif e.transform == "bounded":
                u = (e.init - e.lo) / (e.hi - e.lo)
                off.append(math.log(u / (1 - u)))
            else:
                off.append(0.0)
        f = lambda x: jnp.asarray(np.asarray(x, np.float64), dtype)  # noqa: E731
        finite = lambda x: np.where(np.isfinite(x), x, 0.0)  # noqa: E731
        return ParamArrays(
            base=f(self.base_flat),
            index=jnp.asarray([e.flat_index for e in es], jnp.int32),
            code=jnp.asarray([_CODES[e.transform] for e in es], jnp.int32),
            init=f([e.init for e in es]),
            lo=f(finite([e.lo for e in es])),
            hi=f(finite([e.hi for e in es])),
            scale=f([e.scale for e in es]),
            offset=f(off),
        )

    def theta0(self) -> np.ndarray:
        return np.zeros(self.d, np.float64)

    def project(self, theta):
        """Clip ``theta`` into its bounds (the clip bounds of non-``bounded`` entries)."""
        lo = np.tile(np.asarray(self.theta_lo), self.n_sets)
        hi = np.tile(np.asarray(self.theta_hi), self.n_sets)
        return jnp.clip(theta, jnp.asarray(lo, theta.dtype), jnp.asarray(hi, theta.dtype))

    def set_index(self, surface: str) -> int:
        if self.sets == ("all",):
            return 0
        return self.sets.index(surface)

    def affects(self, set_idx) -> np.ndarray:
        """``(N, d)`` bool: which coordinates of ``theta`` a trial with each set index depends on."""
        set_idx = np.asarray(set_idx)
        blocks = np.repeat(np.arange(self.n_sets), self.d0)
        return blocks[None, :] == set_idx[:, None]

    # --- theta -> gains ---------------------------------------------------------

    def gains_fn(self):
        """``(arrays, theta (d,), set_idx ()) -> Gains | ScheduledGains``, pure (jit/vmap/jvp it)."""
        S, d0, scheduled = self.n_sets, self.d0, self.scheduled

        def fn(a: ParamArrays, theta, set_idx):
            blk = jnp.reshape(theta, (S, d0))[set_idx].astype(a.base.dtype)
            flat = a.base.at[a.index].set(_transform(a, blk))
            if not scheduled:
                return schedule_mod.flat_to_gains(flat)
            return schedule_mod.ScheduledGains(
                schedule_mod.flat_to_gains(flat[:F]),
                schedule_mod.flat_to_gains(flat[F : 2 * F]),
                flat[2 * F],
                flat[2 * F + 1],
            )

        return fn

    @functools.cached_property
    def _jitted(self):
        return jax.jit(self.gains_fn()), jax.jit(jax.vmap(_transform, in_axes=(None, 0)))

    def gains_for_set(self, theta, set_index: int, dtype=jnp.float32):
        """Host-side gains of one set at ``theta`` (for gains files and the report)."""
        g = self._jitted[0](self.arrays(), jnp.asarray(theta, jnp.float32), jnp.asarray(set_index, jnp.int32))
        return jax.tree.map(lambda x: jnp.asarray(x, dtype), g)

    def values(self, theta) -> np.ndarray:
        """``(n_sets, d0)`` gain values of the free entries at ``theta``."""
        blk = jnp.reshape(jnp.asarray(theta, jnp.float32), (self.n_sets, self.d0))
        return np.asarray(self._jitted[1](self.arrays(), blk), np.float64)

    def paper_like(self, gains: control.Gains):
        """``gains`` in this parametrisation's gain type (scheduled: the same set near and far)."""
        if not self.scheduled:
            return gains
        return schedule_mod.ScheduledGains.constant(gains, self.base_flat[2 * F], self.base_flat[2 * F + 1])

    # --- construction -----------------------------------------------------------

    @classmethod
    def from_spec(cls, spec) -> Parametrization:
        """Resolve a :class:`~mjx_push.tuning.spec.TuneSpec`'s free entries; ``ValueError`` names the field."""
        base = spec.load_base_gains(jnp.float32) if spec.base_gains != "paper" else control.Gains.paper()
        base_flat = np.asarray(schedule_mod.gains_to_flat(base), np.float64)
        sets = spec.train_surfaces() if spec.per_surface else ("all",)
        sch = spec.schedule
        if sch is None:
            flat = base_flat.copy()
            groups = [("", 0)]
        else:
            near, far = base_flat.copy(), base_flat.copy()
            for g in (near, far):
                if not sch.keep_approach_zone:
                    g[schedule_mod.field_offset("approach_radius")] = 0.0
            for fld in ("align_kp", "align_ki", "align_kd"):
                near[schedule_mod.field_offset(fld)] *= sch.near_alignment_scale
            for arr, over in ((near, sch.near), (far, sch.far)):
                for k, v in over.items():
                    o = schedule_mod.field_offset(k)
                    if k in control.VECTOR_FIELDS:
                        arr[o : o + 6] = v
                    else:
                        arr[o] = v
            flat = np.concatenate([near, far, [sch.blend_radius_mm, sch.blend_width_mm]])
            groups = [(s + ".", 0 if s == "near" else F) for s in sch.free_sets]
        entries = []
        for prefix, base_off in groups:
            for fe in spec.free:
                chans = fe.channels if fe.channels else (None,)
                for j, ch in enumerate(chans):
                    fo = schedule_mod.field_offset(fe.field) + (0 if ch is None else ch)
                    idx = base_off + fo
                    if fe.init is not None:
                        flat[idx] = fe.inits()[j]
                    name = prefix + fe.field + ("" if ch is None else "." + schedule_mod.CHANNELS[ch])
                    entries.append(
                        _entry(name, idx, fe.transform, float(flat[idx]), fe.bounds, fe.scale, f"free.{fe.field}")
                    )
        if sch is not None and sch.free_blend:
            entries.append(_entry("blend_radius_mm", 2 * F, "log", float(flat[2 * F]), None, None, "schedule"))
            entries.append(_entry("blend_width_mm", 2 * F + 1, "log", float(flat[2 * F + 1]), None, None, "schedule"))
        _check_start_gains(flat, sch is not None)
        names = [e.name for e in entries]
        if len(set(names)) != len(names):
            raise ValueError(f"free: an entry appears twice: {names}")
        tb = [_theta_bounds(e) for e in entries]
        return cls(
            tuple(sets),
            tuple(entries),
            sch is not None,
            tuple(float(x) for x in flat),
            tuple(b[0] for b in tb),
            tuple(b[1] for b in tb),
        )


def _check_start_gains(flat, scheduled: bool) -> None:
    """The gains theta = 0 maps to must be valid gain sets (a negative ``int_clip`` start is refused)."""
    sets = (("near", flat[:F]), ("far", flat[F : 2 * F])) if scheduled else (("", flat),)
    for name, v in sets:
        d = schedule_mod.flat_to_gains(np.asarray(v, np.float64)).to_dict()
        control.check_gains_mapping(d, f"free (the start gains{' of the ' + name + ' set' if name else ''})")


def _entry(name, idx, transform, g0, bounds, scale, field) -> Entry:
    lo, hi = bounds if bounds is not None else (-math.inf, math.inf)
    if transform in ("log", "softplus"):
        if not g0 > 0:
            raise ValueError(
                f"{field}: {name} starts at {g0:.6g}; a {transform} gain must start > 0 "
                "(set init, or use transform identity/bounded)"
            )
        lo = max(lo, 0.0)
    if transform == "bounded" and not lo < g0 < hi:
        raise ValueError(
            f"{field}: {name} starts at {g0:.6g}, outside its bounds ({lo:g}, {hi:g}) (set init or bounds)"
        )
    if transform != "bounded" and not lo <= g0 <= hi:
        raise ValueError(
            f"{field}: {name} starts at {g0:.6g}, outside its bounds [{lo:g}, {hi:g}] (set init or bounds)"
        )
    if scale is None:
        scale = abs(g0) if (transform == "identity" and g0 != 0) else (g0 if transform == "softplus" else 1.0)
    return Entry(name, int(idx), transform, float(g0), float(lo), float(hi), float(scale))
