"""The bottom layer, shared by every other package and importing none of them: the structured
errors (:mod:`.errors`), the size limits (:mod:`.limits`), the progress bar
(:mod:`.progress`) and the reading of a job's requested fields (:mod:`.fields`).

Import the modules themselves: this package loads nothing on its own.
"""

__all__ = ["errors", "fields", "limits", "progress"]
