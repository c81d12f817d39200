"""The physics config: every MuJoCo option and contact parameter a push scene is built with, declared once.

Scenario files (``physics:``), the scene builder and its MJCF export, the C MuJoCo twin, ``mjx-push reproduce``'s
flags and every ``results.json`` use this one type, so the model a user opens in ``mujoco.viewer`` is the one
the simulator runs. Field names carry their units.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from mjx_push import paper
from mjx_push.validation import F32, Strict, Vec


class Physics(Strict):
    """MuJoCo options and the TacTip's contact, with their defaults and ranges.

    * ``timestep_s``, ``solver``, ``iterations``, ``ls_iterations``, ``cone``, ``impratio``, ``integrator``:
      MuJoCo's ``<option>`` (MJX supports Newton/CG and Euler/implicitfast). The elliptic cone is the default:
      under the pyramidal cone the pushed face creeps back under the soft tip (``benchmarks/tip_creep.py``).
    * ``tip_timeconst_s``, ``tip_dampratio``, ``tip_solimp``: the TacTip-object contact's softness (MuJoCo
      solref and solimp): it sets the gel's indentation while pushing, which the tactile servo holds at 2 mm.
    * ``tip_condim``, ``tip_rolling_mm``: the tip-object pairs: 3 = point contact with sliding friction, 4 adds
      the skin patch's torsional friction, 6 also rolling friction of ``tip_rolling_mm`` (a length).
    * ``condim``: the object-surface pairs.
    * ``support``, ``support_points``, ``foot_radius_mm``: how the object rests on the foam: ``feet``
      (equal-area support spheres, close to a flat base's uniform pressure) or ``mesh`` (MJX keeps only the
      footprint's 4 extreme corners).
    * ``tip_radius_mm``: the TacTip's hemispherical skin.
    """

    timestep_s: F32 = Field(0.005, ge=1e-4, le=0.05)
    solver: Literal["Newton", "CG"] = "Newton"
    iterations: int = Field(10, ge=1, le=1000)
    ls_iterations: int = Field(10, ge=1, le=1000)
    cone: Literal["elliptic", "pyramidal"] = "elliptic"
    impratio: F32 = Field(1.0, ge=1.0, le=100.0)
    integrator: Literal["Euler", "implicitfast"] = "Euler"
    tip_radius_mm: F32 = Field(paper.TIP_RADIUS_MM, ge=5.0, le=100.0)
    tip_timeconst_s: F32 = Field(0.045, le=1.0)
    tip_dampratio: F32 = Field(1.0, gt=0.0, le=10.0)
    tip_solimp: Vec = (0.9, 0.95, 0.001, 0.5, 2.0)
    tip_condim: Literal[3, 4, 6] = 4
    tip_rolling_mm: F32 = Field(0.1, ge=0.0, le=20.0)
    condim: Literal[3, 4, 6] = 3
    support: Literal["feet", "mesh"] = "feet"
    support_points: int = Field(9, ge=3, le=32)
    foot_radius_mm: F32 = Field(5.0, ge=0.5, le=50.0)

    @model_validator(mode="after")
    def _consistent(self):
        if not 2 * self.timestep_s <= self.tip_timeconst_s:
            raise ValueError(f"tip_timeconst_s: must be >= 2 * timestep_s ({2 * self.timestep_s:g} s), "
                             f"got {self.tip_timeconst_s:g}")
        if len(self.tip_solimp) != 5:
            raise ValueError(f"tip_solimp: needs MuJoCo's 5 solimp values, got {len(self.tip_solimp)}")
        return self

    @property
    def tip_solref(self) -> tuple[float, float]:
        """MuJoCo's solref of the tip-object pairs."""
        return (self.tip_timeconst_s, self.tip_dampratio)

    def replace(self, **changes) -> "Physics":
        """A copy with ``changes``, validated like the original."""
        return Physics.model_validate({**self.model_dump(), **changes})

    def to_dict(self) -> dict:
        """The config as plain JSON values under its own field names (what every ``results.json`` records)."""
        return self.model_dump(mode="json")


#: The physics every documented figure used.
DEFAULT = Physics()
