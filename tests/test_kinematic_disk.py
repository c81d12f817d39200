"""End-to-end check without physics: a kinematic 35 mm disk pushed along the line of centres.

Each move is the paper's robot abstraction: go to the commanded pose, tap 10 mm
forward (pushing the disk so that the tip never sinks deeper than the gel's
compliance allows), observe the contact there, back off 5 mm; the robot then
reports its pose (the controller's ^B P_S). The feature frame F has its z axis
along the contact normal into the disk and its x axis vertical.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push import control, frames

DISK_R = 35.0
TIP_R = 20.0
COMPLIANCE_MM = 2.5  # deepest indentation before the disk slides
MAX_MOVES = 150
Y_TARG_MAX = 5.0

STARTS = {
    "start1": (0, 0, 0, 0, 0, 0),
    "start2": (0, 0, 200, -150, 0, 0),
    "start3": (0, 200, 150, 45, 0, 0),
}


def _contact(T, o):
    c = np.asarray(T[:3, 3])
    d = c - o
    d[2] = 0.0
    dist = np.linalg.norm(d)
    n = d / dist
    z_F = -n
    s_x, s_z = np.asarray(T[:3, 0]), np.asarray(T[:3, 2])
    y_F = np.cross(z_F, s_x)
    y_F /= np.linalg.norm(y_F)
    x_F = np.cross(y_F, z_F)
    a = np.array([x_F @ s_z, y_F @ s_z, z_F @ s_z])
    alpha = np.degrees(np.arctan2(-a[1], np.hypot(a[0], a[2])))
    beta = np.degrees(np.arctan2(a[0], a[2]))
    return np.array([0, 0, TIP_R + DISK_R - dist, alpha, beta, 0.0])


def _push(T, o):
    """Tap forward 10 mm in 0.5 mm steps; the disk moves along the line of centres."""
    axis = np.asarray(T[:3, 2])
    c = np.asarray(T[:3, 3]).copy()
    for _ in range(20):
        c = c + 0.5 * axis
        d = o - c
        d[2] = 0.0
        dist = np.linalg.norm(d)
        if TIP_R + DISK_R - dist > COMPLIANCE_MM:
            o = o + d / dist * (TIP_R + DISK_R - COMPLIANCE_MM - dist)
    T_fwd = np.asarray(T).copy()
    T_fwd[:3, 3] = c
    return T_fwd, o


@pytest.mark.parametrize("start", list(STARTS))
def test_paper_gains_push_disk_to_target(start):
    gains = control.Gains.paper()
    T = np.asarray(frames.work_pose_to_base_matrix(jnp.asarray(STARTS[start], jnp.float32)), np.float64)
    T_BT = frames.work_pose_to_base_matrix(jnp.array([0, 200, 400, 0, 0, 0.0]))
    o = np.asarray(T[:3, 3] + T[:3, 2] * (TIP_R + DISK_R - 0.5))
    step = jax.jit(control.step)
    st = control.init_state()
    for move in range(1, MAX_MOVES + 1):  # noqa: B007 (the count is reported after the loop)
        T_fwd, o = _push(T, o)
        contact = _contact(T_fwd, o)
        T_back = T_fwd.copy()
        T_back[:3, 3] -= 5.0 * T_fwd[:3, 2]
        dist, y_targ = control.target_offset(jnp.asarray(T_back, jnp.float32), T_BT)
        if float(dist) < float(gains.stop_radius):
            break
        st, out = step(gains, st, jnp.asarray(T_back, jnp.float32), jnp.asarray(contact, jnp.float32), T_BT)
        T = np.asarray(out.matrix, np.float64)
        assert np.all(np.isfinite(T))
    else:
        pytest.fail(f"{start}: did not reach the target in {MAX_MOVES} moves (distance {float(dist):.1f} mm)")
    print(f"{start}: y_targ {float(y_targ):.2f} mm, {move} moves")
    assert float(y_targ) < Y_TARG_MAX, f"{start}: y_targ {float(y_targ):.2f} mm after {move} moves"
