"""A dependency-free progress bar on stderr (silent when stderr is not a terminal,
unless forced), for renders, batches and benchmarks."""

from __future__ import annotations

import sys
import time


class Progress:
    def __init__(self, label: str, total: int, stream=None, force: bool = False):
        self.label = label
        self.total = max(1, total)
        self.stream = stream or sys.stderr
        self.enabled = force or getattr(self.stream, "isatty", lambda: False)()
        self.start = time.perf_counter()
        self.done = 0

    def update(self, done: int | None = None, total: int | None = None) -> None:
        if total is not None:
            self.total = max(1, total)
        self.done = self.done + 1 if done is None else done
        if not self.enabled:
            return
        fraction = min(1.0, self.done / self.total)
        bar = "#" * int(fraction * 30)
        elapsed = time.perf_counter() - self.start
        self.stream.write(f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {elapsed:5.1f}s")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()

    def __call__(self, done: int, total: int) -> None:
        self.update(done, total)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
