"""Exemplar images of the by-example noise (:mod:`stylize.engine.byexample`); licences in
LICENSES.md. Their names are listed here, apart from the by-example tables, because a
preset's composite section is validated against them (:mod:`stylize.engine.composite_spec`)
without loading the noise itself."""

from __future__ import annotations

from importlib import resources


def exemplar_names() -> list[str]:
    """The bundled exemplars (``stylize/engine/exemplars/*.png``), sorted."""
    folder = resources.files(__name__)
    return sorted(p.name[:-4] for p in folder.iterdir() if p.name.endswith(".png"))


__all__ = ["exemplar_names"]
