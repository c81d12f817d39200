"""mjx-push collect-tactile on the simulated rig: the paper's procedure, a data set train-tactile reads."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from mjx_push import contact
from mjx_push.hardware import collect, collect_cli, collect_sim
from mjx_push.hardware.config import SafetyLimits
from mjx_push.hardware.robot import pose_to_matrix_np
from mjx_push.hardware.safety import SafeRobot, SafetyViolation
from mjx_push.tactile import dataset as ds
from mjx_push.tactile import preprocess as pre


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("collect") / "data"
    argv = [
        "--robot",
        "sim",
        "--out",
        str(out),
        "--n-train",
        "16",
        "--n-val",
        "8",
        "--n-test",
        "8",
        "--size",
        "64",
        "--quiet",
    ]
    assert collect_cli.main(argv) == 0
    return out


def test_sim_collection_is_a_train_tactile_data_set(data_dir):
    for split, n in (("train", 16), ("val", 8), ("test", 8)):
        d = ds.load_split(str(data_dir / f"{split}.npz"))
        assert d["images"].shape == (n, 64, 64) and d["images"].dtype == np.uint8
        # the same Sobol labels as the simulated data sets, in the paper's ranges
        np.testing.assert_array_equal(d["labels"], ds.sample_split(n, 0, split)["labels"])
        assert d["labels"][:, 0].min() >= 1.0 and d["labels"][:, 0].max() <= 5.0
        assert np.abs(d["labels"][:, 1:]).max() <= 20.0
        assert 0 < np.linalg.norm(d["shear_mm"], axis=1).max() <= 3.2  # slid in from up to 3 mm
        assert d["meta"]["source"] == "sim" and d["meta"]["preprocess"]["size"] == 64
        assert d["images"].max() > 100  # pins seen


def test_train_tactile_reads_it_and_records_its_preprocessing(data_dir, tmp_path):
    from mjx_push.tactile import train

    meta = train.main(
        [
            "--data",
            str(data_dir),
            "--out",
            str(tmp_path / "cnn"),
            "--config",
            "small",
            "--n-train",
            "16",
            "--n-val",
            "8",
            "--n-test",
            "8",
            "--epochs",
            "1",
            "--no-progress",
            "--no-orbax",
        ]
    )
    assert meta["preprocess"] == ds.load_split(str(data_dir / "train.npz"))["meta"]["preprocess"]
    assert (tmp_path / "cnn" / "weights.npz").is_file()
    with pytest.raises(SystemExit, match="preprocessed to 64 px, but --config default takes 128 px"):
        train.main(
            [
                "--data",
                str(data_dir),
                "--out",
                str(tmp_path / "x"),
                "--n-train",
                "16",
                "--n-val",
                "8",
                "--n-test",
                "8",
                "--epochs",
                "1",
                "--no-progress",
                "--no-orbax",
            ]
        )


def test_the_slide_ends_at_the_labelled_contact_pose():
    F = pose_to_matrix_np(collect.SIM_SURFACE_POSE)
    rig = collect_sim.FlatSurfaceSim(F)
    label, offset = (3.2, -12.0, 7.5), (2.0, -1.0)
    T_above, T_start, T_label, T_lift, shear = collect.sample_poses(F, label, offset, 10.0)
    for T in (T_above, T_start, T_label):
        rig.move_to(T)
    got = np.asarray(jax.jit(contact.contact_pose)(T_label, rig.T_base_object, rig.prisms)[0])
    np.testing.assert_allclose(got[2:5], label, atol=2e-3)  # depth and contact angles are the label
    np.testing.assert_allclose(rig.shear, shear, atol=1e-9)
    assert abs(np.linalg.norm(shear) - np.linalg.norm(offset)) < 0.2  # the slide, seen in the tilted sensor frame
    assert rig.depth_mm(T_above) < 0 and rig.depth_mm(T_start) == pytest.approx(label[0], abs=1e-4)
    rig.move_to(T_lift)
    assert np.all(rig.shear == 0)


def test_collection_refuses_to_press_deeper_than_the_box():
    F = pose_to_matrix_np(collect.SIM_SURFACE_POSE)
    rig = collect_sim.FlatSurfaceSim(F)
    box = SafetyLimits(workspace_min_mm=(-40, -40, -60), workspace_max_mm=(40, 40, 3.0))  # 3 mm deep at most
    safe = SafeRobot(rig, box, F)
    camera = rig.camera()
    camera.warm_up()
    labels = np.array([[2.0, 0, 0], [4.5, 0, 0]], np.float32)
    with pytest.raises(SafetyViolation, match="workspace"):
        collect.collect_split(
            safe,
            camera,
            F,
            labels,
            np.zeros((2, 2)),
            pre.PreprocessParams(size=64),
            collect.CollectConfig(settle_s=0.0),
        )
    assert rig.depth_mm(rig.T) < 3.0 + 1e-9


@pytest.mark.parametrize(
    "argv, message",
    [
        (
            ["--robot", "10.0.0.9", "--out", "X"],
            "--robot IP needs --config (vertical mount), --surface-pose and --camera",
        ),
        (["--robot", "sim", "--out", "X", "--n-val", "0"], "--n-val: expected an integer >= 1"),
        (["--robot", "sim", "--out", "X", "--surface-pose", "1,2"], "--surface-pose: expected 6 finite numbers"),
    ],
)
def test_cli_usage_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert collect_cli.main(argv) == 2
    assert message in capsys.readouterr().err


def test_cli_refuses_to_overwrite(data_dir, capsys):
    argv = ["--robot", "sim", "--out", str(data_dir), "--n-train", "2", "--n-val", "2", "--n-test", "2"]
    assert collect_cli.main(argv) == 2
    assert "pass --overwrite" in capsys.readouterr().err
