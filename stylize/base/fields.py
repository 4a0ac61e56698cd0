"""Validating the values a caller passes for a job (not the preset's own keys).

The validators of :mod:`stylize.engine.model` name the field they are given; a job's own fields
(``size``, ``uv``, ``filter``...) go through :func:`requested`, which marks the error's
origin so that each adapter can word it: the CLI as its flag, HTTP as the JSON key.

Example:

>>> from stylize.base.fields import requested_choice, requested_number
>>> requested_number("uv_scale", 2, 0.01, 100)
2.0
>>> requested_choice("filter", "box", ["none", "analytic"])
Traceback (most recent call last):
...
stylize.base.errors.FieldError: filter: "box" is not one of none, analytic
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import TypeVar

from .errors import FieldError

T = TypeVar("T")


def requested(field: str, parse: Callable[..., T], value, *args) -> T:
    """``parse(value, field, *args)``, its :class:`FieldError` marked as the caller's."""
    try:
        return parse(value, field, *args)
    except FieldError as exc:
        raise exc.requested() from None


def requested_number(field: str, value, low: float, high: float) -> float:
    """A finite number in [low, high] passed for the job's ``field``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            low <= value <= high):
        raise FieldError(field, f"expected a number from {low:g} to {high:g}, got "
                                f"{json.dumps(value)[:40]}", "request")
    return float(value)


def requested_choice(field: str, value, choices) -> str:
    """``value`` if it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise FieldError(field, f"{json.dumps(value)[:40]} is not one of {', '.join(choices)}",
                         "request")
    return value


_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def parse_memory(value, where: str = "memory") -> int:
    """Bytes from ``"1G"``, ``"512M"``, ``"1.5GiB"`` or a plain number of bytes (K, M, G, T
    are powers of 1024; a trailing ``B`` or ``iB`` is allowed).

    >>> parse_memory("1G"), parse_memory("512MiB"), parse_memory(2048)
    (1073741824, 536870912, 2048)
    """
    text = str(value).strip().upper().removesuffix("B").removesuffix("I")
    unit = text[-1] if text and text[-1] in "KMGT" else ""
    number = text[:-1] if unit else text
    try:
        amount = float(number)
    except ValueError:
        amount = float("nan")
    if not 0 < amount < 2**50 or isinstance(value, bool):
        raise FieldError(where, f"{str(value)[:40]!r}: expected a size such as 1G or 512M")
    return int(amount * _UNITS[unit])
