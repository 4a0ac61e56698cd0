"""The process's standard error while native libraries decode files.

Example:

>>> import os
>>> from stylize.io.stderr import native_stderr_dropped
>>> with native_stderr_dropped():
...     written = os.write(2, b"libpng warning: this goes nowhere\\n")
>>> written
34
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager


@contextmanager
def native_stderr_dropped():
    """libpng and libjpeg print their own complaints on the process's stderr while a damaged
    file is decoded; OpenImageIO hands the same error back, reported in one line, so their
    copies are dropped (file descriptor 2 points to /dev/null meanwhile). For the command
    line only: another thread's messages would be dropped too."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
