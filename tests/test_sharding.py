"""mjx_push.engine.sharding: padding and slicing helpers, and sharded trial batches identical to one device.

The two-device check runs in a child process: ``XLA_FLAGS=--xla_force_host_platform_device_count=2``
must be set before jax is imported. It runs 3 trials (an odd count, so the
padding to the device count is exercised) of a few moves once on one device
and once split over two, and compares every result and record exactly. The
one-device run uses chunks of 2, the per-device batch of the split run.

``--xla_cpu_multi_thread_eigen=false``: XLA's CPU backend hands small matrix
products to Eigen's thread pool, which it splits by the threads each host
device gets, so the summation order (and the last bit) of a product depends
on the device count. Measured without the flag: y_targ 0.004-0.01 mm apart
after 3 moves, on the trials of both devices; with it, bit-identical.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push.engine import sharding

ROOT = Path(__file__).resolve().parents[1]


def test_pad_unpad_roundtrip():
    tree = {"a": jnp.arange(5.0), "b": jnp.arange(10).reshape(5, 2)}
    padded, n = sharding.pad(tree, 4)
    assert n == 5 and padded["a"].shape == (8,) and padded["b"].shape == (8, 2)
    np.testing.assert_array_equal(padded["a"][5:], [4.0, 4.0, 4.0])  # padding repeats the last trial
    back = sharding.unpad(padded, n)
    np.testing.assert_array_equal(back["b"], tree["b"])
    same, n = sharding.pad(tree, 5)
    assert n == 5 and same["a"].shape == (5,)


def test_batch_size_needs_one_leading_axis():
    with pytest.raises(ValueError, match="leading"):
        sharding.batch_size({"a": jnp.zeros(3), "b": jnp.zeros(4)})


def test_padded_size_and_tile():
    assert [sharding.padded_size(n, 4) for n in (1, 4, 5, 8)] == [4, 4, 8, 8]
    t = sharding.tile({"x": jnp.arange(3)}, 7)
    np.testing.assert_array_equal(t["x"], [0, 1, 2, 0, 1, 2, 0])


def test_process_slice_covers_every_trial_once():
    for n, count in ((10, 3), (2, 4), (7, 1)):
        parts = [sharding.process_slice(n, i, count) for i in range(count)]
        idx = np.concatenate([np.arange(n)[s] for s in parts])
        np.testing.assert_array_equal(idx, np.arange(n))
        sizes = [s.stop - s.start for s in parts]
        assert max(sizes) - min(sizes) <= 1
    with pytest.raises(ValueError):
        sharding.process_slice(5, 3, 3)


def test_single_device_mesh_runs_a_function():
    import jax

    mesh = sharding.local_mesh()

    def fn(model, prisms, p, extra):
        return p * model, p + 1

    f = sharding.sharded_batch_fn(jax.jit(jax.vmap(fn, in_axes=(None, None, 0, None))), mesh)
    a, b = f(jnp.float32(2.0), None, jnp.arange(3.0), None)
    np.testing.assert_array_equal(a, [0, 2, 4])
    np.testing.assert_array_equal(b, [1, 2, 3])


_TWO_DEVICES = textwrap.dedent(
    """
    import dataclasses, jax, numpy as np
    assert len(jax.devices()) == 2, jax.devices()
    from mjx_push import control, engine, randomize, trial
    from mjx_push.engine import batch, programs, sharding
    from mjx_push.placement import Placement
    from mjx_push.scenes import catalog
    from mjx_push.scenario import Randomization

    scene = engine.build_scene(catalog.BUILTIN_OBJECTS["blue_square"])
    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=3)
    specs = [randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", off, ang))
             for off, ang in ((-10.0, 0.0), (0.0, 20.0), (10.0, -20.0))]
    params = randomize.draw_params(scene, specs, control.Gains.paper(), Randomization(), 3)
    # One device, chunks of 2 (trials 0-1, then 2 padded with a repeat) against the 3 trials padded to 4 and
    # split over 2 devices (0-1 | 2 + repeat): the same per-device batch, so the same arithmetic.
    base = programs.batch_fn(scene.static, cfg, "oracle")
    run = lambda chunk, shard: batch.run_chunks(base, scene.mjx_model, scene.prisms, batch.padded(params, chunk), chunk,
                                                3, progress=False, shard=shard)  # noqa: E731
    one = run(2, False)
    two = engine.run_trials(scene, params, cfg, engine.RunOptions(progress=False))  # default: sharded over 2
    two = (two.results, two.records)
    assert run(4, True)[0]["status"].tolist() == two[0]["status"].tolist()
    fn = sharding.cached_sharded_batch_fn(base)
    assert fn.mesh.devices.size == 2
    res, _ = fn(scene.mjx_model, scene.prisms, params, None)
    assert len(res.status.sharding.device_set) == 2, res.status.sharding
    for part in (0, 1):
        for k in one[part]:
            a, b = np.asarray(one[part][k]), np.asarray(two[part][k])
            assert a.shape == b.shape and a.shape[0] == 3, (k, a.shape, b.shape)
            assert np.array_equal(a, b), (k, float(np.max(np.abs(a.astype(float) - b.astype(float)))))
    assert np.mean(np.asarray(one[1]["contact_true"])[:, :, 0] > 0) > 0.5, "the tip must push the object"
    print("SHARDED_OK")
    """
)


def test_sharded_trials_identical_to_one_device():
    env = dict(
        os.environ,
        JAX_PLATFORMS="cpu",
        XLA_FLAGS="--xla_force_host_platform_device_count=2 --xla_cpu_multi_thread_eigen=false",
        MJX_PUSH_CACHE_DIR="off",
    )
    r = subprocess.run(
        [sys.executable, "-c", _TWO_DEVICES], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900
    )
    assert r.returncode == 0 and "SHARDED_OK" in r.stdout, r.stdout[-2000:] + r.stderr[-4000:]
