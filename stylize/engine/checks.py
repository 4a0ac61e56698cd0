"""Validators of single values, which every part of a preset (and every job) shares: a
number in a range, a vector of them, a whole number, one of a few choices, and the way an
error quotes the value it refuses. They sit below :mod:`.model` so that a section of a preset
validated in a module of its own (:mod:`.composite_spec`) uses them without importing the
preset's model, whose parser validates that section.
"""

from __future__ import annotations

import json
import math

from ..base.errors import FieldError


def shown(value) -> str:
    """``value`` as an error message quotes it: JSON, cut to a line's worth; a whole number
    too long for that is its size (printing it could pass the int/str conversion limit)."""
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"a number of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    text = json.dumps(value)
    return text if len(text) <= 60 else f"{text[:50]}... ({len(text)} characters)"


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise FieldError(where, f"expected a number, got {shown(value)}")
    try:
        number = float(value)
    except OverflowError:  # a whole number past float's range
        raise FieldError(where, f"{shown(value)} is out of range") from None
    if not math.isfinite(number):
        raise FieldError(where, "must be finite")
    return number


def ranged_number(value, where: str, low: float, high: float) -> float:
    """``value`` as a float in [low, high]; the error names the field ``where``."""
    number = _number(value, where)
    if not low <= number <= high:
        raise FieldError(where, f"{number:g} is out of range (allowed {low:g} to {high:g})")
    return number


def ranged_vector(value, where: str, length: int, low: float, high: float) -> tuple[float, ...]:
    """A list of ``length`` numbers in [low, high]; errors name the element (``where.i``)."""
    if not isinstance(value, list | tuple) or len(value) != length:
        raise FieldError(where, f"expected a list of {length} numbers")
    return tuple(ranged_number(v, f"{where}.{i}", low, high) for i, v in enumerate(value))


def integer(value, where: str, low: int, high: int) -> int:
    """``value`` as a whole number in [low, high] (a float with no fraction counts); the error
    names the field ``where``."""
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise FieldError(where, f"expected a whole number, got {shown(value)}")
    if not low <= value <= high:
        raise FieldError(where, f"{shown(value)} is out of range (allowed {low} to {high})")
    return value


def choice(value, where: str, choices) -> str:
    """``value`` if it is one of ``choices``; the error names the field and lists them."""
    if value not in choices:
        raise FieldError(where, f"{shown(value)} is not one of {', '.join(choices)}")
    return value
