"""The tuner's errors: both are input errors, which ``mjx-push tune`` prints as one line (exit 2)."""

from __future__ import annotations

from mjx_push import validation


class SpecError(validation.InputError):
    """A tuning spec is invalid; the message names the field."""


class TuneError(validation.InputError):
    """A tuning job cannot run as asked (resume mismatch, placement failure); the message says why."""
