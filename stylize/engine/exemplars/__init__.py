"""Exemplar images of the by-example noise (:mod:`stylize.engine.byexample`); licences in
LICENSES.md."""
