"""The two-loop controller against an independent NumPy/transforms3d implementation of the paper's equations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import transforms3d.euler as t3e
import yaml

from mjx_push import control, frames
from mjx_push import geometry as g

MM_TOL = 0.05  # issue: outputs agree to 0.05 mm ...
ROT_TOL = 1e-3  # ... and 1e-3 in rotation-matrix entries
FD_STEP = 1e-4  # central-difference step for gain derivatives (float64)
FD_RTOL = 1e-5


# --- independent reference ------------------------------------------------------


def e2t(p):
    T = np.eye(4)
    T[:3, :3] = t3e.euler2mat(*np.deg2rad(p[3:]), "sxyz")
    T[:3, 3] = p[:3]
    return T


def t2e(T):
    return np.concatenate([T[:3, 3], np.rad2deg(t3e.mat2euler(T[:3, :3], "sxyz"))])


class RefController:
    """Section III.C written out directly with 4x4 matrices and transforms3d Euler maths."""

    def __init__(self, gains):
        self.g = {k: np.asarray(v, np.float64) for k, v in gains.to_dict().items()}
        self.I = np.zeros(6)
        self.e_prev = None
        self.J = 0.0
        self.eps_prev = None

    def step(self, T_BS, contact, T_BT):
        g = self.g
        e = t2e(np.linalg.inv(e2t(contact)) @ e2t(g["reference_contact"]))
        self.I = np.clip(self.I + e, -g["int_clip"], g["int_clip"])
        de = np.zeros(6) if self.e_prev is None else e - self.e_prev
        self.e_prev = e
        u = g["kp"] * e + g["ki"] * self.I + g["kd"] * de
        U1 = e2t(u)
        p = t2e(np.linalg.inv(U1) @ np.linalg.inv(T_BS) @ T_BT)
        theta = np.rad2deg(np.arctan2(p[1], p[2]))
        r = np.linalg.norm(p[1:3])  # in the pushing plane (S'' yz), like the bearing
        eps = -theta
        if abs(eps) <= g["align_int_band"]:  # conditional integration (180 deg: every move, the paper's)
            self.J = self.J + eps
        deps = 0.0 if self.eps_prev is None else eps - self.eps_prev
        self.eps_prev = eps
        v_pid = g["align_kp"] * eps + g["align_ki"] * self.J + g["align_kd"] * deps
        v = np.clip(v_pid, -g["align_clip"], g["align_clip"])
        if r < g["approach_radius"]:  # the approach zone: target alignment off
            v = 0.0
        return T_BS @ U1 @ e2t(np.array([0, v, 0, 0, 0, 0])), theta, r


def _random_sequence(rng, n):
    """Sensor poses walking towards a target (crossing the 60 mm approach zone) and noisy contact poses."""
    W = np.asarray(frames.work_frame_matrix(), np.float64)
    T_BT = W @ e2t(np.array([0, 200, 400, 0, 0, 0.0]))
    start = np.array([0.0, rng.uniform(0, 200), rng.uniform(0, 200), rng.uniform(-180, 180), 0, 0])
    T_WS = e2t(start)
    target_w = np.array([0, 200, 400.0])
    seq = []
    for k in range(n):
        frac = k / (n - 1)
        pos = (1 - frac) * T_WS[:3, 3] + frac * (target_w - np.array([0, 10, 10]))
        heading = np.rad2deg(np.arctan2(-(target_w[1] - pos[1]), target_w[2] - pos[2]))
        a = heading + rng.normal(0, 10)
        T = W @ e2t(np.concatenate([pos + rng.normal(0, 1, 3), [a, rng.normal(0, 2), rng.normal(0, 2)]]))
        c = np.array([0, 0, rng.uniform(0.5, 4), rng.normal(0, 8), rng.normal(0, 8), 0])
        seq.append((T, c))
    return seq, T_BT


def _random_gains(rng):
    d = control.Gains.paper().to_dict()
    d["kp"] = list(rng.uniform(0, 1, 6))
    d["ki"] = list(rng.uniform(0, 0.3, 6))
    d["kd"] = list(rng.uniform(0, 0.3, 6))
    d["align_ki"] = float(rng.uniform(0, 0.05))
    d["align_int_band"] = float(rng.uniform(5, 40))
    return control.Gains.from_dict(d)


@pytest.mark.parametrize("seed", range(6))
def test_matches_independent_implementation(seed):
    rng = np.random.default_rng(seed)
    gains = control.Gains.paper() if seed < 3 else _random_gains(rng)
    seq, T_BT = _random_sequence(rng, 40)
    ref = RefController(gains)
    st = control.init_state()
    step = jax.jit(control.step)
    inside = outside = 0
    for T, c in seq:
        st, out = step(
            gains, st, jnp.asarray(T, jnp.float32), jnp.asarray(c, jnp.float32), jnp.asarray(T_BT, jnp.float32)
        )
        T_ref, theta, r = ref.step(T, c, T_BT)
        np.testing.assert_allclose(np.asarray(out.matrix)[:3, 3], T_ref[:3, 3], atol=MM_TOL)
        np.testing.assert_allclose(np.asarray(out.matrix)[:3, :3], T_ref[:3, :3], atol=ROT_TOL)
        np.testing.assert_allclose(float(out.distance), r, atol=MM_TOL)
        np.testing.assert_allclose(float(out.bearing), theta, atol=0.05)
        assert bool(out.aligning) == (r >= 60.0)
        inside += r < 60
        outside += r >= 60
        # The (6,) pose output describes the same transform, even at beta ~ -90 deg.
        np.testing.assert_allclose(np.asarray(g.pose_to_matrix(out.pose)), np.asarray(out.matrix), atol=MM_TOL)
    assert inside > 0 and outside > 0, "the sequence must cross the approach zone"


def test_pose_and_matrix_inputs_agree():
    rng = np.random.default_rng(7)
    seq, T_BT = _random_sequence(rng, 5)
    gains = control.Gains.paper()
    T, c = seq[0]
    _, a = control.step(gains, control.init_state(), jnp.asarray(T, jnp.float32), c, T_BT)
    _, b = control.step(
        gains,
        control.init_state(),
        g.matrix_to_pose(jnp.asarray(T, jnp.float32)),
        c,
        g.matrix_to_pose(jnp.asarray(T_BT, jnp.float32)),
    )
    np.testing.assert_allclose(np.asarray(a.matrix), np.asarray(b.matrix), atol=MM_TOL)


def test_first_step_semantics():
    """No derivative kick at the first move; the integral is clipped; alignment off inside the zone."""
    gains = control.Gains.paper()
    W = frames.work_frame_matrix()
    T = W @ g.pose_to_matrix(jnp.array([0, 0, 0, 0, 0, 0.0]))
    far = W @ g.pose_to_matrix(jnp.array([0, 200, 400, 0, 0, 0.0]))
    contact = jnp.array([0, 0, 2, 0, 0, 0.0])  # at the reference: e = 0
    st, out = control.step(gains, control.init_state(), T, contact, far)
    np.testing.assert_allclose(np.asarray(out.error), 0, atol=1e-5)
    # Bearing of (y, z) = (200, 400) in the work frame: sensor y = work y. eps = -theta.
    np.testing.assert_allclose(float(out.bearing), np.rad2deg(np.arctan2(200, 400)), atol=1e-3)
    np.testing.assert_allclose(float(out.align), np.clip(0.2 * -float(out.bearing), -5, 5), atol=1e-4)
    # Integral clip: a 10 mm depth error accumulates to at most 5 mm.
    deep = jnp.array([0, 0, 12, 0, 0, 0.0])
    for _ in range(4):
        st, out = control.step(gains, st, T, deep, far)
    np.testing.assert_allclose(float(st.integral[2]), -5.0, atol=1e-5)
    # Inside the approach zone the alignment output is zero, but its memory still updates.
    near = W @ g.pose_to_matrix(jnp.array([0, 30, 20, 0, 0, 0.0]))
    st2, out2 = control.step(gains, st, T, contact, near)
    assert not bool(out2.aligning) and float(out2.align) == 0.0
    assert float(st2.eps_prev) == pytest.approx(-float(out2.bearing), abs=1e-5)


def test_jit_vmap_with_per_trial_gains():
    rng = np.random.default_rng(3)
    B = 8
    gains_list = [_random_gains(rng) for _ in range(B)]
    batched = jax.tree.map(lambda *xs: jnp.stack(xs), *gains_list)
    seqs = [_random_sequence(rng, 3) for _ in range(B)]
    T = jnp.asarray(np.stack([s[0][0][0] for s in seqs]), jnp.float32)
    c = jnp.asarray(np.stack([s[0][0][1] for s in seqs]), jnp.float32)
    Tt = jnp.asarray(np.stack([s[1] for s in seqs]), jnp.float32)
    states = jax.vmap(lambda _: control.init_state())(jnp.arange(B))
    _, outs = jax.jit(jax.vmap(control.step))(batched, states, T, c, Tt)
    assert outs.matrix.shape == (B, 4, 4)
    for i in range(B):
        _, o = control.step(gains_list[i], control.init_state(), T[i], c[i], Tt[i])
        np.testing.assert_allclose(np.asarray(outs.matrix[i]), np.asarray(o.matrix), atol=1e-4)


def test_jvp_wrt_gains_matches_central_differences():
    rng = np.random.default_rng(11)
    seq, T_BT = _random_sequence(rng, 12)
    with jax.enable_x64(True):
        gains = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), control.Gains.paper())
        seq64 = [(jnp.asarray(T), jnp.asarray(c)) for T, c in seq]
        T_BT64 = jnp.asarray(T_BT)

        def final_position(gs):
            st = control.init_state(jnp.float64)
            out = None
            for T, c in seq64:
                st, out = control.step(gs, st, T, c, T_BT64)
            return out.matrix[:3, 3]

        direction = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)) * 0.01, gains)
        _, tangent = jax.jvp(final_position, (gains,), (direction,))
        plus = final_position(jax.tree.map(lambda x, d: x + FD_STEP * d, gains, direction))
        minus = final_position(jax.tree.map(lambda x, d: x - FD_STEP * d, gains, direction))
        fd = (plus - minus) / (2 * FD_STEP)
        assert np.all(np.isfinite(np.asarray(tangent)))
        np.testing.assert_allclose(np.asarray(tangent), np.asarray(fd), rtol=FD_RTOL, atol=1e-6)


def test_target_offset():
    W = frames.work_frame_matrix()
    T = W @ g.pose_to_matrix(jnp.array([0, 0, 0, 0, 0, 0.0]))
    tgt = W @ g.pose_to_matrix(jnp.array([0, 3, 15, 0, 0, 0.0]))
    d, y = control.target_offset(T, tgt)
    assert float(d) == pytest.approx(np.hypot(3, 15), abs=1e-3)
    assert float(y) == pytest.approx(3.0, abs=1e-3)
    # Both live in the pushing plane: a target 4 mm above the tip centre (work x, the surface normal)
    # changes neither the distance nor y_targ; the sensor's own turn does count.
    above = W @ g.pose_to_matrix(jnp.array([4, -3, 15, 0, 0, 0.0]))
    d, y = control.target_offset(T, above)
    assert float(d) == pytest.approx(np.hypot(3, 15), abs=1e-3)
    assert float(y) == pytest.approx(3.0, abs=1e-3)
    turned = W @ g.pose_to_matrix(jnp.array([0, 0, 0, 90, 0, 0.0]))  # central axis along work -y
    d, y = control.target_offset(turned, tgt)
    assert float(y) == pytest.approx(15.0, abs=1e-3)


def test_gains_validation_and_file_round_trip(tmp_path):
    with pytest.raises(ValueError, match=r"gains: unknown key\(s\) \['kq'\]"):
        control.Gains.from_dict({**control.Gains.paper().to_dict(), "kq": 1})
    with pytest.raises(ValueError, match=r"gains.kp: too few items"):
        control.Gains.from_dict({**control.Gains.paper().to_dict(), "kp": [1, 2]})
    with pytest.raises(ValueError, match="gains.stop_radius: must be > 0"):
        control.Gains.from_dict({**control.Gains.paper().to_dict(), "stop_radius": -1})
    p = tmp_path / "g.json"
    control.save_gains(control.Gains.paper(), p)
    back = control.load_gains(p)
    for a, b in zip(jax.tree.leaves(back), jax.tree.leaves(control.Gains.paper()), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("field", sorted(control.REMOVED_FIELDS))
def test_gains_files_naming_a_removed_extension_are_refused(field, tmp_path):
    """The extensions that measured no better are gone; an old file naming one says so and what is kept."""
    p = tmp_path / "old.yaml"
    p.write_text(yaml.safe_dump({"gains": {**control.Gains.paper().to_dict(), field: 0.0}}))
    with pytest.raises(
        ValueError, match=rf"gains.{field}: this field was removed .* align_int_band and gain schedules"
    ):
        control.load_gains(p)


def test_gains_are_checked_in_float32_and_strictly():
    d = control.Gains.paper().to_dict()
    for field, value, words in (
        ("align_kp", 1e39, "float32"),
        ("align_kp", "1.5", "expected a number"),
        ("align_kp", True, "expected a number"),
        ("kp", [0, 0, 0.9, 0.9, "x", 0], r"kp\[4\]"),
        ("int_clip", [5, 5, -5, 25, 25, 25], "int_clip: every channel must be >= 0"),
        ("align_int_band", 190.0, r"must be in \[0, 180\]"),
    ):
        with pytest.raises(ValueError, match=words):
            control.Gains.from_dict({**d, field: value})


def test_alignment_integral_only_inside_its_band():
    """align_int_band: the integral sums a bearing error only within +-band (180 = every move, the paper)."""
    W = frames.work_frame_matrix()
    T = W @ g.pose_to_matrix(jnp.array([0, 0, 0, 0, 0, 0.0]))
    contact = jnp.array([0, 0, 2, 0, 0, 0.0])
    near_axis = W @ g.pose_to_matrix(jnp.array([0, 20, 300, 0, 0, 0.0]))  # ~4 deg off the axis
    behind = W @ g.pose_to_matrix(jnp.array([0, 100, -300, 0, 0, 0.0]))  # ~160 deg off
    d = control.Gains.paper().to_dict()
    d.pop("align_int_band")  # files from before the field load as the paper's PID
    assert float(control.Gains.from_dict(d).align_int_band) == 180.0
    for band, want_behind in ((180.0, True), (10.0, False)):
        gains = control.Gains.from_dict({**d, "align_ki": 0.01, "align_int_band": band})
        st, out = control.step(gains, control.init_state(), T, contact, behind)
        eps_behind = -float(out.bearing)
        assert abs(eps_behind) > 150
        assert float(st.align_integral) == pytest.approx(eps_behind if want_behind else 0.0, abs=1e-3)
        st2, out = control.step(gains, st, T, contact, near_axis)
        assert float(st2.align_integral) - float(st.align_integral) == pytest.approx(-float(out.bearing), abs=1e-4)
    with pytest.raises(ValueError, match=r"gains.align_int_band: must be in \[0, 180\]"):
        control.Gains.from_dict({**d, "align_int_band": -1})
