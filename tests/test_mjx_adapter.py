"""mjx_adapter: refuses other MJX releases, pins the upstream sources it edits, leaves forward simulation bit for bit
MJX's (the golden trials, both surfaces kinds), and gives finite, correct derivatives on the elliptic cone.

The derivative checks use a small scene of their own (a box on a plane pushed by a sphere on a slide joint, compiled in
seconds); the closed-loop checks are in ``test_tuning_gradients.py``.
"""

import dataclasses
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from mujoco import mjx

from mjx_push import control, engine, mjx_adapter, randomize, trial
from mjx_push.scenario import Randomization
from mjx_push.scenes import catalog

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
sys.path.insert(0, str(GOLDEN_DIR))

from golden_cases import MAX_MOVES, specs_of  # noqa: E402

#: A 0.2 kg box (50 mm half-size) on a plane, friction 0.5, pushed along x by a 20 mm sphere on a slide joint under a
#: velocity actuator; the sphere starts GAP_MM from the box. Elliptic cone, Newton 4 / 4 (MJX's loop runs to its cap).
BOX_XML = """
<mujoco>
  <option timestep="0.005" cone="{cone}" iterations="4" ls_iterations="4"/>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1" friction="0.5"/>
    <body name="box" pos="0 0 0.05"><freejoint/><geom type="box" size="0.05 0.05 0.05" mass="0.2"/></body>
    <body name="pusher" pos="{x0} 0 0.05">
      <joint name="slide" type="slide" axis="1 0 0"/><geom type="sphere" size="0.02" mass="0.1" contype="2"/>
    </body>
  </worldbody>
  <actuator><velocity joint="slide" kv="5"/></actuator>
</mujoco>
"""
GAP_MM = 5.0
STEPS = 100
SPEED = 0.3  # m/s


def _box_model(cone="elliptic", gap_mm=GAP_MM):
    x0 = -(0.05 + 0.02 + gap_mm / 1000.0)
    return mjx.put_model(mujoco.MjModel.from_xml_string(BOX_XML.format(cone=cone, x0=x0)))


def _box_x(m, steps=STEPS):
    """Box x (m) after ``steps`` steps of the pusher driven at speed ``v``."""

    def f(v):
        d = mjx.make_data(m).replace(ctrl=jnp.full(m.nu, v))
        d = jax.lax.scan(lambda d, _: (mjx.step(m, d), None), d, None, length=steps)[0]
        return d.qpos[0]

    return f


def test_refuses_other_versions(monkeypatch):
    monkeypatch.setattr(mjx_adapter, "installed_versions", lambda: {"mujoco-mjx": "3.18.0", "mujoco": "3.17.0"})
    with pytest.raises(mjx_adapter.MJXVersionError, match="mujoco-mjx 3.18.0 is installed, 3.17.0 expected"):
        with mjx_adapter.differentiable_solver():
            pass
    assert not mjx_adapter.supported()


def test_upstream_sources_are_the_ones_the_edits_were_written_for(monkeypatch):
    """Fails when MJX's solver, constraint rows, step or norm change: the edits would then need re-deriving."""
    assert mjx_adapter.upstream_digests() == mjx_adapter.RECORDED_DIGESTS
    monkeypatch.setitem(mjx_adapter.RECORDED_DIGESTS, "solver._linesearch", "0" * 64)
    with pytest.raises(mjx_adapter.MJXVersionError, match="solver._linesearch"):
        with mjx_adapter.differentiable_solver():
            pass


def test_the_context_is_explicit_and_restores_mjx():
    from mujoco.mjx._src import constraint, solver

    before = (solver.solve, constraint.make_constraint, mjx.step)
    assert solver.solve.__code__.co_filename == solver.__file__  # importing the adapter changed nothing
    with mjx_adapter.differentiable_solver(
        fixed_iterations=True, checkpoint_steps=True, smoothing=mjx_adapter.ContactSmoothing(2.0)
    ):
        assert solver.solve is not before[0] and mjx.step is not before[2]
    assert (solver.solve, constraint.make_constraint, mjx.step) == before


def test_safe_sqrt_has_sqrts_values_and_a_zero_derivative_at_zero():
    x = jnp.asarray([0.0, -0.0, 1e-40, 1e-12, 0.25, 3.0, -1.0], jnp.float32)
    got, want = np.asarray(mjx_adapter.safe_sqrt(x)), np.asarray(jnp.sqrt(x))
    np.testing.assert_array_equal(got.view(np.uint32)[:-1], want.view(np.uint32)[:-1])  # bits, signed zeros too
    assert np.isnan(got[-1]) and np.isnan(want[-1])
    d = np.asarray(jax.vmap(jax.grad(mjx_adapter.safe_sqrt))(x[3:6]))  # (XLA's CPU flushes 1e-40 to 0)
    np.testing.assert_allclose(d, 0.5 / np.sqrt(np.asarray(x[3:6], np.float64)), rtol=1e-6)
    assert float(jax.grad(mjx_adapter.safe_sqrt)(jnp.float32(0.0))) == 0.0


def test_the_friction_norm_needs_no_edit():
    """``_update_constraint``'s norm of the friction components is ``math.norm``, already finite at zero."""
    from mujoco.mjx._src import math as mjx_math

    for v in (jnp.zeros(5), jnp.asarray([1e-9, 0, 0, 0, 0.0])):
        assert np.all(np.isfinite(np.asarray(jax.grad(mjx_math.norm)(v))))


@pytest.mark.skipif(jax.default_backend() != "cpu", reason="bit-identity is a CPU property")
@pytest.mark.parametrize("name, fixed", [("blue_square_planar", False), ("hexagon_convex", True)])
def test_trials_traced_with_the_patch_are_bit_identical_to_unpatched_mjx(name, fixed):
    """The golden trials (unpatched MJX, pinned bit for bit by test_golden.py) traced through ``trial.run_trial``
    inside the adapter: same statuses, moves, y_targ and final poses to the bit. ``hexagon_convex`` (a convex and a
    concave trial) also runs the solver's fixed-trip loop of the reverse-mode programs in place of its while loop."""
    obj, specs, seed = specs_of(name)
    scene = engine.build_scene(catalog.get_object(obj))
    params = randomize.draw_params(scene, specs, control.Gains.paper(), Randomization(), seed)
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=MAX_MOVES)
    one = mjx_adapter.traced_with(
        lambda m, pr, p: trial.run_trial(m, scene.static, pr, p, cfg)[0], fixed_iterations=fixed
    )
    r = jax.jit(jax.vmap(one, in_axes=(None, None, 0)))(scene.mjx_model, scene.prisms, params)
    want = json.loads((GOLDEN_DIR / "golden.json").read_text())["cases"][name]
    for k in ("status", "moves"):
        np.testing.assert_array_equal(np.asarray(getattr(r, k)), np.asarray(want[k]), err_msg=k)
    for k in ("y_targ_mm", "distance_mm", "T_sensor_w", "T_object_w"):
        np.testing.assert_array_equal(np.asarray(getattr(r, k), np.float32), np.asarray(want[k], np.float32), err_msg=k)


def test_elliptic_tangents_are_nan_in_mjx_and_finite_and_correct_through_the_adapter():
    """The box push in float64: MJX's jvp is NaN; the adapter's jvp agrees with central differences (step 1e-4 m/s:
    below it the solver's stopping tests make the realisation's value step by ~1e-9, which FD then sees) and its
    reverse mode (fixed-trip loop) with the jvp."""
    with jax.enable_x64(True):
        f = _box_x(_box_model(gap_mm=0.0))
        h = 1e-4

        def all_of(v):
            t_plain = jax.jvp(f, (v,), (1.0,))[1]
            with mjx_adapter.differentiable_solver():
                x, t = jax.jvp(f, (v,), (1.0,))
            with mjx_adapter.differentiable_solver(fixed_iterations=True):
                g = jax.grad(f)(v)
            fd = jnp.diff(jax.vmap(f)(v + jnp.asarray([-h, h]))) / (2 * h)
            return t_plain, x, t, g, fd[0]

        t_plain, x, t, g, fd = jax.jit(all_of)(jnp.float64(SPEED))
    assert np.isnan(float(t_plain)) and float(x) > 1e-3
    assert float(t) == pytest.approx(float(fd), rel=0.05)
    assert float(g) == pytest.approx(float(t), rel=1e-6)


def test_contact_smoothing_leaves_values_and_gives_a_gradient_before_contact():
    """The sphere is still ~3 mm short of the box after 8 steps: without smoothing the box's derivative w.r.t. the
    pusher's speed is all but 0 (no contact, no constraint row); with contacts from distance (width 10 mm) it is
    positive (faster -> closer -> pushed harder), in forward and reverse mode alike. The values stay MJX's."""
    f = _box_x(_box_model(gap_mm=GAP_MM), steps=8)
    smooth = mjx_adapter.ContactSmoothing(width_mm=10.0)

    def all_of(v):
        x = f(v)
        with mjx_adapter.differentiable_solver():
            _, t0 = jax.jvp(f, (v,), (1.0,))
        with mjx_adapter.differentiable_solver(smoothing=smooth):
            x1, t1 = jax.jvp(f, (v,), (1.0,))
        with mjx_adapter.differentiable_solver(fixed_iterations=True, smoothing=smooth):
            g1 = jax.grad(f)(v)
        return x, t0, x1, t1, g1

    x, t0, x1, t1, g1 = jax.jit(all_of)(jnp.float32(0.1))
    assert float(x1) == float(x)
    # without contact the box feels the pusher only through the solver's shared line-search step (~1e-14)
    assert float(t1) > 0 and float(t1) > 1e6 * abs(float(t0))
    assert float(g1) == pytest.approx(float(t1), rel=1e-4)
