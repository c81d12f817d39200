"""The paper's two-loop push controller (Section III.C, Table 1), as a pure JAX function.

One call of :func:`step` is one push move. It is written for a single trial; ``jax.vmap`` batches it
(per-trial gains included) and ``jax.jvp``/``grad`` differentiate it with respect to the :class:`Gains` leaves.

Tactile servoing (6-channel PID on the SE(3) error)::

    E = (^F P_S)^-1 . ^F P_S'          e = t2e(E)
    I <- clip(I + e, +-int_clip)       de = e - e_prev   (0 at the first move)
    u = kp*e + ki*I + kd*de            U1 = ^S U_S'' = e2t(u)

Target alignment (scalar PID on the bearing of the target in S'')::

    ^S''p_T = t2e(U1^-1 . (^B P_S)^-1 . ^B P_T)
    theta = atan2(p_y, p_z) [deg]      r = |p_yz|  (both in the pushing plane)
    eps = 0 - theta    J <- J + eps (only while |eps| <= align_int_band)    deps = eps - eps_prev (0 at first)
    v = clip(kp*eps + ki*J + kd*deps, +-align_clip), and v = 0 when r < approach_radius
    ^B P_S''' = ^B P_S . U1 . e2t((0, v, 0, 0, 0, 0))

One extension is kept in the law: the integration band ``align_int_band`` (180 deg, the paper's PID, integrates
every move), so that a push starting away from the target does not wind the integral up before the bearing is
small. Gain schedules (:mod:`mjx_push.schedule`) are the other. Extensions that measured no better were
removed (:data:`REMOVED_FIELDS`; ``benchmarks/results/HISTORY.md``).

The bearing uses (y, z): the sensor's z axis is its central axis, and the paper's text and Figure 3 put the
bearing in the yz-plane of S'' (its printed formula says x; ``shared/paper/NOTES.md``). Poses are ``(6,)``
vectors or ``(4, 4)`` transforms; base-frame sensor poses sit at the Euler gimbal lock (beta ~ -90 deg), so the
simulator passes transforms and reads ``out.matrix``.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from pydantic import Field, field_validator

from mjx_push import geometry, paper, validation
from mjx_push.validation import F32, Strict, Vec6

VECTOR_FIELDS = ("kp", "ki", "kd", "int_clip", "reference_contact")
SCALAR_FIELDS = ("align_kp", "align_ki", "align_kd", "align_clip", "approach_radius", "stop_radius", "align_int_band")
#: Fields of earlier controllers, each with why it went: a gains file naming one is refused with this.
REMOVED_FIELDS = {
    "hold_kp": "the bearing hold inside the approach zone reached fewer targets on the convex surface",
    "zone_integral": "keeping the alignment integral inside the approach zone was worse on the convex surface",
    "align_slope": "the cross-slope feed forward was no better on the convex surface",
    "align_int_keep": "the leaky alignment integral was worse on the convex surface",
}
#: The paper's alignment integrates every move: the band's default.
FULL_BAND_DEG = 180.0


class GainsModel(Strict):
    """A gains file's fields, each with its range (mm and degrees)."""

    kp: Vec6
    ki: Vec6
    kd: Vec6
    int_clip: Vec6
    reference_contact: Vec6 = paper.REFERENCE_CONTACT
    align_kp: F32
    align_ki: F32
    align_kd: F32
    align_clip: F32 = Field(ge=0.0)
    approach_radius: F32 = Field(paper.APPROACH_RADIUS_MM, ge=0.0)
    stop_radius: F32 = Field(paper.STOP_RADIUS_MM, gt=0.0)
    align_int_band: F32 = Field(FULL_BAND_DEG, ge=0.0, le=FULL_BAND_DEG)

    @field_validator("int_clip")
    @classmethod
    def _non_negative(cls, v):
        if min(v) < 0:
            raise ValueError("every channel must be >= 0")
        return v


def check_gains_mapping(d: dict, where: str = "gains") -> GainsModel:
    """``d`` validated as a gain set; removed fields and every bad value raise ``InputError`` naming the field."""
    if not isinstance(d, dict):
        raise validation.InputError(f"{where}: expected a mapping of gain fields, got {validation.show(d)}")
    for k in d:
        if k in REMOVED_FIELDS:
            raise validation.InputError(
                f"{where}.{k}: this field was removed from the controller ({REMOVED_FIELDS[k]}); delete it: "
                "the kept extensions are align_int_band and gain schedules"
            )
    return validation.validate(GainsModel, d, where)


@struct.dataclass
class Gains:
    """Controller parameters; every field is a ``jax.Array`` leaf (batchable, differentiable).

    ``kp, ki, kd``: (6,) diagonals of the tactile-servoing PID over ``(x, y, z [mm], alpha, beta, gamma [deg])``;
    ``int_clip``: (6,) symmetric integral clip; ``align_*``: the target-alignment PID (output in mm);
    ``approach_radius``/``stop_radius`` (mm); ``reference_contact``: (6,) reference pose ^F p_S' (mm, deg);
    ``align_int_band``: the alignment integral sums only bearing errors within +-this (deg).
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
    align_int_band: jax.Array

    @classmethod
    def paper(cls, dtype=jnp.float32) -> Gains:
        """Table 1 of the paper, with its 60 mm approach zone, 20 mm stop radius and 2 mm reference depth."""
        return cls.from_dict(dict(paper.TABLE1_GAINS), dtype=dtype)

    @classmethod
    def from_dict(cls, d: dict, dtype=jnp.float32, where: str = "gains") -> Gains:
        """Build from a mapping of field -> number or 6-list (validated: :func:`check_gains_mapping`)."""
        m = check_gains_mapping(d, where)
        return cls(
            **{
                f: jnp.asarray(np.asarray(getattr(m, f), np.float64), dtype=dtype)
                for f in VECTOR_FIELDS + SCALAR_FIELDS
            }
        )

    def to_dict(self) -> dict:
        """Plain-Python mapping (lists and floats) for JSON/YAML gains files."""
        return {f: np.asarray(getattr(self, f), dtype=np.float64).tolist() for f in VECTOR_FIELDS + SCALAR_FIELDS}


def save_gains(gains: Gains, path) -> None:
    """Write a gains file (JSON; YAML readers accept it too), atomically."""
    path = Path(path)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(gains.to_dict(), indent=2) + "\n")
    tmp.replace(path)


def load_gains(path, dtype=jnp.float32) -> Gains:
    """Read a gains file written by :func:`save_gains` (JSON or YAML) or by hand."""
    d = validation.read_yaml(path, validation.InputError, "gains file")
    if isinstance(d, dict) and ("schedule" in d or "near" in d or "far" in d):
        raise validation.InputError(f"{path}: a gain schedule, not one gain set; read it with schedule.load_controller")
    if isinstance(d, dict) and isinstance(d.get("gains"), dict):
        d = d["gains"]
    return Gains.from_dict(d, dtype=dtype, where=f"{path}: gains")


@struct.dataclass
class ControllerState:
    """PID memories: servo integral and previous error, alignment integral and previous error."""

    integral: jax.Array  # (6,)
    e_prev: jax.Array  # (6,)
    align_integral: jax.Array  # ()
    eps_prev: jax.Array  # ()
    started: jax.Array  # () bool: False before the first move (derivatives are 0 then)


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
    return ControllerState(z6, z6, z, z, jnp.array(False))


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

    ``sensor_pose`` = ^B p_S (proprioception), ``contact_pose`` = ^F p_S (perceived; x = y = gamma = 0),
    ``target_pose`` = ^B p_T. Each is a (6,) pose or a (4, 4) transform. Returns ``(new_state, ControlOutput)``.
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

    # (c) Target bearing and distance in the servo-correction frame S'', both in the pushing plane (S'' yz): on
    # a curved surface the target's height off the tip centre (S'' x) would keep r above the stop radius.
    p_T = geometry.compose(geometry.inverse(U1), geometry.inverse(T_BS), T_BT)[:3, 3]
    bearing = jnp.rad2deg(geometry.safe_atan2(p_T[1], p_T[2]))
    distance = jnp.sqrt(p_T[1] * p_T[1] + p_T[2] * p_T[2] + jnp.finfo(dtype).tiny)

    # (d) Scalar alignment PID, disengaged inside the approach zone.
    eps = 0.0 - bearing
    in_band = jnp.abs(eps) <= gains.align_int_band
    align_integral = jnp.where(in_band, state.align_integral + eps, state.align_integral)
    deps = jnp.where(state.started, eps - state.eps_prev, 0.0)
    v_raw = gains.align_kp * eps + gains.align_ki * align_integral + gains.align_kd * deps
    v_clipped = jnp.clip(v_raw, -gains.align_clip, gains.align_clip)
    aligning = distance >= gains.approach_radius
    v = jnp.where(aligning, v_clipped, jnp.zeros((), dtype))

    # (e) Compose both corrections onto the current sensor pose.
    zero = jnp.zeros((), dtype)
    U2 = geometry.pose_to_matrix(jnp.stack([zero, v, zero, zero, zero, zero]))
    T_cmd = geometry.compose(T_BS, U1, U2)

    new_state = ControllerState(integral, e, align_integral, eps, jnp.array(True))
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

    ``distance``: from the tip centre to the target, the quantity the 20 mm stop rule tests; ``y_targ``: the
    paper's accuracy measure, the target's lateral distance from the sensor's central (z) axis,
    ``|^S p_T^(y)|``. The target's height above or below the tip centre (S's x) is left out of both, as it is of
    the bearing: the surface-parallel push never controls it.
    """
    T_BS = as_matrix(sensor_pose)
    T_BT = as_matrix(target_pose)
    d = T_BT[..., :3, 3] - T_BS[..., :3, 3]
    dy = jnp.sum(d * T_BS[..., :3, 1], -1)
    dz = jnp.sum(d * T_BS[..., :3, 2], -1)
    tiny = jnp.finfo(d.dtype).tiny
    return jnp.sqrt(dy * dy + dz * dz + tiny), jnp.abs(dy)
