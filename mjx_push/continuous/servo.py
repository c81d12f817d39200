"""The SE(3) velocity servo controller for continuous pushing, as a pure JAX function (docs/continuous.md).

One call of :func:`step` is one control period ``dt = 1 / rate_hz``. It turns the filtered contact estimate
``X = T_FS`` (a :class:`.filter.Belief`, a 4x4 transform or a pose-and-shear vector ``(z, alpha, beta, dx, dy,
twist)`` in mm and deg) and the target bearing into a body twist of the sensor ``(v mm/s, omega deg/s)``::

    e   = Log(X^-1 T_ref)  (rotation in deg)       the tangent step from the estimate to the reference contact
    I  <- clip(I + e dt, +-int_clip)               de = (e - e_prev) / dt   (0 at the first step)
    u   = kp e + ki I + kd de                      the servo twist: PID on the pose-and-shear error
    w_a = clip(-(a_kp th + a_ki J + a_kd dth), +-align_clip), 0 inside approach_radius   (turn about S's x)
    V   = u + (0, 0, push_speed, w_a, 0, 0)        then |v| <= max_speed, |omega| <= max_rate (norm clips)

``T_ref`` is the reference contact (depth ``z_ref``, zero angles, zero shear). ``th`` is the target bearing
``atan2(p_y, p_z)`` in the sensor's yz-plane (the work plane, as the tap controller measures it), positive
towards the sensor's +y side; ``J`` its clipped integral. ``X`` moves as ``X <- X Exp(V dt)`` over a still
object (the filter's motion model), so ``u = kp e`` with one scalar gain shrinks ``e`` by ``(1 - kp dt)`` a
step. Every function takes one controller; ``jax.vmap`` batches it, gains included, and ``jax.jvp``/``grad``
differentiate it with respect to the :class:`ServoParams` leaves.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from pydantic import Field, field_validator

from mjx_push import geometry, paper, validation
from mjx_push.continuous import pose_shear, se3
from mjx_push.continuous.filter import Belief
from mjx_push.validation import F32, Strict, Vec6

#: Bounds of the control rate (Hz) and of the speed limit (mm/s) a servo may be given.
RATE_RANGE_HZ = (1.0, 200.0)
MAX_SPEED_LIMIT_MM_S = 100.0
#: The largest angular-rate limit (deg/s) a servo may be given.
MAX_RATE_LIMIT_DEG_S = 360.0
VECTOR_FIELDS = ("kp", "ki", "kd", "int_clip", "reference")
SCALAR_FIELDS = (
    "push_speed",
    "align_kp",
    "align_ki",
    "align_kd",
    "align_clip",
    "align_int_clip",
    "approach_radius",
    "max_speed",
    "max_rate",
    "rate_hz",
)


class ServoModel(Strict):
    """The servo's fields with their ranges (mm, deg, s); the defaults are assumed (docs/continuous.md)."""

    kp: Vec6 = (1.5, 1.5, 3.0, 3.0, 3.0, 1.5)
    ki: Vec6 = (0.3, 0.3, 0.6, 0.6, 0.6, 0.3)
    kd: Vec6 = (0.02, 0.02, 0.02, 0.02, 0.02, 0.02)
    int_clip: Vec6 = (2.0, 2.0, 2.0, 5.0, 5.0, 5.0)
    reference: Vec6 = (paper.REFERENCE_CONTACT[2], 0.0, 0.0, 0.0, 0.0, 0.0)
    push_speed: F32 = Field(10.0, ge=0.0, le=MAX_SPEED_LIMIT_MM_S)
    align_kp: F32 = Field(1.0, ge=0.0)
    align_ki: F32 = Field(0.1, ge=0.0)
    align_kd: F32 = Field(0.0, ge=0.0)
    align_clip: F32 = Field(10.0, ge=0.0, le=MAX_RATE_LIMIT_DEG_S)
    align_int_clip: F32 = Field(50.0, ge=0.0)
    approach_radius: F32 = Field(paper.APPROACH_RADIUS_MM, ge=0.0)
    max_speed: F32 = Field(30.0, gt=0.0, le=MAX_SPEED_LIMIT_MM_S)
    max_rate: F32 = Field(30.0, gt=0.0, le=MAX_RATE_LIMIT_DEG_S)
    rate_hz: F32 = Field(25.0, ge=RATE_RANGE_HZ[0], le=RATE_RANGE_HZ[1])

    @field_validator("kp", "ki", "kd", "int_clip")
    @classmethod
    def _non_negative(cls, v):
        if min(v) < 0:
            raise ValueError("every channel must be >= 0")
        return v


@struct.dataclass
class ServoParams:
    """Servo parameters; every field is a ``jax.Array`` leaf (batchable, differentiable).

    ``kp, ki, kd, int_clip (6,)``: diagonals over the twist channels ``(vx, vy, vz [mm/s], wx, wy, wz [deg/s])``
    per unit error ``(mm, deg)``; ``reference (6,)``: the reference contact as pose and shear (mm, deg);
    ``push_speed``: feed-forward along the sensor's +z (mm/s); ``align_*``: the target-alignment PID (deg/s per
    deg of bearing; ``align_clip`` deg/s, ``align_int_clip`` deg s), off within ``approach_radius`` (mm);
    ``max_speed`` (mm/s) and ``max_rate`` (deg/s): norm limits on the twist; ``rate_hz``: the control rate.
    """

    kp: jax.Array
    ki: jax.Array
    kd: jax.Array
    int_clip: jax.Array
    reference: jax.Array
    push_speed: jax.Array
    align_kp: jax.Array
    align_ki: jax.Array
    align_kd: jax.Array
    align_clip: jax.Array
    align_int_clip: jax.Array
    approach_radius: jax.Array
    max_speed: jax.Array
    max_rate: jax.Array
    rate_hz: jax.Array

    @classmethod
    def make(cls, dtype=jnp.float32, where: str = "servo", **fields) -> ServoParams:
        """The assumed defaults with ``fields`` overriding them, validated (``InputError`` naming the field)."""
        return cls.from_dict(fields, dtype=dtype, where=where)

    @classmethod
    def from_dict(cls, d: dict, dtype=jnp.float32, where: str = "servo") -> ServoParams:
        """Build from a mapping of field -> number or 6-list; a bad value raises ``InputError`` naming it."""
        m = validation.validate(ServoModel, d, where)
        return cls(
            **{f: jnp.asarray(np.asarray(getattr(m, f), np.float64), dtype) for f in VECTOR_FIELDS + SCALAR_FIELDS}
        )

    def to_dict(self) -> dict:
        """Plain-Python mapping (lists and floats), the form :meth:`from_dict` reads."""
        return {f: np.asarray(getattr(self, f), np.float64).tolist() for f in VECTOR_FIELDS + SCALAR_FIELDS}


@struct.dataclass
class ServoState:
    """PID memories: the servo integral and previous error (6,), the alignment integral and previous bearing."""

    integral: jax.Array
    e_prev: jax.Array
    align_integral: jax.Array
    bearing_prev: jax.Array
    started: jax.Array  # () bool: False before the first step (derivatives are 0 then)


@struct.dataclass
class ServoOutput:
    """One control period's command and diagnostics (mm, deg, s)."""

    twist: jax.Array  # (6,) commanded body twist of the sensor (mm/s, deg/s), after the limits
    error: jax.Array  # (6,) e = Log(X^-1 T_ref), rotation part in deg
    servo: jax.Array  # (6,) the PID twist u, before the feed forward and the limits
    turn: jax.Array  # () the alignment's angular rate about the sensor's x axis (deg/s)
    aligning: jax.Array  # () bool: the target is beyond the approach radius
    saturated: jax.Array  # () bool: a speed or rate limit cut the twist


def init_state(dtype=jnp.float32) -> ServoState:
    """Zeroed memories for the start of a push."""
    z6, z = jnp.zeros(6, dtype), jnp.zeros((), dtype)
    return ServoState(z6, z6, z, z, jnp.array(False))


def estimate_matrix(estimate):
    """The contact estimate ``T_FS (4, 4)`` of a :class:`Belief` (its mean), a transform, or a pose and shear."""
    if isinstance(estimate, Belief):
        return estimate.mean
    estimate = jnp.asarray(estimate)
    if estimate.shape == (4, 4):
        return estimate
    if estimate.shape == (6,):
        return pose_shear.to_matrix(estimate)
    raise ValueError(
        f"servo estimate: expected a Belief, a (4, 4) transform or a (6,) pose and shear, got {estimate.shape}"
    )


def contact_error(params: ServoParams, estimate):
    """``e = Log(X^-1 T_ref)`` (6,): translation mm, rotation deg, in the sensor's body frame."""
    X = estimate_matrix(estimate)
    xi = se3.between(X, pose_shear.to_matrix(params.reference).astype(X.dtype))
    return jnp.concatenate([xi[:3], jnp.rad2deg(xi[3:])])


def _norm_limit(v, limit):
    """``v`` scaled down to norm ``limit`` where longer (exact below it; no NaN gradient at 0)."""
    n = geometry.safe_sqrt(jnp.sum(v * v))
    scale = jnp.minimum(1.0, limit / jnp.maximum(n, jnp.finfo(v.dtype).tiny))
    return v * scale, n > limit


def _alignment(params: ServoParams, state: ServoState, bearing, distance, dt):
    """The turn rate about the sensor's x axis towards the target (deg/s), and the new integral."""
    J = jnp.clip(state.align_integral + bearing * dt, -params.align_int_clip, params.align_int_clip)
    dth = jnp.where(state.started, (bearing - state.bearing_prev) / dt, 0.0)
    raw = -(params.align_kp * bearing + params.align_ki * J + params.align_kd * dth)
    aligning = distance >= params.approach_radius
    turn = jnp.where(aligning, jnp.clip(raw, -params.align_clip, params.align_clip), 0.0)
    return turn, jnp.where(aligning, J, state.align_integral), aligning


def step(params: ServoParams, state: ServoState, estimate, bearing, distance):
    """One control period: ``(new_state, ServoOutput)``.

    ``estimate``: the filtered contact ``T_FS`` (:func:`estimate_matrix`); ``bearing`` (deg) and ``distance``
    (mm): the target from the sensor in the work plane, as :func:`mjx_push.control.step` measures them.
    """
    e = contact_error(params, estimate)
    dtype = e.dtype
    dt = 1.0 / params.rate_hz.astype(dtype)
    bearing = jnp.asarray(bearing, dtype)
    distance = jnp.asarray(distance, dtype)

    integral = jnp.clip(state.integral + e * dt, -params.int_clip, params.int_clip)
    de = jnp.where(state.started, (e - state.e_prev) / dt, 0.0)
    u = params.kp * e + params.ki * integral + params.kd * de

    turn, align_integral, aligning = _alignment(params, state, bearing, distance, dt)
    zero = jnp.zeros((), dtype)
    feed = jnp.stack([zero, zero, params.push_speed.astype(dtype), turn, zero, zero])
    raw = u + feed
    v, cut_v = _norm_limit(raw[:3], params.max_speed)
    w, cut_w = _norm_limit(raw[3:], params.max_rate)

    new_state = ServoState(integral, e, align_integral, bearing, jnp.array(True))
    out = ServoOutput(jnp.concatenate([v, w]), e, u, turn, aligning, cut_v | cut_w)
    return new_state, out


def filter_twist(twist):
    """A servo twist ``(mm/s, deg/s)`` in the filter's units ``(mm/s, rad/s)`` (:func:`.filter.predict`)."""
    twist = jnp.asarray(twist)
    return jnp.concatenate([twist[..., :3], jnp.deg2rad(twist[..., 3:])], -1)
