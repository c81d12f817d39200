"""Objects of your own in the contact model: the decomposed objects' contact distance is the footprint's true
distance (shapely), the face placement meets the true outline, and the figures draw it (their pushes in MJX:
``tests/test_object_scenarios.py``)."""

from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest
import shapely

from mjx_push import contact, placement, randomize
from mjx_push.scenes import objects
from mjx_push.scenes.object_files import object_from_mapping

EXAMPLES = Path(__file__).resolve().parents[1] / "scenes" / "examples"
#: The float32 SDF against shapely's float64 distance, for points up to ~150 mm out.
SDF_ATOL_MM = 2e-3


def example(name):
    return object_from_mapping(f"objects/{name}.yaml", EXAMPLES)


def _outside_points(spec, rng, n=3000, margin=60.0):
    """Random object-frame points (mm) around the footprint, outside it, at heights below, within and above."""
    fp = shapely.Polygon(objects.object_outline_mm(spec)).buffer(margin)
    lo, hi = np.asarray(fp.bounds[:2]), np.asarray(fp.bounds[2:])
    xy = rng.uniform(lo, hi, (n, 2))
    z = rng.uniform(-10.0, max(p.z_max_mm for p in spec.parts) + 30.0, n)
    return np.column_stack([xy, z])


@pytest.mark.parametrize("name", ["t_block", "l_shape", "u_channel"])
def test_decomposed_sdf_is_the_true_distance(name):
    spec = example(name)
    ((z0, z1),) = {(p.z_min_mm, p.z_max_mm) for p in spec.parts}  # one prism height
    outline = shapely.Polygon(objects.object_outline_mm(spec))  # hull, to size the test region
    true = shapely.union_all([shapely.Polygon(p.vertices_mm) for p in spec.parts])
    p = _outside_points(spec, np.random.default_rng(0))
    out = ~shapely.contains_xy(true, p[:, 0], p[:, 1])
    d_xy = shapely.distance(true, shapely.points(p[:, :2]))
    d_z = np.maximum(np.maximum(z0 - p[:, 2], p[:, 2] - z1), 0.0)
    want = np.where(out, np.hypot(d_xy, d_z), d_z)  # outside: the exact distance; inside the footprint: to the caps
    keep = out | (d_z > 0)
    prisms = contact.prism_set(spec.parts)
    got, _ = contact.sdf(prisms, jnp.asarray(p, jnp.float32))
    np.testing.assert_allclose(np.asarray(got)[keep], want[keep], atol=SDF_ATOL_MM)
    np.testing.assert_allclose(contact.distance_np(prisms, p)[keep], want[keep], atol=SDF_ATOL_MM)
    assert keep.sum() > 1000 and outline.area > true.area  # a non-convex footprint, sampled around
    # inside the footprint (between the caps) the union's SDF is negative
    inner = ~out & (d_z == 0)
    assert inner.any() and np.all(np.asarray(got)[inner] < 0)


def test_face_placement_meets_the_true_outline():
    """The face placement of a multi-part footprint faces a side of its outline (the T's back: 200 mm)."""
    spec = example("t_block")
    T_BS = randomize.start_matrix((0, 0, 0, 0, 0, 0), "planar")
    _, T_BO = placement.place_object(T_BS, spec, "planar", placement.Placement("face"))
    tip_obj = np.linalg.inv(T_BO) @ np.r_[T_BS[:3, 3], 1.0]
    back_x = np.asarray(spec.parts[0].vertices_mm)[:, 0].min()
    np.testing.assert_allclose(tip_obj[0], back_x - 20.5, atol=0.05)  # 20 mm tip + the 0.5 mm gap, off the back
    assert abs(tip_obj[1]) < 0.05


def test_trajectory_plot_draws_the_true_outline():
    import matplotlib.pyplot as plt

    from mjx_push import plots

    spec = example("t_block")
    n = 6
    rec = {
        "active": np.ones((1, n), bool),
        "sensor_pos_w": np.zeros((1, n, 3)),
        "object_pos_w": np.zeros((1, n, 3)),
        "object_heading_deg": np.full((1, n), 90.0),
    }
    fig, ax = plt.subplots()
    plots.draw_trial(ax, rec, 0, spec, (200, 400), every=5)
    xy = ax.patches[0].get_xy()
    assert len(np.unique(np.round(xy, 6), axis=0)) == 8  # drawn as a T (8 corners), not as its 6-cornered hull
    plt.close(fig)
