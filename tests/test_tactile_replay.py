"""Replay perception: inside the jitted trial, each move's CNN input is the real image nearest the true contact."""

import dataclasses

import jax
import numpy as np
from conftest import no_randomization
from flax import nnx

from mjx_push import control, randomize, trial
from mjx_push.placement import Placement
from mjx_push.tactile import cnn, profiles, real

PERCEIVED_TOL = 1e-3  # mm / deg: the loop's CNN output vs the same network run here on the chosen image


def test_replay_perceives_the_cnn_on_the_nearest_real_image(blue_scene):
    rng = np.random.default_rng(0)
    n, size = 64, 32
    labels = np.c_[rng.uniform(0.5, 6.0, n), rng.uniform(-25, 25, (n, 2))].astype(np.float32)
    images = (rng.uniform(size=(n, size, size)) < 0.3).astype(np.uint8) * 255
    cfg_cnn = cnn.CNNConfig(input_size=size, conv_layers=2, filters=4, dense_layers=1, dense_units=8)
    graphdef, state = nnx.split(cnn.create(cfg_cnn, 1, label_mean=(2.0, 0.0, 0.0), label_std=(0.3, 2.0, 2.0)))
    profile = profiles.SensorProfile("p", "", profiles.get("franka_tactip").render, None, pivot_mm=5.0, z_offset_mm=0.2)

    cfg = dataclasses.replace(trial.TrialConfig(), max_moves=3)
    spec = randomize.TrialSpec("planar", (0, 0, 0, 0, 0, 0), (0, 200, 400, 0, 0, 0), Placement("face", 5.0, 10.0))
    params = randomize.draw_params(blue_scene, [spec], control.Gains.paper(), no_randomization(), 0)
    fn = trial.make_batch_fn(blue_scene.static, cfg, real.replay_factory(graphdef, profile))
    _, rec = jax.device_get(fn(blue_scene.mjx_model, blue_scene.prisms, params, (state, images, labels)))

    true, seen = np.asarray(rec.contact_true[0]), np.asarray(rec.contact_perceived[0])
    assert np.all(true[:, 0] > 0.5), "the tip must touch the object for the lookup to mean anything"
    for t, s in zip(true, seen, strict=True):
        z = t[0] - 0.2 - 5.0 * (1 - np.cos(np.radians(t[1])) * np.cos(np.radians(t[2])))  # the data set's label
        j = np.argmin(np.sum(((labels - [z, t[1], t[2]]) * [real.REPLAY_DEG_PER_MM, 1, 1]) ** 2, -1))
        out = np.asarray(cnn.predict(graphdef, state, images[j].astype(np.float32) / 255.0))
        depth = out[0] + 0.2 + 5.0 * (1 - np.cos(np.radians(out[1])) * np.cos(np.radians(out[2])))
        np.testing.assert_allclose(s, [depth, out[1], out[2]], atol=PERCEIVED_TOL)
