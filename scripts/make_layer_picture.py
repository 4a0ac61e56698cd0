"""Draw the package's layers and the imports between them (run from the repo root):

    .venv/bin/python scripts/make_layer_picture.py [--check]

The rows are the layers contract of ``[tool.importlinter]`` in pyproject.toml, top layer
first, ``a | b`` sharing a row; the arrows are the imports found in the source, every
``import`` and ``from ... import`` of every module, those inside functions included, folded
to the subpackage they name. So the picture is what the code does, checked against what
the contract allows: an arrow that points up or sideways would be drawn red (``lint-imports``
fails on it too). Writes docs/layers.svg; ``--check`` only says whether that file is current
(tests/test_docs.py runs it).
"""

from __future__ import annotations

import argparse
import ast
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PICTURE = ROOT / "docs" / "layers.svg"
PACKAGE = "stylize"

WIDTH = 860
ROW_HEIGHT = 78
BOX_HEIGHT = 34
MARGIN = 24


def layer_rows(pyproject: Path = ROOT / "pyproject.toml") -> list[list[str]]:
    """The layers contract's rows, top first: each a list of subpackage names."""
    config = tomllib.loads(pyproject.read_text("utf-8"))["tool"]["importlinter"]
    contract = next(c for c in config["contracts"] if c["type"] == "layers")
    return [[name.strip().removeprefix(PACKAGE + ".") for name in row.split("|")]
            for row in contract["layers"]]


def _subpackage(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == PACKAGE and len(parts) > 1 else None


def package_imports(source: Path = ROOT / PACKAGE) -> set[tuple[str, str]]:
    """(importer, imported) subpackage pairs, one per pair that any import makes."""
    pairs = set()
    subpackages = {p.parent.name for p in source.glob("*/__init__.py")}
    for path in sorted(source.rglob("*.py")):
        module_parts = [PACKAGE, *path.relative_to(source).with_suffix("").parts]
        if module_parts[-1] == "__init__":
            module_parts.pop()
        importer = _subpackage(".".join(module_parts))
        if importer not in subpackages:
            continue
        tree = ast.parse(path.read_text("utf-8"), str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    # "from ..x import y" in a.b.c: up `level` packages from the module's own.
                    base = module_parts[: len(module_parts) - node.level
                                        + (path.name == "__init__.py")]
                    stem = ".".join(base + ([node.module] if node.module else []))
                else:
                    stem = node.module or ""
                # "from stylize import engine" names a subpackage as "from .engine import x" does.
                targets = [f"{stem}.{alias.name}" for alias in node.names]
            else:
                continue
            for target in targets:
                imported = _subpackage(target)
                if imported in subpackages and imported != importer:
                    pairs.add((importer, imported))
    return pairs


def picture(rows: list[list[str]], imports: set[tuple[str, str]]) -> str:
    """The SVG text: a box per subpackage, on its layer's row, and an arrow per import."""
    height = 2 * MARGIN + len(rows) * ROW_HEIGHT
    centre: dict[str, tuple[float, float]] = {}
    level: dict[str, int] = {}
    width: dict[str, float] = {}
    boxes = []
    for index, row in enumerate(rows):
        y = MARGIN + index * ROW_HEIGHT + (ROW_HEIGHT - BOX_HEIGHT) / 2
        cell = (WIDTH - 2 * MARGIN) / len(row)
        box_width = min(cell - 24, 220)
        for slot, name in enumerate(row):
            x = MARGIN + slot * cell + (cell - box_width) / 2
            centre[name] = (x + box_width / 2, y)
            level[name] = index
            width[name] = box_width
            boxes.append(
                f'<rect x="{x:.1f}" y="{y:.1f}" width="{box_width:.1f}" height="{BOX_HEIGHT}" '
                f'rx="6" class="box"/>\n'
                f'<text x="{x + box_width / 2:.1f}" y="{y + BOX_HEIGHT / 2 + 5:.1f}">'
                f"{PACKAGE}.{name}</text>")
    drawn = sorted((importer, imported) for importer, imported in imports
                   if importer in centre and imported in centre)
    # Each box spreads its arrows over its edge, ordered by where the other end lies, so
    # that arrows to different packages leave and arrive apart.
    leaving: dict[str, list] = {}
    arriving: dict[str, list] = {}
    for importer, imported in drawn:
        leaving.setdefault(importer, []).append(imported)
        arriving.setdefault(imported, []).append(importer)

    def port(name: str, others: list[str], other: str) -> float:
        order = sorted(others, key=lambda o: (centre[o][0], level[o]))
        spread = width[name] - 24  # ports keep clear of the rounded corners
        return centre[name][0] + spread * ((order.index(other) + 0.5) / len(order) - 0.5)

    arrows = []
    for importer, imported in drawn:
        x0, x1 = port(importer, leaving[importer], imported), port(imported,
                                                                   arriving[imported], importer)
        y0, y1 = centre[importer][1], centre[imported][1]
        downward = level[imported] > level[importer]
        start, end = (y0 + BOX_HEIGHT, y1) if downward else (y0, y1 + BOX_HEIGHT)
        bend = (end - start) / 2
        # An arrow past a layer in one column would run through the boxes between: it
        # swings out to the side instead.
        span = abs(level[imported] - level[importer])
        swing = 0.0
        if span > 1 and abs(centre[importer][0] - centre[imported][0]) < 1:
            swing = (1 if x1 >= centre[imported][0] else -1) * (70 + 28 * span)
        arrows.append(
            f'<path d="M{x0:.1f},{start:.1f} C{x0 + swing:.1f},{start + bend:.1f} '
            f'{x1 + swing:.1f},{end - bend:.1f} {x1:.1f},{end:.1f}" '
            f'class="{"down" if downward else "wrong"}" marker-end="url(#head)"/>')
    style = ("text{font:13px sans-serif;text-anchor:middle;fill:#222}"
             ".box{fill:#eef3fb;stroke:#47628f;stroke-width:1.2}"
             ".down{fill:none;stroke:#47628f;stroke-opacity:.35;stroke-width:1.1}"
             ".wrong{fill:none;stroke:#d22;stroke-width:2}")
    return "\n".join([
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" '
        f'viewBox="0 0 {WIDTH} {height}">',
        f"<title>{PACKAGE}: layers, top first, and the imports between its packages</title>",
        f"<style>{style}</style>",
        '<defs><marker id="head" viewBox="0 0 8 8" refX="8" refY="4" markerWidth="7" '
        'markerHeight="7" orient="auto"><path d="M0,0 L8,4 L0,8 z" fill="#47628f"/></marker>'
        "</defs>",
        '<rect width="100%" height="100%" fill="#fff"/>',
        *arrows, *boxes, "</svg>", ""])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when docs/layers.svg is not the current picture")
    args = parser.parse_args(argv)
    text = picture(layer_rows(), package_imports())
    if args.check:
        current = PICTURE.exists() and PICTURE.read_text("utf-8") == text
        if not current:
            print(f"{PICTURE.relative_to(ROOT)} is out of date: run "
                  "scripts/make_layer_picture.py", file=sys.stderr)
        return 0 if current else 1
    PICTURE.write_text(text, "utf-8")
    print(f"wrote {PICTURE.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
