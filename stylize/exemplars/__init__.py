"""Exemplar images of the by-example noise (:mod:`stylize.byexample`); licences in
LICENSES.md."""
