"""Exceptions raised by semidamp.

Both derive from builtins so callers can catch them without importing semidamp:
bad input is a ``ValueError``, a numerical method that did not reach its tolerance
is a ``RuntimeError``.
"""

from __future__ import annotations

import difflib
import numbers
from collections.abc import Iterable


class InputError(ValueError):
    """A value given by the user is missing, of the wrong type or not physical."""


class ConvergenceError(RuntimeError):
    """A solver did not reach its tolerance; ``report`` holds what it did reach."""

    def __init__(self, message: str, report: object | None = None) -> None:
        super().__init__(message)
        self.report = report


def suggest(name: str, valid: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the closest valid name, or ``""``."""
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def require_positive(name: str, value: float, unit: str) -> float:
    """Check that ``value`` is a finite number > 0 and return it as float."""
    value = require_finite(name, value, unit)
    if value <= 0.0:
        raise InputError(f"{name} = {value:g} {unit} is not allowed: it must be > 0.")
    return value


def require_nonnegative(name: str, value: float, unit: str) -> float:
    """Check that ``value`` is a finite number >= 0 and return it as float."""
    value = require_finite(name, value, unit)
    if value < 0.0:
        raise InputError(f"{name} = {value:g} {unit} is not allowed: it must be >= 0.")
    return value


def require_finite(name: str, value: float, unit: str = "") -> float:
    """Check that ``value`` is a real, finite number and return it as float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{name} must be a number{_in(unit)}, got {shown(value)}.")
    try:
        value = float(value)
    except OverflowError:
        raise InputError(f"{name} must be finite{_in(unit)}, got {shown(value)}.") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InputError(f"{name} must be finite{_in(unit)}, got {value!r}.")
    return value


def shown(value: object) -> str:
    """``repr(value)``, shortened for an integer too long to read (10**400)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:12]}... ({len(text)} characters)"


def _in(unit: str) -> str:
    return f" (in {unit})" if unit else ""
