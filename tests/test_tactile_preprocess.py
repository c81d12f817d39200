"""The paper's preprocessing: OpenCV (hardware) and JAX (simulation) agree; parameters are validated."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre
from mjx_push.tactile import render as rnd
from mjx_push.tactile.preprocess import CV_JAX_ATOL

PARAMS = [
    pre.PreprocessParams(),  # 384 x 384 -> 128: integer factor 3 (block mean)
    pre.PreprocessParams(size=64),  # factor 6
    pre.PreprocessParams(crop=(120, 40, 520, 440), threshold=120.5),  # 400 -> 128: fractional area weights
    pre.PreprocessParams(crop=(0, 0, 640, 480), size=100, threshold=0),  # non-square crop, whole frame
]

jit_pre = jax.jit(pre.preprocess_jax, static_argnums=1)


@pytest.fixture(scope="module")
def rendered_frames():
    labels = jnp.array([[1.0, 0.0, 0.0], [3.0, 15.0, -10.0], [5.0, -20.0, 20.0]])
    T = ds.flat_contact_transform(labels)
    keys = jax.random.split(jax.random.key(0), 3)
    shear = jnp.array([[0.0, 0.0], [1.0, -1.0], [0.0, 2.0]])
    f = jax.jit(jax.vmap(rnd.render, in_axes=(None, 0, None, 0, 0)), static_argnums=0)
    return np.asarray(f(rnd.RenderConfig(), T, ds.flat_surface(), shear, keys))


@pytest.mark.parametrize("params", PARAMS, ids=["default", "size64", "fractional", "whole"])
def test_cv_and_jax_agree_on_rendered_frames(rendered_frames, params):
    for frame in rendered_frames:
        a = pre.preprocess_cv(frame, params)
        b = np.asarray(jit_pre(frame, params))
        assert a.shape == b.shape == (params.size, params.size) and a.dtype == b.dtype == np.float32
        assert np.abs(a - b).max() <= CV_JAX_ATOL
        assert 0.0 <= a.min() and a.max() <= 1.0


@pytest.mark.parametrize("params", PARAMS, ids=["default", "size64", "fractional", "whole"])
def test_cv_and_jax_agree_on_random_frames(params):
    rng = np.random.default_rng(1)
    gray = rng.integers(0, 256, (480, 640), dtype=np.uint8)
    bgr = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    for frame in (gray, bgr):
        assert np.abs(pre.preprocess_cv(frame, params) - np.asarray(jit_pre(frame, params))).max() <= CV_JAX_ATOL


def test_batched_jax_and_bgr_gray_consistency(rendered_frames):
    batch = np.asarray(jit_pre(rendered_frames, pre.PreprocessParams()))
    assert batch.shape == (3, 128, 128)
    bgr = np.repeat(rendered_frames[0][..., None], 3, -1)  # gray replicated: grayscale conversion is identity
    np.testing.assert_array_equal(np.asarray(jit_pre(bgr, pre.PreprocessParams())), batch[0])


def test_gray_weights_match_opencv_within_one_level():
    import cv2

    rng = np.random.default_rng(2)
    bgr = rng.integers(0, 256, (200, 300, 3), dtype=np.uint8)
    diff = np.abs(pre.bgr_to_gray_np(bgr).astype(int) - cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(int))
    assert diff.max() <= 1  # exact on OpenCV >= 5, one level at most on OpenCV 4


def test_threshold_is_strict_floor():
    frame = np.full((480, 640), 90, np.uint8)
    assert pre.preprocess_cv(frame, pre.PreprocessParams(threshold=90.0)).max() == 0.0
    assert pre.preprocess_cv(frame, pre.PreprocessParams(threshold=89.5)).min() == 1.0
    assert float(jit_pre(frame, pre.PreprocessParams(threshold=89.5)).min()) == 1.0


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"crop": (0, 0, 700, 480)}, "crop"),
        ({"crop": (300, 0, 200, 480)}, "crop"),
        ({"crop": (0, 0, 100)}, "crop"),
        ({"threshold": 300.0}, "threshold"),
        ({"size": 0}, "size"),
        ({"size": 500}, "size"),
        ({"frame_size": (640,)}, "frame_size"),
    ],
)
def test_params_validation_names_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        pre.PreprocessParams(**kwargs)


def test_frame_shape_checked():
    with pytest.raises(ValueError, match="frame shape"):
        pre.preprocess_cv(np.zeros((480, 600), np.uint8))
    with pytest.raises(ValueError, match="frame shape"):
        pre.preprocess_jax(jnp.zeros((100, 100), jnp.uint8))
    with pytest.raises(ValueError, match="uint8"):
        pre.preprocess_cv(np.zeros((480, 640), np.float32))
