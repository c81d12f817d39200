"""The push scene in C MuJoCo, one trial at a time: the simulated robot behind the hardware interface.

It plays the same robot abstraction as :mod:`mjx_push.trial` (smooth move to a
pose, 10 mm tap, settle, 5 mm back-off, with the same substep counts and
profiles) on an ``mujoco.MjData``, so it serves as the simulated twin of the
UR5 for the deploy path, as the CPU baseline in ``benchmarks/``, and as a
cross-check of the MJX trial.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_push import contact, control, perception, surface_follow, trial
from mjx_push.motion import free_body_matrix_mm, waypoints


class PushTwin:
    """A single push scene in C MuJoCo driven like the robot: ``reset``, ``move_to``, ``tap``."""

    def __init__(
        self, mj_model: mujoco.MjModel, static: trial.SceneStatic, cfg: trial.TrialConfig = trial.TrialConfig()
    ):
        self.model = mj_model
        self.data = mujoco.MjData(mj_model)
        self.static = static
        self.cfg = cfg
        self.T = np.eye(4)
        self._back_mm = cfg.tap_back_mm

    def set_surface(self, hfield_data) -> None:
        """Swap the surface (``scenes.surfaces.hfield_data``) in place."""
        self.model.hfield_data[:] = np.asarray(hfield_data, np.float32)

    def reset(self, object_qpos, T_start) -> None:
        """Place the object (free-joint qpos, m / quat) and the tip at ``T_start`` (mm); let physics settle."""
        mujoco.mj_resetData(self.model, self.data)
        a = self.static.object_qpos_adr
        self.data.qpos[a : a + 7] = object_qpos
        self.T = np.asarray(T_start, np.float64).copy()
        self._follow(self.T, self.T, self.cfg.initial_settle_substeps)

    def _follow(self, T0, T1, n) -> None:
        pos, quat = waypoints(T0, T1, n)
        m = self.static.mocap_id
        for p, q in zip(pos, quat, strict=True):
            self.data.mocap_pos[m] = p
            self.data.mocap_quat[m] = q
            mujoco.mj_step(self.model, self.data)

    def move_to(self, T) -> None:
        """Smooth straight move of the sensor to base-frame ``T`` (mm)."""
        T = np.asarray(T, np.float64)
        self._follow(self.T, T, self.cfg.move_substeps)
        self.T = T.copy()

    def tap(self, forward_mm: float | None = None, back_mm: float | None = None) -> np.ndarray:
        """Tap along the sensor axis; returns the sensor pose at the deepest point (mm), where the image is taken.

        Afterwards the sensor rests ``back_mm`` behind that point; call
        :meth:`finish_tap` after observing (the trial observes between the two).
        """
        fwd = self.cfg.tap_forward_mm if forward_mm is None else forward_mm
        T_fwd = self.T.copy()
        T_fwd[:3, 3] += fwd * self.T[:3, 2]
        self._follow(self.T, T_fwd, self.cfg.tap_substeps)
        self._follow(T_fwd, T_fwd, self.cfg.settle_substeps)
        self.T = T_fwd
        self._back_mm = self.cfg.tap_back_mm if back_mm is None else back_mm
        return T_fwd.copy()

    def finish_tap(self) -> np.ndarray:
        """Back off after :meth:`tap`; returns the robot's pose at the end of the move (mm)."""
        T_back = self.T.copy()
        T_back[:3, 3] -= self._back_mm * self.T[:3, 2]
        self._follow(self.T, T_back, self.cfg.back_substeps)
        self.T = T_back
        return T_back.copy()

    def object_matrix(self) -> np.ndarray:
        """^B T_O (mm) from the free joint."""
        return free_body_matrix_mm(self.data.qpos, self.static.object_qpos_adr)

    def object_speed_m_s(self) -> float:
        a = self.static.object_qvel_adr
        return float(np.linalg.norm(self.data.qvel[a : a + 3]))


def run_closed_loop(tw: PushTwin, p, prisms, step_fn=None, contact_fn=None, noise_fn=None):
    """One closed-loop trial in C MuJoCo with the same controller and oracle as the MJX trial.

    ``p`` is one trial's :class:`trial.TrialParams` as NumPy (friction, mass
    and CoM applied here; the surface must already be set). Returns
    ``(status, moves, y_targ_mm, distance_mm)`` with ``trial`` status codes.
    """
    step_fn = step_fn or jax.jit(control.step)
    contact_fn = contact_fn or jax.jit(lambda T, T_obj, pr: contact.contact_pose(T, T_obj, pr)[0])
    noise_fn = noise_fn or jax.jit(perception.oracle)
    m, st = tw.model, tw.static
    m.pair_friction[list(st.tip_object_pair_ids), :2] = float(p.tip_friction)
    m.pair_friction[list(st.object_surface_pair_ids), :2] = float(p.surface_friction)
    b = st.object_body_id
    m.body_mass[b] *= float(p.mass_scale)
    m.body_inertia[b] *= float(p.mass_scale)
    m.body_ipos[b] += np.asarray(p.com_offset_mm) / 1000.0
    try:
        tw.reset(p.object_qpos, p.T_start)
        ctrl = control.init_state()
        T_cmd = np.asarray(p.T_start, np.float64)
        hold = surface_follow.holder(np, np.asarray(p.hfield_data, np.float64), st, T_cmd)
        T_target = jnp.asarray(p.T_target, jnp.float32)
        lost = 0
        for k in range(tw.cfg.max_moves):
            tw.move_to(T_cmd)
            T_fwd = tw.tap()
            c = contact_fn(jnp.asarray(T_fwd, jnp.float32), jnp.asarray(tw.object_matrix(), jnp.float32), prisms)
            seen = noise_fn(
                c, perception.OracleNoise(jnp.asarray(p.noise.sd)), jax.random.fold_in(jnp.asarray(p.key), k)
            )
            T_back = tw.finish_tap()
            dist, y = control.target_offset(jnp.asarray(T_back, jnp.float32), T_target)
            if not np.all(np.isfinite(tw.data.qpos)) or tw.object_speed_m_s() > tw.cfg.diverged_speed_m_s:
                return trial.DIVERGED, k + 1, float(y), float(dist)
            if float(dist) < float(p.gains.stop_radius):
                return trial.REACHED, k + 1, float(y), float(dist)
            lost = lost + 1 if float(c[2]) < tw.cfg.lost_contact_depth_mm else 0
            if lost >= tw.cfg.lost_contact_moves:
                return trial.LOST_CONTACT, k + 1, float(y), float(dist)
            gains = jax.tree.map(jnp.asarray, p.gains)
            ctrl, out = step_fn(gains, ctrl, jnp.asarray(T_back, jnp.float32), seen, T_target)
            T_cmd = np.asarray(out.matrix, np.float64)
            if tw.cfg.follow_surface:
                T_cmd = hold(T_cmd)
        return trial.MAX_MOVES, tw.cfg.max_moves, float(y), float(dist)
    finally:
        m.body_ipos[b] -= np.asarray(p.com_offset_mm) / 1000.0
        m.body_inertia[b] /= float(p.mass_scale)
        m.body_mass[b] /= float(p.mass_scale)
