"""Continuous pose-and-shear tactile servoing (docs/continuous.md): SE(3) helpers, the filter, the shear model.

- :mod:`~mjx_push.continuous.se3`: ``exp``, ``log``, ``hat``, ``vee``, ``adjoint``, ``ad``, the Jacobians.
- :mod:`~mjx_push.continuous.filter`: the discriminative SE(3) filter, ``FilterParams``, ``Belief``, ``init``,
  ``predict``, ``update``, ``step``, ``run``.
- :mod:`~mjx_push.continuous.pose_shear`: pose-and-shear vectors <-> SE(3) (``to_matrix``, ``to_measurement``,
  ``from_belief``, ``to_shear``).
- :mod:`~mjx_push.continuous.shear`: the post-contact shear ``Shear``, frames rendered with it (``render``,
  ``observe``, ``marker_centres``) and the shear from MuJoCo poses (``Touch``, ``shear_from_contact``, ``follow``).
"""

from mjx_push.continuous import filter, pose_shear, se3, shear
from mjx_push.continuous.filter import Belief, FilterParams
from mjx_push.continuous.shear import Shear, Touch, shear_from_contact

__all__ = ["Belief", "FilterParams", "Shear", "Touch", "filter", "pose_shear", "se3", "shear", "shear_from_contact"]
