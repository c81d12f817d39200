"""Continuous pose-and-shear tactile servoing (docs/continuous.md): SE(3) helpers, the filter, the shear model.

- :mod:`~mjx_push.continuous.se3`: ``exp``, ``log``, ``hat``, ``vee``, ``adjoint``, ``ad``, the Jacobians.
- :mod:`~mjx_push.continuous.filter`: the discriminative SE(3) filter, ``FilterParams``, ``Belief``, ``init``,
  ``predict``, ``update``, ``step``, ``run``.
- :mod:`~mjx_push.continuous.pose_shear`: pose-and-shear vectors <-> SE(3) (``to_matrix``, ``to_measurement``,
  ``from_belief``).
"""

from mjx_push.continuous import filter, pose_shear, se3
from mjx_push.continuous.filter import Belief, FilterParams

__all__ = ["Belief", "FilterParams", "filter", "pose_shear", "se3"]
