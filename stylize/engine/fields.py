"""The declaration style of the preset format: a :class:`PresetField` per key, in one dict
per object. The preset's own keys (:data:`stylize.engine.model.PRESET_FIELDS`) and each of
its sections (``composite`` here in the engine, ``photo`` and ``mesh`` in the modules that
use them) are declared this way, beside the code that owns them; each parser validates by
its declaration and :mod:`stylize.engine.presets.schema` writes them all as one JSON Schema.

Below :mod:`.model` and :mod:`.composite_spec`, so that both declare their keys with it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

REQUIRED = object()
"""The default of a field a preset must give."""


@dataclass(frozen=True)
class PresetField:
    """One key of a preset or of one of its sections: what it holds, its range and its
    default.

    ``kind``: ``number``, ``integer``, ``numbers`` (``length`` of them), ``choice`` (one of
    ``choices``), ``text`` (matching ``pattern`` where one is given), ``flag`` (true or
    false), ``object`` (a section: the keys ``fields`` declares, or any where it is None),
    ``list`` (``min_length`` to ``length`` objects of the keys ``fields`` declares),
    ``switch`` (true, false, or an object of ``fields``), ``preset`` (a bundled preset's
    name or a preset object), ``kernel`` (the list of Gaussians), ``size``
    (:func:`~stylize.engine.model.parse_size`) or ``uv``
    (:func:`~stylize.engine.model.parse_uv`). A ``default`` of None: absent unless given."""

    kind: str
    description: str
    default: object = None
    low: float | None = None
    high: float | None = None
    length: int | None = None
    choices: tuple[str, ...] = ()
    fields: Mapping[str, PresetField] | None = None
    min_length: int = 0
    pattern: str | None = None

    @property
    def required(self) -> bool:
        """Whether a preset must give the key."""
        return self.default is REQUIRED

    @property
    def limits(self) -> tuple[float, float]:
        """``(low, high)``, for the range checks' arguments."""
        return (self.low, self.high)
