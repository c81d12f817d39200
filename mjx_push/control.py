"""The paper's two-loop push controller (Section III.C, Table 1), as a pure JAX function.

One call of :func:`step` is one push move. It is written for a single trial;
``jax.vmap`` batches it (per-trial gains included) and ``jax.jvp``/``grad``
differentiate it with respect to the :class:`Gains` leaves.

Tactile servoing (6-channel PID on the SE(3) error)::

    E = (^F P_S)^-1 . ^F P_S'          e = t2e(E)
    I <- clip(I + e, +-int_clip)       de = e - e_prev   (0 at the first move)
    u = kp*e + ki*I + kd*de            U1 = ^S U_S'' = e2t(u)

Target alignment (scalar PID on the bearing of the target in S'')::

    ^S''p_T = t2e(U1^-1 . (^B P_S)^-1 . ^B P_T)
    theta = atan2(p_y, p_z) [deg]      r = |p_yz|  (both in the pushing plane)
    eps = 0 - theta    J <- align_int_keep * J + eps [only while |eps| <= align_int_band]    deps = eps - eps_prev  (0 at the first move)
    v = clip(kp*eps + ki*J + kd*deps [+ align_slope*phi], +-align_clip), and v = 0 when r < approach_radius
    ^B P_S''' = ^B P_S . U1 . e2t((0, v, 0, 0, 0, 0))

Bearing hold inside the approach zone (an extension; off in the paper's gains, ``hold_kp = 0``)::

    theta_hold = theta at the first move inside the zone
    v = clip(hold_kp * (theta_hold - theta) + zone_integral * align_ki * J_hold, +-align_clip)  when r < approach_radius

The second term (an extension; ``zone_integral = 0`` in the paper's gains) keeps a share of the alignment
integral's output inside the zone, with the integral ``J_hold`` frozen at its value on the last move before it.
On a slope the banded integral learns the lateral move per push that cancels the object's steady drift
downhill; the same pull acts inside the zone, where the paper's controller stops correcting it. A constant feed
forward needs no perimeter moves that react to the bearing, whose swings near the target the zone exists for.
Measured: worse on the convex surface at every share tried (``benchmarks/RESULTS.md``).

A leaky alignment integral (an extension; ``align_int_keep = 1`` in the paper's gains): each move keeps this
share of the integral before adding the new error, so it forgets a bias it learned ~1 / (1 - keep) moves ago. A
push that crosses the convex sheet's ridge sees the slope's pull change side half way. Measured: worse there.

Cross-slope feed forward (an extension; ``align_slope = 0`` in the paper's gains)::

    phi = asin(y_S'' . up_B) [deg]     v_raw += align_slope * phi   (before the clip, outside the zone)

``up_B`` is the base frame's z axis (vertical: the arm stands upright; ``frames.py``), so ``phi`` is the
surface's slope across the push, read from the sensor's own pose (proprioception; the tactile servo keeps the
sensor square to the object, which stands on the surface). On a curved surface gravity pulls the pushed object
sideways in proportion to it; the PID only sees the drift once it has turned the bearing. Measured: no better
on the convex surface at any gain tried.

Conditional integration (an extension; ``align_int_band = 180`` deg in the paper's gains integrates every
move): the alignment integral sums the bearing error only on moves where it is within the band. A push that
starts facing away from the target (the paper's start 2 begins ~150 deg off) would otherwise wind the integral
up before the bearing is ever small; with a band the integral only learns the steady bias that a slope's pull
on the object leaves on a P(D) alignment.

The paper disengages alignment in the zone because driving the bearing to zero there needs ever larger
perimeter moves (its Figure 4b). Holding the bearing the push had on entry needs none at entry and
only corrects the drift the object's turning causes inside the zone.

The bearing uses (y, z): the sensor's z axis is its central axis, and the
paper's text and Figure 3 put the bearing in the yz-plane of S'' (its printed
formula says x; see ``shared/paper/NOTES.md``). Units: mm and degrees
(extrinsic xyz Euler), like the paper. Poses may be passed as ``(6,)`` vectors
or as ``(4, 4)`` transforms; base-frame sensor poses sit at the Euler gimbal
lock (beta ~ -90 deg), so the simulator passes transforms and reads
``out.matrix``.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from mjx_push import geometry

VECTOR_FIELDS = ("kp", "ki", "kd", "int_clip", "reference_contact")
SCALAR_FIELDS = ("align_kp", "align_ki", "align_kd", "align_clip", "approach_radius", "stop_radius", "hold_kp",
                 "align_int_band", "zone_integral", "align_slope", "align_int_keep")
#: Fields a gains mapping may leave out, with the value that keeps the paper's controller.
OPTIONAL_DEFAULTS = {"hold_kp": 0.0, "align_int_band": 180.0, "zone_integral": 0.0, "align_slope": 0.0,
                     "align_int_keep": 1.0}


@struct.dataclass
class Gains:
    """Controller parameters; every field is a ``jax.Array`` leaf (batchable, differentiable).

    ``kp, ki, kd``: (6,) diagonals of the tactile-servoing PID over
    ``(x, y, z [mm], alpha, beta, gamma [deg])``; ``int_clip``: (6,) symmetric
    integral clip; ``align_*``: the target-alignment PID (output in mm);
    ``approach_radius``/``stop_radius`` (mm); ``reference_contact``: (6,)
    reference pose ^F p_S' (mm, deg); ``hold_kp``: the bearing hold inside the
    approach zone (mm per deg; 0 = the paper's disengaged alignment); ``align_int_band``: the alignment
    integral sums only bearing errors within +-this (deg; 180 = every move, the paper's PID);
    ``zone_integral``: the share of the alignment integral's output, frozen on entering the approach zone, kept
    inside it (dimensionless; 0 = the paper); ``align_slope``: the alignment's cross-slope feed forward (mm per
    deg of the surface's slope across the push, from the sensor's pose; 0 = the paper); ``align_int_keep``: the
    share of the alignment integral each move keeps (in [0, 1]; 1 = the paper's integral).
    """

    kp: jax.Array
    ki: jax.Array
    kd: jax.Array
    int_clip: jax.Array
    align_kp: jax.Array
    align_ki: jax.Array
    align_kd: jax.Array
    align_clip: jax.Array
    approach_radius: jax.Array
    stop_radius: jax.Array
    reference_contact: jax.Array
    hold_kp: jax.Array
    align_int_band: jax.Array
    zone_integral: jax.Array
    align_slope: jax.Array
    align_int_keep: jax.Array

    @classmethod
    def paper(cls, dtype=jnp.float32) -> "Gains":
        """Table 1 of the paper, with its 60 mm approach zone, 20 mm stop radius and 2 mm reference depth."""
        return cls.from_dict(
            {
                "kp": [0, 0, 0.9, 0.9, 0.9, 0],
                "ki": [0, 0, 0.1, 0.1, 0.1, 0],
                "kd": [0, 0, 0, 0, 0, 0],
                "int_clip": [5, 5, 5, 25, 25, 25],
                "align_kp": 0.2,
                "align_ki": 0.0,
                "align_kd": 0.5,
                "align_clip": 5.0,
                "approach_radius": 60.0,
                "stop_radius": 20.0,
                "reference_contact": [0, 0, 2, 0, 0, 0],
                "hold_kp": 0.0,
                "align_int_band": 180.0,
                "zone_integral": 0.0,
                "align_slope": 0.0,
                "align_int_keep": 1.0,
            },
            dtype=dtype,
        )

    @classmethod
    def from_dict(cls, d: dict, dtype=jnp.float32) -> "Gains":
        """Build from a mapping of field -> number or 6-list.

        Every field is required except those in :data:`OPTIONAL_DEFAULTS` (files written before they
        existed still load, as the paper's controller); unknown keys are refused.
        """
        fields = VECTOR_FIELDS + SCALAR_FIELDS
        unknown = sorted(set(d) - set(fields))
        if unknown:
            raise ValueError(f"gains: unknown field(s) {unknown}; allowed: {list(fields)}")
        d = {**OPTIONAL_DEFAULTS, **d}
        missing = [f for f in fields if f not in d]
        if missing:
            raise ValueError(f"gains: missing field(s) {missing}")
        out = {}
        for f in fields:
            try:
                a = np.asarray(d[f], dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"gains.{f}: expected a number or a list of numbers, got {d[f]!r}") from None
            want = (6,) if f in VECTOR_FIELDS else ()
            if a.shape != want:
                raise ValueError(f"gains.{f}: expected shape {want or 'scalar'}, got {a.shape}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"gains.{f}: values must be finite, got {a.tolist()}")
            if f in ("int_clip", "align_clip", "approach_radius", "stop_radius", "align_int_band", "zone_integral") and np.any(a < 0):
                raise ValueError(f"gains.{f}: must be >= 0, got {a.tolist()}")
            if f == "align_int_keep" and not 0.0 <= float(a) <= 1.0:
                raise ValueError(f"gains.align_int_keep: must be in [0, 1], got {float(a)}")
            out[f] = jnp.asarray(a, dtype=dtype)
        return cls(**out)

    def to_dict(self) -> dict:
        """Plain-Python mapping (lists and floats) for JSON/YAML gains files."""
        out = {}
        for f in VECTOR_FIELDS + SCALAR_FIELDS:
            a = np.asarray(getattr(self, f), dtype=np.float64)
            out[f] = a.tolist()
        return out


def save_gains(gains: Gains, path) -> None:
    """Write a gains file (JSON; YAML readers accept it too), atomically."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(gains.to_dict(), indent=2) + "\n")
    tmp.replace(path)


def load_gains(path, dtype=jnp.float32) -> Gains:
    """Read a gains file written by :func:`save_gains` (JSON or YAML) or by hand."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"gains file not found: {path}")
    d = yaml.safe_load(path.read_text())
    if not isinstance(d, dict):
        raise ValueError(f"gains file {path}: expected a mapping of gain fields")
    if "gains" in d and isinstance(d["gains"], dict):
        d = d["gains"]
    return Gains.from_dict(d, dtype=dtype)


@struct.dataclass
class ControllerState:
    """PID memories: servo integral and previous error, alignment integral and previous error, the bearing hold."""

    integral: jax.Array  # (6,)
    e_prev: jax.Array  # (6,)
    align_integral: jax.Array  # ()
    eps_prev: jax.Array  # ()
    started: jax.Array  # () bool: False before the first move (derivatives are 0 then)
    hold_bearing: jax.Array | None = None  # () deg: the bearing on entering the approach zone (None: 0)
    was_aligning: jax.Array | None = None  # () bool: outside the zone at the previous move (None: True)
    hold_integral: jax.Array | None = None  # () deg: the alignment integral on the last move before the zone (None: 0)


@struct.dataclass
class ControlOutput:
    """One move's command and diagnostics."""

    matrix: jax.Array  # (4, 4) commanded ^B T_S''' (mm)
    pose: jax.Array  # (6,) the same as a pose (mm, deg)
    bearing: jax.Array  # theta, deg
    distance: jax.Array  # r, mm
    aligning: jax.Array  # bool: alignment engaged (outside the approach zone)
    error: jax.Array  # (6,) servo error e
    servo: jax.Array  # (6,) servo output u
    align: jax.Array  # alignment output v (mm), after clipping and the approach zone


def init_state(dtype=jnp.float32) -> ControllerState:
    """Zeroed controller memories for the start of a push sequence."""
    z6 = jnp.zeros(6, dtype)
    z = jnp.zeros((), dtype)
    return ControllerState(z6, z6, z, z, jnp.array(False), z, jnp.array(True), z)


def as_matrix(p):
    """A ``(6,)`` pose or a ``(4, 4)`` transform, as a transform."""
    p = jnp.asarray(p)
    if p.shape[-2:] == (4, 4):
        return p
    if p.shape[-1] == 6:
        return geometry.pose_to_matrix(p)
    raise ValueError(f"expected a (..., 6) pose or a (..., 4, 4) transform, got shape {p.shape}")


def step(gains: Gains, state: ControllerState, sensor_pose, contact_pose, target_pose):
    """One push move of the two-loop controller.

    ``sensor_pose`` = ^B p_S (proprioception), ``contact_pose`` = ^F p_S
    (perceived; x = y = gamma = 0), ``target_pose`` = ^B p_T. Each is a (6,)
    pose or a (4, 4) transform. Returns ``(new_state, ControlOutput)``.
    """
    T_BS = as_matrix(sensor_pose)
    T_FS = as_matrix(contact_pose)
    T_BT = as_matrix(target_pose)
    dtype = T_BS.dtype

    # (a) SE(3) servo error against the reference contact pose S'.
    E = geometry.compose(geometry.inverse(T_FS), geometry.pose_to_matrix(gains.reference_contact.astype(dtype)))
    e = geometry.matrix_to_pose(E)

    # (b) 6-channel PID with a clipped integral.
    integral = jnp.clip(state.integral + e, -gains.int_clip, gains.int_clip)
    de = jnp.where(state.started, e - state.e_prev, 0.0)
    u = gains.kp * e + gains.ki * integral + gains.kd * de
    U1 = geometry.pose_to_matrix(u)

    # (c) Target bearing and distance in the servo-correction frame S''.
    p_T = geometry.compose(geometry.inverse(U1), geometry.inverse(T_BS), T_BT)[:3, 3]
    bearing = jnp.rad2deg(geometry.safe_atan2(p_T[1], p_T[2]))
    # r in the pushing plane (S'' yz), like the bearing: on a curved surface the target's height off the
    # tip centre (S'' x) would otherwise keep r above the stop radius (a concave trial's tip ends ~30 mm
    # below a work-frame target at x = 0).
    distance = jnp.sqrt(p_T[1] * p_T[1] + p_T[2] * p_T[2] + jnp.finfo(dtype).tiny)

    # (d) Scalar alignment PID, disengaged inside the approach zone.
    eps = 0.0 - bearing
    in_band = jnp.abs(eps) <= gains.align_int_band
    align_integral = jnp.where(in_band, gains.align_int_keep * state.align_integral + eps, state.align_integral)
    deps = jnp.where(state.started, eps - state.eps_prev, 0.0)
    T_BS1 = geometry.compose(T_BS, U1)  # ^B T_S'': the servo-corrected pose, also the command's first factor
    y_S = T_BS1[:3, 1]  # S'' y axis in base coordinates; base z is up
    # asin(y_S . up) as an atan2 of the vertical over the horizontal part: its derivative stays finite everywhere.
    cross_slope = jnp.rad2deg(geometry.safe_atan2(y_S[2], geometry.safe_sqrt(y_S[0] * y_S[0] + y_S[1] * y_S[1])))
    v_raw = gains.align_kp * eps + gains.align_ki * align_integral + gains.align_kd * deps + gains.align_slope * cross_slope
    v_clipped = jnp.clip(v_raw, -gains.align_clip, gains.align_clip)
    aligning = distance >= gains.approach_radius
    # Inside the zone: hold the bearing of the first move there and keep a share of the integral frozen before it
    # (0 output with hold_kp = zone_integral = 0, as in the paper).
    hold_prev = jnp.zeros((), dtype) if state.hold_bearing is None else state.hold_bearing
    was_aligning = jnp.array(True) if state.was_aligning is None else state.was_aligning
    entering = was_aligning & ~aligning
    hold_bearing = jnp.where(entering, bearing, hold_prev)
    hold_int_prev = jnp.zeros((), dtype) if state.hold_integral is None else state.hold_integral
    hold_integral = jnp.where(entering, state.align_integral, hold_int_prev)
    v_zone = gains.hold_kp * (hold_bearing - bearing) + gains.zone_integral * gains.align_ki * hold_integral
    v_hold = jnp.clip(v_zone, -gains.align_clip, gains.align_clip)
    v = jnp.where(aligning, v_clipped, v_hold)

    # (e) Compose both corrections onto the current sensor pose.
    zero = jnp.zeros((), dtype)
    U2 = geometry.pose_to_matrix(jnp.stack([zero, v, zero, zero, zero, zero]))
    T_cmd = geometry.compose(T_BS1, U2)

    new_state = ControllerState(integral, e, align_integral, eps, jnp.array(True), hold_bearing, aligning, hold_integral)
    out = ControlOutput(
        matrix=T_cmd,
        pose=geometry.matrix_to_pose(T_cmd),
        bearing=bearing,
        distance=distance,
        aligning=aligning,
        error=e,
        servo=u,
        align=v,
    )
    return new_state, out


def target_offset(sensor_pose, target_pose):
    """``(distance, y_targ)`` in mm, both in the pushing plane (the sensor's yz-plane).

    ``distance``: from the tip centre to the target, the quantity the 20 mm stop
    rule tests (``distance < stop_radius``); ``y_targ``: the paper's accuracy
    measure, the target's lateral distance from the sensor's central (z) axis,
    ``|^S p_T^(y)|``. S's x axis is normal to the surface; the target's height
    above or below the tip centre (S's x component) is left out of both, as it
    is of the bearing: the surface-parallel push never controls it (the tip
    descends a few mm over a 400 mm push as the beta servo settles, and on a
    curved surface it rides tens of mm off a work-frame target at x = 0).
    """
    T_BS = as_matrix(sensor_pose)
    T_BT = as_matrix(target_pose)
    d = T_BT[..., :3, 3] - T_BS[..., :3, 3]
    dy = jnp.sum(d * T_BS[..., :3, 1], -1)
    dz = jnp.sum(d * T_BS[..., :3, 2], -1)
    tiny = jnp.finfo(d.dtype).tiny
    return jnp.sqrt(dy * dy + dz * dz + tiny), jnp.abs(dy)
