"""The shear data set's folder format: the reader, its errors, the range count and eval-tactile, on tiny folders
written here (the real data set is never read by the tests)."""

import json
import os

import cv2
import numpy as np
import pytest

from mjx_push.tactile import cnn, evaluate, real, train

H, W = 32, 48  # the synthetic images (bbox 48 x 32 px)
SIZE = 16  # network input: W / 3 x H / 2 is not square, so the resize is INTER_AREA's fractional case
COLUMNS = [
    "sensor_image",
    "pose_x",
    "pose_y",
    "pose_z",
    "pose_Rx",
    "pose_Ry",
    "pose_Rz",
    "shear_x",
    "shear_y",
    "shear_z",
    "shear_Rx",
    "shear_Ry",
    "shear_Rz",
]


def _write_folder(path, n=4, seed=0, shape=(H, W), params_name="processed_image_params.json"):
    """A split folder in the data set's layout: binary PNGs, targets.csv, the params JSON."""
    rng = np.random.default_rng(seed)
    os.makedirs(path / "processed_images", exist_ok=True)
    labels = np.c_[rng.uniform(0.5, 6.0, n), rng.uniform(-20, 20, (n, 2))]
    shear = np.c_[rng.uniform(-4, 4, (n, 2)), rng.uniform(-5, 5, n)]
    images = []
    for i in range(n):
        img = (rng.uniform(size=shape) < 0.3).astype(np.uint8) * 255
        cv2.imwrite(str(path / "processed_images" / f"image_{i + 1}.png"), img)
        images.append(img)
    rows = [",".join(COLUMNS)]
    for i in range(n):
        z, rx, ry = labels[i]
        sx, sy, rz = shear[i]
        rows.append(f"image_{i + 1}.png,0,0,{z},{rx},{ry},0,{sx},{sy},0,0,0,{rz}")
    (path / "targets.csv").write_text("\n".join(rows) + "\n")
    params = {
        "type": "standard",
        "gray": True,
        "thresh": [61, 5],
        "circle_mask_radius": 20,
        "bbox": [10, 5, 10 + W, 5 + H],
    }
    (path / params_name).write_text(json.dumps(params))
    return np.stack(images), labels, shear


def test_reader_matches_opencv_area_resize_and_the_csv(tmp_path):
    images, labels, shear = _write_folder(tmp_path / "train")
    split = real.read_split(str(tmp_path), "train", size=SIZE)
    expect = np.stack(
        [cv2.resize(im.astype(np.float32) / 255.0, (SIZE, SIZE), interpolation=cv2.INTER_AREA) for im in images]
    )
    np.testing.assert_array_equal(split.images, np.round(expect * 255).astype(np.uint8))
    np.testing.assert_allclose(split.labels, labels, rtol=1e-12)
    np.testing.assert_allclose(split.shear, shear, rtol=1e-12)
    assert split.names == tuple(f"image_{i + 1}.png" for i in range(4))
    assert split.params.bbox == (10, 5, 10 + W, 5 + H) and split.params.block == 61 and split.params.mask_radius == 20


def test_reader_finds_data_set_folder_names_and_caches(tmp_path):
    _write_folder(tmp_path / "val_data", params_name="process_image_params.json")  # cr_tactip's names
    cache = tmp_path / "cache"
    a = real.read_split(str(tmp_path), "val", size=SIZE, cache_dir=str(cache))
    assert a.folder.endswith("val_data") and len(os.listdir(cache)) == 1
    os.remove(tmp_path / "val_data" / "processed_images" / "image_1.png")  # the cache answers without the images
    b = real.read_split(str(tmp_path), "val", size=SIZE, cache_dir=str(cache))
    np.testing.assert_array_equal(a.images, b.images)
    assert real.read_split(str(tmp_path / "val_data"), size=SIZE, cache_dir=str(cache)).folder == a.folder  # itself


def _error(tmp_path, size=SIZE):
    with pytest.raises(real.RealDataError) as e:
        real.read_split(str(tmp_path / "test"), size=size)
    return str(e.value)


def test_missing_targets_csv(tmp_path):
    _write_folder(tmp_path / "test")
    os.remove(tmp_path / "test" / "targets.csv")
    assert "targets.csv: missing" in _error(tmp_path)


def test_missing_image_names_the_file_and_row(tmp_path):
    _write_folder(tmp_path / "test")
    os.remove(tmp_path / "test" / "processed_images" / "image_3.png")
    msg = _error(tmp_path)
    assert "image_3.png" in msg and "targets.csv row 3" in msg and "missing" in msg


def test_image_of_another_size_names_the_file_row_and_sizes(tmp_path):
    _write_folder(tmp_path / "test")
    cv2.imwrite(str(tmp_path / "test" / "processed_images" / "image_2.png"), np.zeros((H + 1, W), np.uint8))
    msg = _error(tmp_path)
    assert "image_2.png" in msg and "row 2" in msg and f"{H + 1}x{W}" in msg and f"expected {H}x{W}" in msg


def test_grey_image_is_not_a_processed_image(tmp_path):
    _write_folder(tmp_path / "test")
    cv2.imwrite(str(tmp_path / "test" / "processed_images" / "image_4.png"), np.full((H, W), 100, np.uint8))
    assert "image_4.png" in (msg := _error(tmp_path)) and "not a binary image" in msg


def test_bad_label_and_missing_column_and_params(tmp_path):
    _write_folder(tmp_path / "test")
    csv = tmp_path / "test" / "targets.csv"
    lines = csv.read_text().splitlines()
    lines[2] = lines[2].replace(lines[2].split(",")[3], "deep", 1)
    csv.write_text("\n".join(lines) + "\n")
    assert "row 2: pose_z='deep' is not a number" in _error(tmp_path)
    csv.write_text("\n".join(line.split(",", 1)[1] for line in lines) + "\n")
    assert "no column sensor_image" in _error(tmp_path)
    os.remove(tmp_path / "test" / "processed_image_params.json")
    assert "no processed_image_params.json or process_image_params.json" in _error(tmp_path)


def test_in_range_counts_each_output_and_the_tilt():
    labels = np.array([[1.0, 0, 0], [0.2, 0, 0], [7.0, 30, 0], [3.0, 18, 18], [3.0, -5, 5]])
    rng = {"z_mm": [0.5, 6.0], "alpha_deg": [-25, 25], "beta_deg": [-25, 25], "tilt_deg": 25.0}
    inside, outside = real.in_range(labels, rng)
    np.testing.assert_array_equal(inside, [True, False, False, False, True])
    assert outside == {"z_mm": 2, "alpha_deg": 1, "beta_deg": 0, "tilt_deg": 2}


def test_eval_tactile_scores_only_in_range_labels(tmp_path, capsys):
    images, labels, _ = _write_folder(tmp_path / "test", n=6)
    cfg = cnn.CNNConfig(input_size=SIZE, conv_layers=2, filters=4, dense_layers=1, dense_units=8)
    model = cnn.create(cfg, 3, label_mean=(3.0, 0.0, 0.0), label_std=(1.0, 10.0, 10.0))
    from flax import nnx

    graphdef, state = nnx.split(model)
    rng = {"z_mm": [0.5, 6.0], "alpha_deg": [-25, 25], "beta_deg": [-25, 25]}
    rng["z_mm"] = [float(np.sort(labels[:, 0])[1]), 6.0]  # the shallowest image is outside
    train.save_checkpoint(str(tmp_path / "ckpt"), state, {"cnn_config": cfg.to_dict(), "label_range": rng}, orbax=False)
    png = tmp_path / "scatter.png"
    assert (
        evaluate.main(
            [
                "--checkpoint",
                str(tmp_path / "ckpt"),
                "--real-data",
                str(tmp_path),
                "--split",
                "test",
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    assert [d["output"] for d in lines] == list(cnn.OUTPUT_NAMES)
    split = real.read_split(str(tmp_path), "test", size=SIZE)
    pred = np.asarray(cnn.predict(graphdef, state, split.images.astype(np.float32) / 255.0))
    keep = labels[:, 0] >= rng["z_mm"][0]
    for j, d in enumerate(lines):
        err = pred[keep, j] - labels[keep, j]
        assert d["count"] == 5 and d["total"] == 6
        assert d["mae"] == pytest.approx(np.abs(err).mean(), rel=1e-5)
        assert d["rmse"] == pytest.approx(np.sqrt((err**2).mean()), rel=1e-5)
    assert lines[0]["outside"] == 1 and png.exists() and png.stat().st_size > 10_000
    assert evaluate.main(["--checkpoint", str(tmp_path / "ckpt"), "--real-data", str(tmp_path / "nowhere")]) == 2
