"""The engine: one entry point runs trials as fixed batches or a refilling pool, sized for the device.

The layout follows the device (a pool on the CPU, fixed batches on an accelerator until the trials exceed one
batch) and the CNN's width follows the device's memory; both layouts give the same trials.
"""

import numpy as np
import pytest
from conftest import no_randomization

from mjx_push import control, engine, experiments, randomize, trial
from mjx_push.engine import layout
from mjx_push.engine.options import RunOptions
from mjx_push.placement import Placement
from mjx_push.tactile import pipeline

#: The shipped CNN's architecture (what its memory per trial follows from).
CNN_CONFIG = {"input_size": 128, "filters": 248}
GIB = 2**30


def test_cnn_width_follows_the_devices_memory():
    per_trial = layout.cnn_trial_bytes(CNN_CONFIG)
    assert per_trial == 2 * 128 * 128 * 248 * 4  # the widest layer's input and output, float32
    h100, h200 = 80 * GIB, 141 * GIB
    w100 = layout.max_width("gpu", "cnn", CNN_CONFIG, h100)
    assert w100 == int(layout.MEMORY_FRACTION * h100 // per_trial) and 500 < w100 < 700
    assert layout.max_width("gpu", "cnn", CNN_CONFIG, h200) > w100  # more memory, a wider batch
    assert layout.max_width("gpu", "oracle", CNN_CONFIG, h100) == layout.ACCELERATOR_WIDTH
    assert layout.max_width("cpu", "cnn", CNN_CONFIG, 24 * GIB) == layout.CPU_WIDTH
    assert layout.max_width("gpu", "cnn", CNN_CONFIG, GIB) >= 1  # never zero


def test_the_shipped_cnn_config_is_what_the_width_is_computed_from():
    _, _, meta = pipeline.load_default()
    assert {k: meta["cnn_config"][k] for k in CNN_CONFIG} == CNN_CONFIG


@pytest.mark.parametrize("n, backend, want", [
    (210, "cpu", ("pool", 32)), (6, "cpu", ("pool", 2)), (1, "cpu", ("pool", 1)),
    (300, "gpu", ("batch", 300)), (5000, "gpu", ("pool", 4096)), (9000, "gpu", ("pool", 4096)),
])
def test_auto_layout_by_backend_and_size(n, backend, want):
    cap = layout.CPU_WIDTH if backend == "cpu" else layout.ACCELERATOR_WIDTH
    got = layout.choose(n, RunOptions(), backend, cap)
    assert (got.kind, got.width) == want


def test_asked_for_layouts_and_balanced_chunks():
    assert layout.choose(210, RunOptions(chunk=30), "cpu", 32) == layout.Layout("batch", 30)
    assert layout.choose(10, RunOptions(slots=64), "gpu", 4096) == layout.Layout("pool", 10)
    c = layout.choose(2341, RunOptions(layout="batch"), "gpu", 512).width
    assert c <= 512 and c * -(-2341 // c) - 2341 < -(-2341 // c)  # balanced: under one pad a chunk
    assert layout.choose(100, RunOptions(), "gpu", 4096, devices=2) == layout.Layout("batch", 100)
    with pytest.raises(ValueError, match="at least one trial"):
        layout.choose(0, RunOptions(), "cpu", 32)


@pytest.mark.parametrize("kw, words", [
    ({"chunk": 0}, "chunk"), ({"slots": -1}, "slots"), ({"chunk": 4, "slots": 4}, "give one of them"),
    ({"layout": "pool", "chunk": 4}, "pool's width is slots"), ({"perception": "camera"}, "perception"),
    ({"chunk": True}, "chunk"), ({"chunk_moves": 1.5}, "chunk_moves"),
])
def test_run_options_refuse_bad_values(kw, words):
    with pytest.raises(ValueError, match=words):
        RunOptions(**kw)


def test_batch_and_pool_run_the_same_trials(blue_scene, small_cfg):
    """The engine's two layouts: equal statuses and moves, final poses to float32 summation order."""
    specs = [randomize.TrialSpec("planar", experiments.STARTS_W["start1"], (0, 40, 160, 0, 0, 0),
                                 Placement("face", o, 0.0)) for o in (-10.0, 0.0, 10.0)]
    params = randomize.draw_params(blue_scene, specs, control.Gains.paper(), no_randomization(), 4)
    cfg = trial.TrialConfig(max_moves=40)
    b = engine.run_trials(blue_scene, params, cfg, RunOptions(layout="batch", progress=False))
    p = engine.run_trials(blue_scene, params, cfg, RunOptions(layout="pool", slots=2, chunk_moves=7, progress=False))
    assert b.stats["layout"] == "batch" and p.stats["layout"] == "pool" and p.stats["width"] == 2
    np.testing.assert_array_equal(p.results["status"], b.results["status"])
    np.testing.assert_array_equal(p.results["moves"], b.results["moves"])
    # float32 sums in another order: the objects end within a couple of mm (tests/test_pool.py's tolerance)
    np.testing.assert_allclose(p.results["T_object_w"][:, :3, 3], b.results["T_object_w"][:, :3, 3], atol=2.0)
    assert b.n == 3 and set(b.status_names) <= set(trial.STATUS_NAMES)
    assert b.summary()["trials"] == 3 and b.records["active"].shape == (3, 40)


def test_a_program_refuses_params_of_another_size(blue_scene):
    specs = [randomize.TrialSpec("planar", experiments.STARTS_W["start1"], experiments.TARGET_W, Placement())]
    params = randomize.draw_params(blue_scene, specs * 2, control.Gains.paper(), no_randomization(), 0)
    program = engine.prepare(blue_scene, trial.TrialConfig(max_moves=2), params, RunOptions(layout="batch"))
    with pytest.raises(ValueError, match="prepared for 2"):
        program.run(randomize.draw_params(blue_scene, specs * 3, control.Gains.paper(), no_randomization(), 0))
