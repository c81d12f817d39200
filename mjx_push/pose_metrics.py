"""Final-pose metrics beyond the paper's ``y_targ``: the object's orientation error and Push-T's coverage.

The paper scores a push by ``y_targ``, the sensor's distance from the target when the controller stops (its
approach zone leaves the object ~ its half-length plus the tip radius short of the target), and never
controls the object's orientation. Push-T scores the object's pose: Diffusion Policy's task ends as a
success when the T block covers more than 95 % of the goal T's area (:data:`DIFFUSION_POLICY_COVERAGE`),
ManiSkill3's PushT-v1 at 90 % (:data:`MANISKILL_COVERAGE`); coverage falls with both the position and the
orientation error (``docs/objects.md`` gives the T's numbers).

Headings follow the trial records' ``object_heading_deg``: the angle of the object's +x axis in the work
(y, z) plane, from work +y towards work +z (90 deg: +x along the paper's push direction, work +z).
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity

from mjx_push.scenes import polygons

#: Diffusion Policy's Push-T success: coverage of the goal region above this share.
DIFFUSION_POLICY_COVERAGE = 0.95
#: ManiSkill3's PushT-v1 success: the T covers this share of the goal T's area.
MANISKILL_COVERAGE = 0.90


def object_heading_deg(T_object_w) -> np.ndarray:
    """Heading (deg) of the object's +x axis in the work (y, z) plane, from +y towards +z, of work-frame object
    transforms ``(..., 4, 4)`` (mm): as the trial records compute it."""
    T = np.asarray(T_object_w, np.float64)
    return np.rad2deg(np.arctan2(T[..., 2, 0], T[..., 1, 0]))


def wrap_deg(a, period: float = 360.0) -> np.ndarray:
    """Angles wrapped into ``[-period / 2, period / 2)``."""
    return (np.asarray(a, np.float64) + period / 2) % period - period / 2


def yaw_error_deg(T_object_w, target_heading_deg, symmetry: int = 1) -> np.ndarray:
    """Signed orientation error (deg) of final object poses ``(..., 4, 4)`` against ``target_heading_deg``, in
    ``[-180 / symmetry, 180 / symmetry)``: an object that looks the same turned by ``360 / symmetry`` deg (a
    square: 4, the T block: 1) is as right in any of those headings."""
    if isinstance(symmetry, bool) or not isinstance(symmetry, int) or symmetry < 1:
        raise ValueError(f"symmetry: must be an integer >= 1, got {symmetry!r}")
    return wrap_deg(object_heading_deg(T_object_w) - np.asarray(target_heading_deg, np.float64), 360.0 / symmetry)


def _placed(footprint, y_mm: float, z_mm: float, heading_deg: float):
    """``footprint`` (object xy, mm) put in the work (y, z) plane at origin ``(y, z)`` with ``heading_deg``."""
    return affinity.translate(affinity.rotate(footprint, heading_deg, origin=(0, 0)), y_mm, z_mm)


def coverage(spec, pose, target) -> float:
    """Push-T's score: the share of the target footprint's area that ``spec``'s footprint covers, each given as
    ``(y_mm, z_mm, heading_deg)`` of the object origin in the work (y, z) plane (the object's x axis at the
    heading, its y axis 90 deg further: the frame seen from above with the work x axis up)."""
    fp = shapely.Polygon(polygons.footprint_outline_mm(spec))
    got, want = _placed(fp, *map(float, pose)), _placed(fp, *map(float, target))
    return float(shapely.intersection(got, want).area / want.area)


def pose_yz_heading(T_object_w) -> np.ndarray:
    """``(y_mm, z_mm, heading_deg)`` of work-frame object transforms ``(..., 4, 4)``, for :func:`coverage`."""
    T = np.asarray(T_object_w, np.float64)
    return np.stack([T[..., 1, 3], T[..., 2, 3], object_heading_deg(T)], -1)
