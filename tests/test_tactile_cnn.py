"""Pose CNN: Table 2 architecture, a short training run that learns, pure predict under jit/vmap, checkpoints."""

import json
import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from flax import nnx

from mjx_push.tactile import cnn, pipeline
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import train as tr

SMALL = cnn.CNNConfig.small()
N_TINY = 48  # tiny dataset: 3 batches of 16


@pytest.fixture(scope="module")
def tiny_data():
    pp = pre.PreprocessParams(size=SMALL.input_size)
    dc = ds.DataConfig(batch=N_TINY)
    return {s: ds.make_split(N_TINY, 5, s, pre_params=pp, cfg=dc) for s in ("train", "val")}


def test_table2_architecture():
    cfg = cnn.CNNConfig.default()
    assert (cfg.conv_layers, cfg.filters, cfg.dense_layers, cfg.dense_units) == (7, 248, 3, 244)
    assert (cfg.dropout, cfg.l1, cfg.l2, cfg.batch_size) == (0.046, 1.6e-6, 2.2e-6, 16)
    assert cfg.feature_size == 1  # 128 halved 7 times
    graphdef, state = nnx.split(nnx.eval_shape(lambda: cnn.create(cfg)))
    n_conv = 9 * 248 + 6 * 9 * 248 * 248 + 7 * 248
    n_dense = 248 * 244 + 2 * 244 * 244 + 3 * 244 + 244 * 3 + 3
    assert cnn.n_params(nnx.state(nnx.eval_shape(lambda: cnn.create(cfg)), nnx.Param)) == n_conv + n_dense
    out = jax.eval_shape(lambda s: cnn.predict(graphdef, s, jnp.zeros((2, 128, 128))), state)
    assert out.shape == (2, 3)


def test_config_validation():
    with pytest.raises(ValueError, match="input_size"):
        cnn.CNNConfig(input_size=64, conv_layers=7)
    with pytest.raises(ValueError, match="dropout"):
        cnn.CNNConfig(dropout=1.0)


def test_keras_decay_schedule():
    sched = tr.keras_inverse_time_decay(1e-4, 1e-6)
    assert float(sched(0)) == pytest.approx(1e-4)
    assert float(sched(1_000_000)) == pytest.approx(5e-5)


def test_small_cnn_training_reduces_loss(tiny_data):
    cfg = SMALL.replace(learning_rate=1e-3)  # a few dozen steps only: a larger step than the paper's 1e-4
    graphdef, state, hist = tr.fit(
        cfg, tiny_data["train"], tiny_data["val"], epochs=15, patience=100, seed=0, progress=False, log=None
    )
    assert hist["epochs_run"] == 15
    assert np.mean(hist["loss"][-3:]) < 0.8 * hist["loss"][0], hist["loss"]
    assert min(hist["val_loss"]) < hist["val_loss"][0]
    res = tr.evaluate(graphdef, state, tiny_data["val"])
    assert res["pred"].shape == (N_TINY, 3) and np.isfinite(res["pred"]).all()


def test_train_cli_end_to_end_and_checkpoint_roundtrip(tmp_path):
    out = tmp_path / "run"
    meta = tr.main(
        [
            "--out",
            str(out),
            "--config",
            "small",
            "--n-train",
            "32",
            "--n-val",
            "16",
            "--n-test",
            "16",
            "--epochs",
            "2",
            "--seed",
            "3",
            "--npz",
            "--no-progress",
        ]
    )
    for f in ("config.json", "report.md", "curves.png", "weights.npz", "train.npz", "val.npz", "test.npz"):
        assert (out / f).exists(), f
    assert (out / "state").is_dir()  # Orbax checkpoint
    cfg_json = json.loads((out / "config.json").read_text())
    assert cfg_json["cnn_config"]["filters"] == SMALL.filters and cfg_json["preprocess"]["size"] == 64
    assert set(cfg_json["test"]["mae"]) == set(cnn.OUTPUT_NAMES) and meta["training"]["epochs_run"] == 2
    test = ds.load_split(str(out / "test.npz"))
    x = jnp.asarray(test["images"], jnp.float32) / 255.0
    g1, s1, _ = tr.load_checkpoint(str(out))  # Orbax
    p1 = np.asarray(cnn.predict(g1, s1, x))
    os.rename(out / "state", out / "state_moved")
    g2, s2, _ = tr.load_checkpoint(str(out))  # npz
    np.testing.assert_array_equal(np.asarray(cnn.predict(g2, s2, x)), p1)
    mae = np.abs(p1 - test["labels"]).mean(0)
    np.testing.assert_allclose(mae, [meta["test"]["mae"][k] for k in cnn.OUTPUT_NAMES], rtol=1e-4)


def test_save_load_identical_predictions(tmp_path):
    model = cnn.create(SMALL, seed=4, label_mean=(3.0, 1.0, -1.0), label_std=(1.2, 11.0, 12.0))
    graphdef, state = nnx.split(model)
    x = jax.random.uniform(jax.random.key(0), (5, 64, 64))
    ref = np.asarray(cnn.predict(graphdef, state, x))
    tr.save_checkpoint(str(tmp_path), state, {"cnn_config": SMALL.to_dict()})
    g, s, meta = tr.load_checkpoint(str(tmp_path))
    np.testing.assert_array_equal(np.asarray(cnn.predict(g, s, x)), ref)
    with pytest.raises(FileNotFoundError, match="config.json"):
        tr.load_checkpoint(str(tmp_path / "missing"))


def test_predict_is_pure_in_params_under_jit_and_vmap():
    graphdef, state = nnx.split(cnn.create(SMALL, seed=1, label_std=(1.0, 10.0, 10.0)))
    _, state2 = nnx.split(cnn.create(SMALL, seed=2, label_std=(1.0, 10.0, 10.0)))
    x = jax.random.uniform(jax.random.key(1), (4, 64, 64))
    f = jax.jit(cnn.predict, static_argnums=0)
    y1, y2 = f(graphdef, state, x), f(graphdef, state2, x)  # same compiled function, new weights
    assert f._cache_size() == 1
    np.testing.assert_allclose(np.asarray(y1), np.asarray(cnn.predict(graphdef, state, x)), atol=1e-5)
    assert np.abs(np.asarray(y1 - y2)).max() > 1e-3
    # vmap over images (single-image calls) and over a stack of weight sets
    per_image = jax.vmap(lambda im: cnn.predict(graphdef, state, im))(x)
    np.testing.assert_allclose(np.asarray(per_image), np.asarray(y1), atol=1e-5)
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), state, state2)
    both = jax.vmap(lambda s: cnn.predict(graphdef, s, x))(stacked)
    np.testing.assert_allclose(np.asarray(both[1]), np.asarray(y2), atol=1e-5)
    # dropout is off at inference: repeated calls agree exactly
    np.testing.assert_array_equal(np.asarray(f(graphdef, state, x)), np.asarray(y1))
    # gradients w.r.t. the weights exist (state is an input, not a constant)
    g = jax.grad(lambda s: jnp.sum(cnn.predict(graphdef, s, x)))(state)
    assert any(float(jnp.abs(leaf).sum()) > 0 for leaf in jax.tree_util.tree_leaves(g))


def test_estimator_pipeline_under_vmap():
    graphdef, state = nnx.split(cnn.create(SMALL, seed=0))
    est = pipeline.make_estimator(graphdef, pre_params=pre.PreprocessParams(size=64))
    T = ds.flat_contact_transform(jnp.array([[2.0, 0.0, 0.0], [4.0, 10.0, -5.0]]))
    keys = jax.random.split(jax.random.key(0), 2)
    out = jax.jit(jax.vmap(est, in_axes=(None, 0, None, 0, 0)))(state, T, ds.flat_surface(), jnp.zeros((2, 2)), keys)
    assert out.shape == (2, 3) and np.isfinite(np.asarray(out)).all()


# Chunked and plain vmaps of the CNN differ only in float32 summation order.
CHUNK_ATOL = 1e-5


def test_chunked_predict_matches_vmap_with_less_memory():
    graphdef, state = nnx.split(cnn.create(SMALL, seed=1))
    imgs = jax.random.uniform(jax.random.key(0), (37, 64, 64))  # 37: chunks of 8 leave a remainder
    plain = jax.jit(jax.vmap(lambda x: cnn.predict(graphdef, state, x)))
    chunked = jax.jit(jax.vmap(pipeline.chunked_predict(graphdef, 8), in_axes=(None, 0)))
    ref = np.asarray(plain(imgs))
    np.testing.assert_allclose(np.asarray(chunked(state, imgs)), ref, atol=CHUNK_ATOL)
    mem = lambda f, *a: f.lower(*a).compile().memory_analysis().temp_size_in_bytes  # noqa: E731
    assert mem(chunked, state, imgs) < 0.6 * mem(plain, imgs)
    # forward mode through the chunked vmap, nested vmaps, and per-trial weights
    p = pipeline.chunked_predict(graphdef, 8)
    t = jax.random.normal(jax.random.key(1), imgs.shape)
    _, d_ref = jax.jvp(jax.vmap(lambda x: cnn.predict(graphdef, state, x)), (imgs,), (t,))
    _, d = jax.jvp(lambda x: jax.vmap(p, in_axes=(None, 0))(state, x), (imgs,), (t,))
    np.testing.assert_allclose(np.asarray(d), np.asarray(d_ref), atol=CHUNK_ATOL)
    nested = jax.vmap(jax.vmap(p, in_axes=(None, 0)), in_axes=(None, 0))(state, imgs[:36].reshape(4, 9, 64, 64))
    np.testing.assert_allclose(np.asarray(nested).reshape(36, 3), ref[:36], atol=CHUNK_ATOL)
    stacked = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (37,) + x.shape), state)
    np.testing.assert_allclose(np.asarray(jax.vmap(p)(stacked, imgs)), ref, atol=CHUNK_ATOL)
    for bad in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="cnn_chunk"):
            pipeline.chunked_predict(graphdef, bad)


def test_estimator_with_cnn_chunk_matches_unchunked():
    graphdef, state = nnx.split(cnn.create(SMALL, seed=0))
    pp = pre.PreprocessParams(size=64)
    labels = jnp.stack([jnp.linspace(1, 5, 5), jnp.linspace(-15, 15, 5), jnp.linspace(10, -10, 5)], -1)
    T = ds.flat_contact_transform(labels)
    keys = jax.random.split(jax.random.key(0), 5)
    args = (state, T, ds.flat_surface(), jnp.zeros((5, 2)), keys)
    run = lambda est: np.asarray(jax.jit(jax.vmap(est, in_axes=(None, 0, None, 0, 0)))(*args))  # noqa: E731
    np.testing.assert_allclose(
        run(pipeline.make_estimator(graphdef, pre_params=pp, cnn_chunk=2)),
        run(pipeline.make_estimator(graphdef, pre_params=pp)),
        atol=CHUNK_ATOL,
    )


# The shipped checkpoint must still read the current renderer's images: on a few
# held-back-test-style flat contacts (CPU-rendered) its MAE stays near the trained
# figures (z 0.030 mm, alpha 0.23 deg, beta 0.30 deg on 2000 GPU-rendered images).
SHIPPED_MAE_BOUND = (0.1, 0.8, 0.8)  # z mm, alpha deg, beta deg, on 8 images


def test_shipped_checkpoint_reads_rendered_contacts():
    graphdef, state, meta = pipeline.load_default()
    assert meta["cnn_config"]["filters"] == 248 and meta["preprocess"]["size"] == 128
    render_cfg, pp = pipeline.configs_from_meta(meta)
    assert render_cfg == pipeline.rnd.RenderConfig()  # trained on the current renderer defaults
    d = ds.make_split(8, 123, "test", render_cfg, pp, ds.DataConfig(batch=8))
    pred = np.asarray(cnn.predict(graphdef, state, jnp.asarray(d["images"], jnp.float32) / 255.0))
    mae = np.abs(pred - d["labels"]).mean(0)
    assert (mae < np.array(SHIPPED_MAE_BOUND)).all(), mae


def test_best_val_mse_reads_the_best_epoch():
    from mjx_push.tactile import train

    meta = {"training": {"best_epoch": 2, "history": {"val_mse": [0.5, 0.25, 0.4]}}}
    assert train.best_val_mse(meta) == 0.25
    assert train.best_val_mse({"training": {"best_epoch": 0, "history": {"val_mse": []}}}) is None
