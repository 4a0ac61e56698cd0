"""Progress bars on stderr for renders, batches and benchmarks: tqdm's, with the rate and the
time left, drawn only when stderr is a terminal (unless forced), so logs and pipes stay clean.

Example:

>>> from stylize.base.progress import Progress
>>> with Progress("tiles", total=4) as progress:  # stderr is no terminal here: nothing drawn
...     progress(3, 4)
...     progress.update()
>>> progress.enabled, progress.done
(False, 4)
"""

from __future__ import annotations

import sys


class Progress:
    """A bar for ``total`` steps; call it as ``progress(done, total)`` (the renderers'
    callback) or :meth:`update`. Use as a context manager."""

    def __init__(self, label: str, total: int, stream=None, force: bool = False,
                 quiet: bool = False):
        self.stream = stream or sys.stderr
        self.enabled = not quiet and (force or getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self._bar = None
        if not self.enabled:
            return  # nothing is drawn: tqdm (tens of milliseconds to import) is not loaded
        from tqdm import tqdm

        self._bar = tqdm(total=max(1, total), desc=label, file=self.stream,
                         dynamic_ncols=True, leave=True,
                         bar_format="{desc} {bar} {n_fmt}/{total_fmt} "
                                    "[{elapsed}<{remaining}, {rate_fmt}]")

    def update(self, done: int | None = None, total: int | None = None) -> None:
        """``done`` steps of ``total`` finished (one more step when ``done`` is None)."""
        self.done = self.done + 1 if done is None else done
        if self._bar is None:
            return
        if total is not None and max(1, total) != self._bar.total:
            self._bar.total = max(1, total)
        self._bar.update(self.done - self._bar.n)

    def label(self, text: str) -> None:
        """Replace the bar's label (a cluster run's frames per worker, say)."""
        if self._bar is not None:
            self._bar.set_description_str(text, refresh=False)

    def write(self, message: str) -> None:
        """A line on the bar's stream that does not break the bar."""
        if self._bar is None:
            print(message, file=self.stream)
        else:
            self._bar.write(message, file=self.stream)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def __call__(self, done: int, total: int) -> None:
        self.update(done, total)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
