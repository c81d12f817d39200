"""The tuning spec's settings blocks (``loss:``, ``optimizer:``, ``estimator:``, ``check:``, ``schedule:``,
``report:``): strict models, each field's default and range declared once (:mod:`mjx_push.validation`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from mjx_push import control, schedule
from mjx_push.validation import F32, Strict, seq

#: Where ``estimator.evidence: default`` points: the measured sample-efficiency ranking shipped with the tuner.
DEFAULT_EVIDENCE = Path(__file__).parent / "evidence" / "sample_efficiency.json"
#: The gradient estimators ``estimator: auto`` may choose (random search is measured, but not a gradient).
AUTO_CANDIDATES = ("pathwise", "smoothed_pathwise", "smoothed")


class LossSpec(Strict):
    """Weights and softness of the per-trial loss (:mod:`mjx_push.tuning.loss`, ``docs/tuning.md``).

    ``y_weight``: y_targ (mm) at the soft closest approach (unreached trials count ``stop_radius``);
    ``miss_weight``: the soft hinge beyond ``stop_radius`` (mm); ``moves_weight``: moves to target as a share of
    ``max_moves`` (unreached trials count all); ``fail_weight``: the soft not-reached indicator (0..1);
    ``softmin_mm``: temperature of the soft minimum over moves; ``soft_mm``: softness of the hinge;
    ``fail_scale_mm``: distance beyond ``stop_radius`` over which the not-reached indicator rises to 1 - 1/e.
    """

    y_weight: F32 = Field(1.0, ge=0.0)
    miss_weight: F32 = Field(0.1, ge=0.0)
    moves_weight: F32 = Field(5.0, ge=0.0)
    fail_weight: F32 = Field(10.0, ge=0.0)
    softmin_mm: F32 = Field(1.0, gt=0.0)
    soft_mm: F32 = Field(1.0, gt=0.0)
    fail_scale_mm: F32 = Field(5.0, gt=0.0)


class OptimizerSpec(Strict):
    """Optax on the unconstrained ``theta`` (:mod:`mjx_push.tuning.params`): with the default log transform a
    step of 0.05 changes a gain by ~5 %. ``cosine`` decays from ``learning_rate`` to ``final_fraction`` of it over
    ``steps``; ``warmup_cosine`` first ramps up linearly over ``warmup_steps``."""

    name: Literal["adam", "sgd"] = "adam"
    learning_rate: F32 = Field(0.05, gt=0.0, le=10.0)
    clip_norm: F32 | None = Field(1.0, gt=0.0)
    schedule: Literal["constant", "cosine", "warmup_cosine"] = "cosine"
    warmup_steps: int = Field(0, ge=0, le=1_000_000)
    final_fraction: F32 = Field(0.1, ge=0.0, le=1.0)
    b1: F32 = Field(0.9, ge=0.0, le=1.0)
    b2: F32 = Field(0.999, ge=0.0, le=1.0)


class EstimatorSpec(Strict):
    """The training gradient.

    ``name``: ``auto``, ``pathwise``, ``smoothed_pathwise``, ``smoothed`` or ``fd``. ``auto`` tries the
    candidates in the order the evidence gives (``prefer``, else the ``winner`` ranking of the sample-efficiency
    results file ``evidence``; ``default``: the one shipped in ``tuning/evidence/``) and trains with the first
    that passes its check (:mod:`mjx_push.tuning.check`).
    ``sigma``: sd of the perturbations of ``theta`` (smoothed) and the default finite-difference step;
    ``pairs``: antithetic pairs per training trial; ``mode``: pathwise derivatives by ``forward`` or ``reverse``
    mode; ``smoothing_mm`` / ``smoothing_strength``: the contacts from distance of ``smoothed_pathwise``
    (``mjx_adapter.ContactSmoothing``; derivatives only).
    """

    name: Literal["auto", "pathwise", "smoothed_pathwise", "smoothed", "fd"] = "auto"
    sigma: F32 = Field(0.1, gt=0.0, le=10.0)
    pairs: int = Field(2, ge=1, le=4096)
    mode: Literal["forward", "reverse"] = "forward"
    smoothing_mm: F32 = Field(2.0, gt=0.0, le=100.0)
    smoothing_strength: F32 = Field(0.01, gt=0.0, le=0.5)
    prefer: seq(Literal["pathwise", "smoothed_pathwise", "smoothed"]) | None = Field(None, min_length=1)
    evidence: str | None = Field("default", min_length=1, max_length=4096)

    @model_validator(mode="after")
    def _one_source(self):
        if self.prefer is not None and len(set(self.prefer)) != len(self.prefer):
            raise ValueError(f"prefer: each estimator at most once, got {list(self.prefer)}")
        return self


class CheckSpec(Strict):
    """The estimator check: each estimator against central differences of the batch-mean objective.

    At ``settings`` gain settings (theta = 0 and ``settings - 1`` random points at distance ``radius``), on
    ``trials`` training trials with common random numbers: central FD at ``fd_step`` (default
    ``estimator.sigma``) is the reference, FD at ``fd_step_small`` (default ``fd_step / 4``) shows whether the
    objective is smooth at that scale. A derivative estimator passes when at every setting its cosine with the
    reference is >= ``min_cosine`` and its relative error <= ``max_rel_error``; the smoothed one when its cosine
    is >= ``smoothed_min_cosine``. An estimator named in the spec that fails stops the job with the figures,
    unless ``fallback`` lets it train with the smoothed estimator instead.
    """

    enabled: bool = True
    settings: int = Field(3, ge=1, le=100)
    radius: F32 = Field(0.2, ge=0.0, le=10.0)
    trials: int = Field(8, ge=1, le=1_000_000)
    pairs: int = Field(8, ge=1, le=4096)
    fd_step: F32 | None = Field(None, gt=0.0, le=10.0)
    fd_step_small: F32 | None = Field(None, gt=0.0, le=10.0)
    min_cosine: F32 = Field(0.9, ge=-1.0, le=1.0)
    max_rel_error: F32 = Field(0.5, gt=0.0)
    smoothed_min_cosine: F32 = Field(0.5, ge=-1.0, le=1.0)
    fallback: bool = False


class ReportSpec(Strict):
    """What the final held-out comparison runs: ``perception`` (``oracle``, and ``cnn`` for the tactile CNN in
    the loop through the engine) and the bins of the y_targ histogram."""

    perception: seq(Literal["oracle", "cnn"]) = Field(("oracle",), min_length=1, max_length=2)
    histogram_bins: int = Field(30, ge=2, le=1000)

    @model_validator(mode="after")
    def _oracle_first(self):
        if self.perception[0] != "oracle" or len(set(self.perception)) != len(self.perception):
            raise ValueError(
                f"perception: [oracle] or [oracle, cnn] (the oracle's figures select and report the "
                f"gains), got {list(self.perception)}"
            )
        return self


class ScheduleSpec(Strict):
    """Gain scheduling (:mod:`mjx_push.schedule`): near/far gain sets and their sigmoid blend.

    ``free_blend``: tune the blend radius and width too (log transform); ``near_alignment_scale``: the near set
    starts with align_kp/ki/kd = base x this (the paper's zone, made smooth); ``near`` / ``far``: start values
    overriding either set (gain field -> number or 6-list; checked as gains: ``control.check_gains_mapping``);
    ``free_sets``: which sets the free entries tune; ``keep_approach_zone``: keep ``base_gains``' approach
    radius in both sets (default 0: the schedule replaces the zone).
    """

    blend_radius_mm: F32 = Field(60.0, gt=0.0)
    blend_width_mm: F32 = Field(10.0, gt=0.0)
    free_blend: bool = True
    near_alignment_scale: F32 = Field(0.1, gt=0.0)
    near: dict[str, Any] = Field(default_factory=dict)
    far: dict[str, Any] = Field(default_factory=dict)
    free_sets: seq(Literal["near", "far"]) = Field(("near", "far"), min_length=1)
    keep_approach_zone: bool = False

    @model_validator(mode="after")
    def _sets(self):
        for k in ("near", "far"):
            for f in getattr(self, k):
                if f in control.REMOVED_FIELDS:
                    raise ValueError(
                        f"{k}.{f}: this field was removed from the controller ({control.REMOVED_FIELDS[f]}); delete it"
                    )
                if f not in schedule.FIELDS:
                    raise ValueError(f"{k}: unknown gain field {f!r}; allowed: {sorted(schedule.FIELDS)}")
        return self

    def __hash__(self):
        return hash(
            (
                self.blend_radius_mm,
                self.blend_width_mm,
                self.free_blend,
                self.near_alignment_scale,
                repr(sorted(self.near.items())),
                repr(sorted(self.far.items())),
                self.free_sets,
                self.keep_approach_zone,
            )
        )

    def start_sets(self, base: dict) -> tuple[dict, dict]:
        """The near and far gain sets the schedule starts from, given ``base`` (a gains mapping)."""
        near, far = dict(base), dict(base)
        if not self.keep_approach_zone:
            near["approach_radius"] = far["approach_radius"] = 0.0
        for f in ("align_kp", "align_ki", "align_kd"):
            near[f] = float(near[f]) * self.near_alignment_scale
        return {**near, **self.near}, {**far, **self.far}


def check_start_sets(sch: ScheduleSpec, base: dict) -> None:
    """Each set the schedule starts from must be a valid gain set (``InputError`` naming ``schedule.near`` or
    ``schedule.far`` and the field: a negative ``int_clip`` or a removed field is refused)."""
    for name, d in zip(("near", "far"), sch.start_sets(base), strict=True):
        control.check_gains_mapping(d, f"schedule.{name}")
