"""benchmarks/photo_memory.py's own measuring parts: the photo sizes, the procedural photo,
and a child process's own peak resident memory."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path
from types import SimpleNamespace

from stylize.io.images import read_header

ROOT = Path(__file__).resolve().parent.parent


def benchmark() -> SimpleNamespace:
    """The script's functions (it is not a package module: run as a file, main() not called)."""
    return SimpleNamespace(**runpy.run_path(str(ROOT / "benchmarks" / "photo_memory.py")))

def test_benchmark_photo_sizes_and_the_procedural_photo(tmp_path):
    bench = benchmark()
    assert bench.photo_size(12) == (4000, 3000)
    path = bench.make_photo(tmp_path / "p.png", (203, 150))
    spec = read_header(path)
    assert (spec.width, spec.height) == (203, 150)


def test_benchmark_measures_a_childs_own_peak():
    # A child that touches 200 MiB peaks at least there; a child that does nothing peaks
    # at its own few MiB, not at this process' (pytest's, some hundreds of MiB), which is
    # what its ru_maxrss would say.
    bench = benchmark()
    big = bench.child_run([sys.executable, "-c",
                           "b = bytearray(200 * 2**20); b[::4096] = b'x' * len(b[::4096])"])
    small = bench.child_run([sys.executable, "-c", "pass"])
    assert big["status"] == 0 and small["status"] == 0
    assert big["peak_mib"] >= 200 and small["peak_mib"] < 50
