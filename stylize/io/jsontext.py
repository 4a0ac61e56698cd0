"""JSON text from the user (preset files, ``--set`` values, the parameters stored in an
image) parsed within limits: every way it can fail is a :class:`JSONTextError` with a
one-line reason, never a RecursionError or the interpreter's own digit-limit ValueError.

Example:

>>> from stylize.io.jsontext import JSONTextError, parse_json
>>> parse_json('{"density": 0.5}')
{'density': 0.5}
>>> try:
...     parse_json("[" * 100 + "]" * 100)
... except JSONTextError as error:
...     print(error)
nested deeper than 64 levels
"""

from __future__ import annotations

import json
import sys

from ..base.limits import MAX_JSON_DEPTH


class JSONTextError(ValueError):
    """The text is not JSON stylize reads; ``str()`` is the reason, for the caller to put
    after the name of what it parsed."""


class MalformedJSON(JSONTextError):
    """The text is not JSON at all (where plain text is also allowed, it is that)."""


def parse_json(text: str) -> object:
    """``json.loads(text)``, refused when malformed, nested deeper than
    :data:`~stylize.base.limits.MAX_JSON_DEPTH` (deeper values would exhaust the recursion of
    copying, validating and printing them) or holding a number too long to convert."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MalformedJSON(f"malformed JSON at line {exc.lineno} column {exc.colno}: "
                            f"{exc.msg}") from None
    except RecursionError:
        raise JSONTextError(f"nested deeper than {MAX_JSON_DEPTH} levels") from None
    except ValueError as exc:  # int("9" * 5000): the interpreter's int/str conversion limit
        if "digits" not in str(exc):
            raise JSONTextError(f"not JSON ({str(exc).splitlines()[0]})") from None
        raise JSONTextError(f"a number is longer than {sys.get_int_max_str_digits()} "
                            f"digits") from None
    _check_depth(data)
    return data


def _check_depth(data: object) -> None:
    level = [data]
    for _ in range(MAX_JSON_DEPTH):
        level = [child for node in level if isinstance(node, dict | list)
                 for child in (node.values() if isinstance(node, dict) else node)]
        if not level:
            return
    if any(isinstance(node, dict | list) for node in level):
        raise JSONTextError(f"nested deeper than {MAX_JSON_DEPTH} levels")
