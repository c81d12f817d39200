"""Continuous pose-and-shear tactile servoing (docs/continuous.md): SE(3) helpers, the filter, the shear model.

- :mod:`~mjx_push.continuous.se3`: ``exp``, ``log``, ``hat``, ``vee``, ``adjoint``, ``ad``, the Jacobians.
- :mod:`~mjx_push.continuous.filter`: the discriminative SE(3) filter, ``FilterParams``, ``Belief``, ``init``,
  ``predict``, ``update``, ``step``, ``run``.
- :mod:`~mjx_push.continuous.pose_shear`: pose-and-shear vectors <-> SE(3) (``to_matrix``, ``to_measurement``,
  ``from_belief``, ``to_shear``).
- :mod:`~mjx_push.continuous.servo`: the SE(3) velocity servo for continuous pushing, ``ServoParams``,
  ``ServoState``, ``ServoOutput``, ``init_state``, ``step``, ``contact_error``, ``filter_twist``.
- :mod:`~mjx_push.continuous.shear`: the post-contact shear ``Shear``, frames rendered with it (``render``,
  ``observe``, ``marker_centres``) and the shear from MuJoCo poses (``Touch``, ``shear_from_contact``, ``follow``).
"""

from mjx_push.continuous import filter, pose_shear, se3, servo, shear
from mjx_push.continuous.filter import Belief, FilterParams
from mjx_push.continuous.servo import ServoOutput, ServoParams, ServoState
from mjx_push.continuous.shear import Shear, Touch, shear_from_contact

__all__ = [
    "Belief",
    "FilterParams",
    "ServoOutput",
    "ServoParams",
    "ServoState",
    "Shear",
    "Touch",
    "filter",
    "pose_shear",
    "se3",
    "servo",
    "shear",
    "shear_from_contact",
]
