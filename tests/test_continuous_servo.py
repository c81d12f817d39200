"""The SE(3) velocity servo against an independent NumPy reference of its law, its signs and limits, vmap, jvp,
bad parameters, a closed loop on a kinematic point-contact plant, and the same loop through the filter."""

import continuous_reference as ref
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import validation
from mjx_push.continuous import filter as flt
from mjx_push.continuous import pose_shear, servo

REF_TOL = 2e-3  # float32 servo against the float64 reference, relative to each output's scale (mm/s, deg/s)
VMAP_TOL = 1e-5  # vmapped batch against the loop, relative
JVP_RTOL = 2e-3  # float32 jvp against central differences of the float32 step (the law is smooth there)
LIMIT_TOL = 1e-4  # relative overshoot of a norm limit allowed by float32 rounding
DECAY = 0.05  # the closed loop must shrink the contact error below this share of its start
SETTLED_MM, SETTLED_DEG = 0.5, 1.0  # mean |true error| over the last 2 s with the filter in the loop (seen: 0.10, 0.37)
JITTER_SHARE = 0.25  # the filtered loop's step-to-step command change against the raw one's (seen: 0.04-0.19)
PRED_SD = np.r_[0.3, 1.5, 1.5, 0.6, 0.6, 1.3]  # mm, deg: noisy predictions at the notes' shear-network MAE level

step_j = jax.jit(servo.step)
to_measurement_j = jax.jit(pose_shear.to_measurement)
from_matrix_j = jax.jit(pose_shear.from_matrix)
filter_step_j = jax.jit(flt.step)


def _rot(a, b, g):
    """Extrinsic xyz Euler angles (deg) -> R = Rz(g) Ry(b) Rx(a), written out independently of geometry.py."""
    a, b, g = np.deg2rad([a, b, g])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _ps_matrix(ps):
    """Pose and shear (z, alpha, beta, dx, dy, twist) -> T_FS: translation (dx, dy, z), angles (alpha, beta, twist)."""
    z, a, b, dx, dy, tw = np.asarray(ps, np.float64)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = _rot(a, b, tw), [dx, dy, z]
    return T


def _clip_norm(v, limit):
    n = np.linalg.norm(v)
    return v if n <= limit else v * (limit / n)


def _ref_step(p, st, ps, bearing, distance):
    """The law of docs/continuous.md in float64 NumPy: ``(new state dict, twist, error)``."""
    dt = 1.0 / p["rate_hz"]
    xi = ref.log(np.linalg.inv(_ps_matrix(ps)) @ _ps_matrix(p["reference"]))
    e = np.r_[xi[:3], np.rad2deg(xi[3:])]
    integ = np.clip(st["I"] + e * dt, -np.asarray(p["int_clip"]), p["int_clip"])
    de = (e - st["e"]) / dt if st["started"] else np.zeros(6)
    u = np.asarray(p["kp"]) * e + np.asarray(p["ki"]) * integ + np.asarray(p["kd"]) * de
    J, turn = st["J"], 0.0
    if distance >= p["approach_radius"]:
        J = np.clip(st["J"] + bearing * dt, -p["align_int_clip"], p["align_int_clip"])
        dth = (bearing - st["th"]) / dt if st["started"] else 0.0
        raw = -(p["align_kp"] * bearing + p["align_ki"] * J + p["align_kd"] * dth)
        turn = np.clip(raw, -p["align_clip"], p["align_clip"])
    V = u + np.array([0, 0, p["push_speed"], turn, 0, 0])
    twist = np.r_[_clip_norm(V[:3], p["max_speed"]), _clip_norm(V[3:], p["max_rate"])]
    return dict(I=integ, e=e, J=J, th=bearing, started=True), twist, e


def _random_fields(rng):
    return dict(
        kp=rng.uniform(0.5, 4, 6).tolist(),
        ki=rng.uniform(0, 1, 6).tolist(),
        kd=rng.uniform(0, 0.1, 6).tolist(),
        int_clip=rng.uniform(0.2, 2, 6).tolist(),
        reference=[float(rng.uniform(1, 4)), 0.0, 0.0, 0.0, 0.0, 0.0],
        push_speed=float(rng.uniform(0, 20)),
        align_kp=float(rng.uniform(0, 2)),
        align_ki=float(rng.uniform(0, 0.5)),
        align_kd=float(rng.uniform(0, 0.1)),
        align_clip=float(rng.uniform(2, 20)),
        align_int_clip=float(rng.uniform(1, 20)),
        max_speed=float(rng.uniform(10, 60)),
        max_rate=float(rng.uniform(10, 60)),
        rate_hz=float(rng.uniform(10, 100)),
    )


def _random_ps(rng, scale=1.0):
    return np.r_[rng.uniform(0.5, 6), rng.normal(0, 5 * scale, 2), rng.normal(0, 1.5 * scale, 2), rng.normal(0, 3)]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_the_numpy_reference_over_several_steps(seed):
    rng = np.random.default_rng(seed)
    fields = _random_fields(rng)
    p = servo.ServoParams.make(**fields)
    fields.update(approach_radius=p.approach_radius.item())
    st, rst = servo.init_state(), dict(I=np.zeros(6), e=np.zeros(6), J=0.0, th=0.0, started=False)
    for k in range(6):
        ps, bearing = _random_ps(rng), float(rng.normal(0, 30))
        distance = float(rng.uniform(20, 200)) if k != 3 else 10.0  # one step inside the approach zone
        st, out = step_j(p, st, jnp.asarray(ps, jnp.float32), bearing, distance)
        rst, twist, e = _ref_step(fields, rst, ps, bearing, distance)
        for got, want in ((out.twist, twist), (out.error, e), (st.integral, rst["I"]), (st.align_integral, rst["J"])):
            np.testing.assert_allclose(got, want, atol=REF_TOL * (1.0 + np.max(np.abs(want))))


def test_zero_error_and_an_aligned_target_give_exactly_the_feed_forward_push():
    p = servo.ServoParams.make(push_speed=12.5)
    ref_ps = np.asarray(p.reference)
    st = servo.init_state()
    for estimate in (ref_ps, _ps_matrix(ref_ps).astype(np.float32), flt.init(_ps_matrix(ref_ps), np.eye(6))):
        for _ in range(3):
            st, out = servo.step(p, st, estimate, 0.0, 150.0)
            np.testing.assert_array_equal(np.asarray(out.twist), [0.0, 0.0, 12.5, 0.0, 0.0, 0.0])
    # inside the approach zone a bearing turns nothing either
    _, out = servo.step(p, st, ref_ps, 25.0, 30.0)
    np.testing.assert_array_equal(np.asarray(out.twist), [0.0, 0.0, 12.5, 0.0, 0.0, 0.0])


def _one(p, ps, bearing=0.0, distance=150.0):
    return np.asarray(servo.step(p, servo.init_state(), jnp.asarray(ps, jnp.float32), bearing, distance)[1].twist)


def test_the_sign_of_each_correction():
    p = servo.ServoParams.make(push_speed=0.0, ki=[0.0] * 6, kd=[0.0] * 6)
    z_ref = float(p.reference[0])
    assert _one(p, [z_ref - 1.0, 0, 0, 0, 0, 0])[2] > 0  # a depth deficit moves the sensor along +z, into the object
    assert _one(p, [z_ref + 1.0, 0, 0, 0, 0, 0])[2] < 0  # too deep: back off
    tw = _one(p, [z_ref, 0, 0, 1.0, 0, 0])  # a positive shear dx slides the tip back along -x, nothing else
    assert tw[0] < 0 and np.allclose(np.delete(tw, 0), 0, atol=1e-6)
    assert _one(p, [z_ref, 0, 0, 0, 0, 2.0])[5] < 0  # a positive twist turns back about -z
    # a target on the sensor's +y side (positive bearing: "left") turns the push axis (+z) towards +y
    tw = _one(p, [z_ref, 0, 0, 0, 0, 0], bearing=10.0)
    assert tw[3] < 0 and np.allclose(np.delete(tw, 3), 0, atol=1e-6)
    R = ref.exp(np.r_[0, 0, 0, np.deg2rad(tw[3:])] * 0.1)[:3, :3]
    assert (R @ [0, 0, 1])[1] > 0
    assert _one(p, [z_ref, 0, 0, 0, 0, 0], bearing=-10.0)[3] > 0


def test_limits_hold_for_large_errors():
    p = servo.ServoParams.make(max_speed=20.0, max_rate=15.0, push_speed=15.0)
    rng = np.random.default_rng(5)
    st = servo.init_state()
    for _ in range(40):
        ps = _random_ps(rng, scale=8.0) * np.r_[3, 1, 1, 1, 1, 3]
        st, out = step_j(p, st, jnp.asarray(ps, jnp.float32), float(rng.normal(0, 90)), 200.0)
        tw = np.asarray(out.twist)
        assert np.linalg.norm(tw[:3]) <= 20.0 * (1 + LIMIT_TOL)
        assert np.linalg.norm(tw[3:]) <= 15.0 * (1 + LIMIT_TOL)
        assert np.all(np.abs(np.asarray(st.integral)) <= np.asarray(p.int_clip) * (1 + LIMIT_TOL))
        assert abs(float(st.align_integral)) <= float(p.align_int_clip) * (1 + LIMIT_TOL)
    assert bool(out.saturated)


def test_vmap_over_a_batch_equals_the_loop():
    rng = np.random.default_rng(7)
    ps = [servo.ServoParams.make(**_random_fields(rng)) for _ in range(6)]
    est = jnp.asarray(np.stack([_random_ps(rng) for _ in range(6)]), jnp.float32)
    bearing, distance = jnp.asarray(rng.normal(0, 20, 6), jnp.float32), jnp.asarray(rng.uniform(30, 120, 6))
    stack = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *ps)
    st0 = jax.vmap(lambda _: servo.init_state())(jnp.arange(6))
    vm = jax.jit(jax.vmap(servo.step))
    st, out = vm(stack, st0, est, bearing, distance)
    st, out = vm(stack, st, est * 0.9, bearing * 0.5, distance)
    for i in range(6):
        s, o = step_j(ps[i], servo.init_state(), est[i], bearing[i], distance[i])
        s, o = step_j(ps[i], s, est[i] * 0.9, bearing[i] * 0.5, distance[i])
        np.testing.assert_allclose(out.twist[i], o.twist, rtol=VMAP_TOL, atol=VMAP_TOL)
        np.testing.assert_allclose(st.integral[i], s.integral, rtol=VMAP_TOL, atol=VMAP_TOL)


@pytest.mark.parametrize(("field", "index", "eps"), [("kp", 2, 1e-2), ("ki", 3, 1e-2), ("align_kp", None, 1e-2)])
def test_jvp_with_respect_to_a_gain_matches_central_differences(field, index, eps):
    p = servo.ServoParams.make(max_speed=25.0, max_rate=20.0)  # limits active: the derivative goes through them
    ps1, ps2 = jnp.array([1.0, 4.0, -3.0, 0.8, -0.5, 2.0]), jnp.array([1.5, 3.0, -2.0, 0.6, -0.4, 1.0])

    def twist(params):
        st, _ = servo.step(params, servo.init_state(), ps1, 8.0, 150.0)
        return servo.step(params, st, ps2, 6.0, 150.0)[1].twist

    leaf = getattr(p, field)
    direction = jnp.zeros_like(leaf).at[index].set(1.0) if index is not None else jnp.ones_like(leaf)
    tangent = jax.tree_util.tree_map(jnp.zeros_like, p).replace(**{field: direction})
    _, jv = jax.jvp(twist, (p,), (tangent,))
    hi, lo = twist(p.replace(**{field: leaf + eps * direction})), twist(p.replace(**{field: leaf - eps * direction}))
    fd = (hi - lo) / (2 * eps)
    assert np.max(np.abs(fd)) > 1e-2  # the gain moves the command
    np.testing.assert_allclose(jv, fd, rtol=JVP_RTOL, atol=JVP_RTOL * np.max(np.abs(fd)))


@pytest.mark.parametrize(
    ("fields", "text"),
    [
        (dict(rate_hz=0.5), "servo.rate_hz: must be in [1, 200]"),
        (dict(rate_hz=250.0), "servo.rate_hz: must be in [1, 200]"),
        (dict(max_speed=0.0), "servo.max_speed: must be in (0, 100]"),
        (dict(max_speed=101.0), "servo.max_speed: must be in (0, 100]"),
        (dict(kp=[1, 1, -0.1, 1, 1, 1]), "servo.kp: every channel must be >= 0"),
        (dict(ki=[0, 0, 0, 0, -1, 0]), "servo.ki: every channel must be >= 0"),
        (dict(align_kp=-1.0), "servo.align_kp: must be >= 0"),
        (dict(max_rate=-5.0), "servo.max_rate: must be in (0, 360]"),
        (dict(rate_hz="25"), "servo.rate_hz: expected a number"),
        (dict(gain=1.0), "servo: unknown key(s) ['gain']"),
    ],
)
def test_bad_params_give_one_line_errors_naming_the_field(fields, text):
    with pytest.raises(validation.InputError) as info:
        servo.ServoParams.make(**fields)
    msg = str(info.value)
    assert msg.startswith(text) and "\n" not in msg


def test_the_contact_error_decays_in_closed_loop_on_a_point_contact_plant():
    """Plant: the object slides ahead along the contact normal at the push speed; ``T_FS <- Exp(-u dt) T_FS
    Exp(V dt)`` with the commanded twist ``V`` (NumPy, float64). The servo must bring the contact to its reference
    from a 1.5 mm, 8 deg, 1.2 mm, 4 deg offset while the feed forward keeps pushing."""
    p = servo.ServoParams.make(rate_hz=25.0)
    dt, push = 1.0 / 25.0, float(p.push_speed)
    T_ref = _ps_matrix(np.asarray(p.reference))
    X = _ps_matrix(np.asarray(p.reference) + [-1.5, 8.0, -6.0, 1.2, -0.8, 4.0])
    st, errs, twists = servo.init_state(), [], []
    for _ in range(150):  # 6 s
        ps = pose_shear.from_matrix(jnp.asarray(X, jnp.float32))
        st, out = step_j(p, st, ps, 0.0, 200.0)
        errs.append(np.linalg.norm(ref.log(np.linalg.inv(X) @ T_ref) * np.r_[1, 1, 1, [180 / np.pi] * 3]))
        twists.append(np.asarray(out.twist))
        V = np.asarray(servo.filter_twist(out.twist), np.float64)
        X = ref.exp(-np.r_[0, 0, push, 0, 0, 0] * dt) @ X @ ref.exp(V * dt)
    assert errs[-1] < DECAY * errs[0]
    assert max(errs[-25:]) < 2 * DECAY * errs[0]  # settled, not passing through zero
    np.testing.assert_allclose(twists[-1][2], push, rtol=0.05)  # the push goes on at the feed-forward speed


def _noisy_loop(use_filter, seed=0, n=150):
    """Servo over a still object from noisy predictions, raw or through the filter fed the servo's own twist:
    ``(mean |true error| over the last 50 steps (6,), mean |command change| per step (6,))``."""
    p, fp, dt = servo.ServoParams.make(push_speed=0.0), flt.FilterParams.make(), 1.0 / 25.0
    rng = np.random.default_rng(seed)
    T_ref = _ps_matrix(np.asarray(p.reference))
    X = _ps_matrix(np.asarray(p.reference) + [-1.5, 8.0, -6.0, 1.2, -0.8, 4.0])
    st, belief, V, errs, twists = servo.init_state(), None, np.zeros(6), [], []
    for _ in range(n):
        meas = np.asarray(from_matrix_j(jnp.asarray(X, jnp.float32))) + rng.normal(0, PRED_SD)
        Z, R = to_measurement_j(jnp.asarray(meas, jnp.float32), jnp.asarray(PRED_SD, jnp.float32))
        if belief is None:
            belief = flt.init(Z, R)
        else:
            belief = filter_step_j(fp, belief, jnp.asarray(V, jnp.float32), dt, Z, R)
        st, out = step_j(p, st, belief if use_filter else jnp.asarray(meas, jnp.float32), 0.0, 200.0)
        errs.append(np.abs(ref.log(np.linalg.inv(X) @ T_ref) * np.r_[1, 1, 1, [180 / np.pi] * 3]))
        twists.append(np.asarray(out.twist))
        V = np.asarray(servo.filter_twist(out.twist), np.float64)
        X = X @ ref.exp(V * dt)
    return np.mean(errs[-50:], 0), np.mean(np.abs(np.diff(twists[-50:], axis=0)), 0)


def test_with_the_filter_in_the_loop_the_contact_settles_and_the_command_is_smooth():
    err, jitter = _noisy_loop(use_filter=True)
    _, raw_jitter = _noisy_loop(use_filter=False)
    assert np.all(err[:3] < SETTLED_MM) and np.all(err[3:] < SETTLED_DEG)
    assert np.all(jitter < JITTER_SHARE * raw_jitter)
