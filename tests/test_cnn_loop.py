"""perception: cnn runs renderer -> preprocessing -> the shipped CNN inside the jitted trial batch."""

import json

import numpy as np
import yaml

from mjx_push import cli

DEPTH_TOL_MM = 0.5  # CNN vs true contact depth on a flat prism face, per move
ANGLE_TOL_DEG = 3.0


def test_cnn_perception_in_the_loop(tmp_path):
    sc = {
        "name": "cnn_loop",
        "object": "blue_square",
        "trials": 1,
        "max_moves": 3,
        "perception": "cnn",
        "contact_offset_mm": 0.0,
        "seed": 5,
    }
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(sc))
    assert cli.main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    z = np.load(tmp_path / "out" / "trajectories.npz")
    true, seen = z["move_contact_true"][0], z["move_contact_perceived"][0]
    assert np.all(true[:, 0] > 0.5), "the tip must be in contact for the check to mean anything"
    np.testing.assert_allclose(seen[:, 0], true[:, 0], atol=DEPTH_TOL_MM)
    np.testing.assert_allclose(seen[:, 1:], true[:, 1:], atol=ANGLE_TOL_DEG)
    assert json.loads((tmp_path / "out" / "results.json").read_text())["trials"][0]["moves"] == 3
