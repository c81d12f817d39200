"""The spec's ``free:`` block: which gains are tuned, and how each is parametrised (:mod:`.params`)::

free:
  kp: [z, alpha, beta]        # vector fields: channels (names or 0-5) or true (all six)
  align_kd: true              # scalars: true, or a mapping:
  align_kp: {transform: log, bounds: [0.01, 2], init: 0.2}
  #   transform: log (default) | softplus | bounded | identity
  #   bounds: [lo, hi] (required for bounded; a clip for the others)
  #   scale: identity/softplus step scale (default |init|, or 1 if init is 0)
  #   init: start value per channel (default: base_gains')
  kd: false                   # not tuned (drops a base spec's entry under extends)
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BeforeValidator, Field, model_validator

from mjx_push import control, schedule, validation
from mjx_push.validation import F32, Strict, seq

#: Fields that cannot be tuned: stop_radius defines "reached".
FROZEN_FIELDS = ("stop_radius",)
#: The schedule's blend, tuned with ``schedule.free_blend``.
SCHEDULE_FIELDS = ("blend_radius_mm", "blend_width_mm")


def _channel(v) -> int:
    if isinstance(v, str):
        if v not in schedule.CHANNELS:
            raise ValueError(f"{v!r} is not one of {list(schedule.CHANNELS)}")
        return schedule.CHANNELS.index(v)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 5:
        raise ValueError(f"expected a channel name {list(schedule.CHANNELS)} or 0-5, got {validation.show(v)}")
    return v


def _values(v):
    """One number or a list of them, as a tuple."""
    return (v,) if isinstance(v, (int, float)) and not isinstance(v, bool) else validation.as_tuple(v)


Channel = Annotated[int, BeforeValidator(_channel)]
Values = Annotated[tuple[F32, ...], BeforeValidator(_values)]


class FreeEntrySpec(Strict):
    """One free gain field: its channels (``()`` for a scalar field), transform, bounds, scale and start value."""

    field: str
    channels: seq(Channel) = ()
    transform: Literal["log", "softplus", "bounded", "identity"] = "log"
    bounds: Annotated[tuple[F32, F32], BeforeValidator(validation.as_tuple)] | None = None
    scale: F32 | None = Field(None, gt=0.0)
    init: Values | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if len(set(self.channels)) != len(self.channels):
            raise ValueError(f"channels: repeated channel(s) in {list(self.channels)}")
        if self.bounds is not None:
            lo, hi = self.bounds
            if not lo < hi:
                raise ValueError(f"bounds: need lo < hi, got {list(self.bounds)}")
            if self.transform in ("log", "softplus") and lo < 0:
                raise ValueError(f"bounds: a {self.transform} gain is positive; lo must be >= 0, got {lo:g}")
        elif self.transform == "bounded":
            raise ValueError("bounds: required for transform 'bounded'")
        n = max(len(self.channels), 1)
        if self.init is not None and len(self.init) not in (1, n):
            raise ValueError(f"init: expected {n} value(s) (one per channel), got {list(self.init)}")
        return self

    def inits(self) -> tuple[float, ...] | None:
        """The start value of each channel (one value given for several channels applies to each)."""
        if self.init is None:
            return None
        n = max(len(self.channels), 1)
        return tuple(self.init) * n if len(self.init) == 1 else tuple(self.init)


def _options(fld: str, opt) -> dict:
    """An entry's options mapping from what the spec wrote (true, a channel list or a mapping)."""
    vector = fld in control.VECTOR_FIELDS
    if opt is True or isinstance(opt, (list, tuple)):
        opt = {"channels": opt}
    if not isinstance(opt, dict):
        raise validation.InputError(
            f"free.{fld}: expected true, false, a channel list or a mapping, got {validation.show(opt)}"
        )
    opt = dict(opt)
    if "field" in opt:
        raise validation.InputError(
            f"free.{fld}: unknown key(s) ['field']; allowed: ['bounds', 'channels', 'init', 'scale', 'transform']"
        )
    chans = opt.pop("channels", True)
    if vector:
        if chans is True:
            chans = list(range(6))
        elif not isinstance(chans, (list, tuple)) or not chans:
            raise validation.InputError(
                f"free.{fld}.channels: expected true or a non-empty list of channels "
                f"{list(schedule.CHANNELS)} or 0-5, got {validation.show(chans)}"
            )
    else:
        if chans is not True:
            raise validation.InputError(f"free.{fld}.channels: {fld} is a scalar field; use true or leave it out")
        chans = []
    return {"field": fld, "channels": chans, **opt}


def parse_free(v, schedule_on: bool, error=validation.InputError) -> tuple[FreeEntrySpec, ...]:
    """The free entries of ``free:``; every error names ``free.FIELD`` and raises ``error``."""
    allowed = control.VECTOR_FIELDS + control.SCALAR_FIELDS + (SCHEDULE_FIELDS if schedule_on else ())
    if v is None:
        raise error("free: required (a mapping of gain field -> channels / true / options)")
    if not isinstance(v, dict):
        raise error(f"free: expected a mapping of gain fields, got {validation.show(v)}")
    out = []
    for fld, opt in v.items():
        if fld in control.REMOVED_FIELDS:
            raise error(f"free.{fld}: this field was removed from the controller ({control.REMOVED_FIELDS[fld]})")
        if fld not in allowed:
            unknown = sorted(set(v) - set(allowed) - set(control.REMOVED_FIELDS))
            raise error(f"free: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
        if fld in FROZEN_FIELDS:
            raise error(f"free.{fld}: stop_radius defines reaching the target and cannot be tuned")
        if fld in SCHEDULE_FIELDS:
            raise error(f"free.{fld}: the blend radius/width are tuned with schedule.free_blend, not under free")
        if opt is False:
            continue
        try:
            out.append(FreeEntrySpec.model_validate(_options(fld, opt)))
        except validation.InputError as e:
            raise error(str(e)) from None
        except validation.ValidationError as e:
            raise error(validation.describe(e, f"free.{fld}", FreeEntrySpec)) from None
    if not out:
        raise error("free: at least one gain must be free")
    return tuple(out)
