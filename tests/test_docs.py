"""The docs: every example runs (or says why it cannot), and the preset format page matches
the parser.

Examples are the ```sh, ```bash and ```python blocks of README.md, BENCHMARKS.md and
docs/*.md. Each runs in a fresh temporary folder holding links to the repository's
``samples`` and ``.venv`` (so paths read as from the repository root), with ``.venv/bin``
first on PATH and ``REPO`` set to the repository root: Python with the venv's interpreter,
shell with ``bash -e -o pipefail``. A block whose previous line is
``<!-- not run: REASON -->`` is not run; ``<!-- slow -->`` runs it only in the slow tests.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = ROOT / ".venv" / "bin"
LANGUAGES = {"sh": "shell", "bash": "shell", "shell": "shell", "python": "python"}
_FENCE = re.compile(r"^(\s*)```\s*([\w-]*)\s*$")
_NOT_RUN = re.compile(r"^<!-- not run: (.+\S) -->$")
_SLOW = "<!-- slow -->"


@dataclass(frozen=True)
class Block:
    path: Path
    line: int  # of the opening fence, 1-based
    language: str  # "shell" or "python"
    code: str
    not_run: str | None  # the reason, for a block marked not run
    slow: bool

    @property
    def name(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def doc_files() -> list[Path]:
    return [ROOT / "README.md", ROOT / "BENCHMARKS.md",
            *sorted((ROOT / "docs").glob("*.md"))]


def code_blocks(path: Path) -> list[Block]:
    """Every fenced block of a runnable language in ``path``, with the marker before it."""
    lines = path.read_text(encoding="utf-8").split("\n")
    blocks, index = [], 0
    while index < len(lines):
        opening = _FENCE.match(lines[index])
        if not opening:
            index += 1
            continue
        indent, language = opening.groups()
        end = index + 1
        while end < len(lines) and lines[end].rstrip() != f"{indent}```":
            end += 1
        previous = next((lines[i].strip() for i in range(index - 1, -1, -1)
                         if lines[i].strip()), "")
        if language in LANGUAGES:
            body = [line[len(indent):] if line.startswith(indent) else line.lstrip()
                    for line in lines[index + 1:end]]
            marker = _NOT_RUN.match(previous)
            blocks.append(Block(path, index + 1, LANGUAGES[language], "\n".join(body) + "\n",
                                marker.group(1) if marker else None, previous == _SLOW))
        index = end + 1
    return blocks


ALL_BLOCKS = [block for path in doc_files() for block in code_blocks(path)]


def _cases(slow: bool):
    return [pytest.param(block, id=block.name) for block in ALL_BLOCKS
            if block.not_run is None and block.slow == slow]


def run_block(block: Block, folder: Path, timeout: float) -> subprocess.CompletedProcess:
    for name in ("samples", ".venv"):
        (folder / name).symlink_to(ROOT / name)
    env = {**os.environ, "PATH": f"{VENV_BIN}{os.pathsep}{os.environ.get('PATH', '')}",
           "REPO": str(ROOT), "STYLIZE_CACHE_DIR": str(folder / ".cache")}
    env.pop("PYTHONPATH", None)
    if block.language == "python":
        command = [str(VENV_BIN / "python"), "-c", block.code]
    else:
        command = ["bash", "-e", "-o", "pipefail", "-c", block.code]
    return subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL)


@pytest.mark.parametrize("block", _cases(slow=False))
def test_example_runs(block, tmp_path):
    result = run_block(block, tmp_path, timeout=120)
    assert result.returncode == 0, (
        f"{block.name} exited {result.returncode}\n{result.stdout[-2000:]}"
        f"\n{result.stderr[-2000:]}")


@pytest.mark.slow
@pytest.mark.parametrize("block", _cases(slow=True))
def test_slow_example_runs(block, tmp_path):
    result = run_block(block, tmp_path, timeout=600)
    assert result.returncode == 0, (
        f"{block.name} exited {result.returncode}\n{result.stdout[-2000:]}"
        f"\n{result.stderr[-2000:]}")


def test_every_example_is_found_and_each_skip_says_why():
    assert len(ALL_BLOCKS) >= 20
    assert sum(block.not_run is None for block in ALL_BLOCKS) >= 5
    for block in ALL_BLOCKS:
        assert block.code.strip(), f"{block.name}: an empty block"
        if block.not_run is not None:
            assert len(block.not_run) >= 8, f"{block.name}: say why it is not run"


def test_the_marker_convention_is_read():
    sample = ROOT / "docs" / "contributing.md"
    blocks = code_blocks(sample)
    assert any(block.not_run for block in blocks)
    assert all(block.language in ("shell", "python") for block in blocks)


# -- the preset format page against the parser ----------------------------------------------

PRESET_PAGE = ROOT / "docs" / "presets.md"
_SCHEMA = re.compile(r"^<!-- schema: ([\w.]+) -->$")


def schema_tables() -> dict[str, dict[str, dict[str, str]]]:
    """{section: {key: {"type", "range", "default", "meaning"}}} from the page's tables."""
    tables: dict[str, dict[str, dict[str, str]]] = {}
    lines = PRESET_PAGE.read_text(encoding="utf-8").split("\n")
    for index, line in enumerate(lines):
        marker = _SCHEMA.match(line.strip())
        if not marker:
            continue
        header = [cell.strip() for cell in lines[index + 1].strip("| ").split("|")]
        assert header == ["key", "type", "range", "default", "meaning"], marker.group(1)
        rows = {}
        for row in lines[index + 3:]:
            if not row.startswith("|"):
                break
            cells = [cell.strip() for cell in row.strip().strip("|").split("|")]
            key = cells[0].strip("`")
            assert key not in rows, f"{marker.group(1)}.{key} listed twice"
            rows[key] = dict(zip(header[1:], cells[1:], strict=True))
        tables[marker.group(1)] = rows
    return tables


def declared_sections() -> dict:
    """{section: its declaration (key -> PresetField)}, one per table of the page. This is
    the one place that names the declaring modules: the spot noise and its kernel in the
    model, each section beside the parser that validates by it (the shipped JSON Schema is
    written from all of them; tests/test_section_fields.py checks each parser against its
    declaration)."""
    from stylize.engine import composite_spec as composite
    from stylize.engine import model
    from stylize.mesh import settings
    from stylize.photo import style

    return {"preset": model.PRESET_FIELDS, "kernel": model.GAUSSIAN_FIELDS,
            "composite": composite.COMPOSITE_FIELDS, "composite.layer": composite.LAYER_FIELDS,
            "composite.mask": composite.MASK_FIELDS, "photo": style.PHOTO_FIELDS,
            "photo.layer": style.LAYER_FIELDS, "photo.lines": style.LINE_FIELDS,
            "mesh": settings.MESH_FIELDS}


def _parser():
    """What the parsers accept, section by section, from their declarations: (keys, numbers,
    choices, defaults), each {section: ...}."""
    declared = declared_sections()
    keys = {section: set(fields) for section, fields in declared.items()}
    numbers = {section: {key: (spec.low, spec.high) for key, spec in fields.items()
                         if spec.kind in ("number", "integer", "numbers")}
               for section, fields in declared.items()}
    choices = {section: {key: spec.choices for key, spec in fields.items()
                         if spec.kind == "choice"}
               for section, fields in declared.items()}
    defaults = {section: {key: spec.default for key, spec in fields.items()
                          if spec.default is not None and not spec.required}
                for section, fields in declared.items()}
    return keys, numbers, choices, defaults


def _required():
    """{section: keys a preset must give}, from the declarations."""
    return {section: {key for key, spec in fields.items() if spec.required}
            for section, fields in declared_sections().items()}


def _range(text: str) -> tuple[float, float] | None:
    found = re.search(r"(-?[\d.]+) to (-?[\d.]+)", text)
    return (float(found.group(1)), float(found.group(2))) if found else None


def _default(text: str):
    found = re.fullmatch(r"`([^`]+)`(.*)", text)
    return json.loads(found.group(1)) if found else None


def _same(documented, parsed) -> bool:
    if isinstance(parsed, tuple | list):
        return list(documented) == list(parsed)
    return documented == parsed


def test_the_preset_page_lists_every_key_the_parser_accepts():
    tables = schema_tables()
    keys, _, _, _ = _parser()
    assert set(tables) == set(keys)
    for section, expected in keys.items():
        assert set(tables[section]) == expected, section


def test_the_preset_page_gives_the_ranges_and_defaults_the_parser_enforces():
    tables = schema_tables()
    _, numbers, choices, defaults = _parser()
    for section, limits in numbers.items():
        for key, (low, high) in limits.items():
            assert _range(tables[section][key]["range"]) == (low, high), f"{section}.{key}"
    for section, options in choices.items():
        for key, allowed in options.items():
            listed = re.findall(r"`([\w-]+)`", tables[section][key]["range"])
            assert sorted(listed) == sorted(allowed), f"{section}.{key}: {listed}, {allowed}"
    for section, values in defaults.items():
        for key, value in values.items():
            documented = _default(tables[section][key]["default"])
            assert _same(documented, value), f"{section}.{key}: {documented} != {value}"
    for section, rows in tables.items():
        for key, row in rows.items():
            if row["default"] == "required":
                assert key not in defaults.get(section, {}), f"{section}.{key}"
    for section, required in _required().items():
        listed = {key for key, row in tables[section].items() if row["default"] == "required"}
        assert listed == required, section


_BASE = {"frequency": 4, "impulses_per_cell": 1, "density": 1, "jitter": 0.5,
         "weights": [1, 1], "seed": 1,
         "kernel": [{"amplitude": 1, "offset": [0, 0], "scale": [0.2, 0.2], "angle": 0}]}


def _probe(section: str, key: str, value) -> bool:
    """Whether the parser accepts ``value`` for ``section.key`` in an otherwise valid preset."""
    from stylize.base.errors import StylizeError
    from stylize.engine.model import preset_from_dict
    from stylize.mesh.settings import resolve
    from stylize.photo import photo_style

    data = json.loads(json.dumps(_BASE))
    if section == "preset":
        data[key] = value
    elif section == "kernel":
        data["kernel"][0][key] = value
    elif section == "photo" or section == "photo.layer":
        data["photo"] = {key: value}
    elif section == "photo.lines":
        data["photo"] = {"lines": {key: value}}
    elif section == "mesh":
        data["mesh"] = {key: value}
    try:
        preset = preset_from_dict(data)
        if section.startswith("photo"):
            photo_style(preset)
        if section == "mesh":
            resolve(preset, {})
    except StylizeError:
        return False
    return True


@pytest.mark.parametrize("section", ["preset", "kernel", "photo", "photo.layer",
                                     "photo.lines", "mesh"])
def test_the_parser_accepts_the_documented_ends_and_refuses_beyond(section):
    rows = schema_tables()[section]
    for key, row in rows.items():
        limits = _range(row["range"])
        if limits is None or row["type"] not in ("number", "whole number", "2 numbers",
                                                 "3 numbers"):
            continue
        width = {"2 numbers": 2, "3 numbers": 3}.get(row["type"])
        step = 1 if row["type"] == "whole number" else max(1e-3 * (limits[1] - limits[0]),
                                                            1e-6)
        for value, accepted in ((limits[0], True), (limits[1], True),
                                (limits[0] - step, False), (limits[1] + step, False)):
            if row["type"] == "whole number":
                value = int(value)
            probe = [value] * width if width else value
            assert _probe(section, key, probe) == accepted, f"{section}.{key} = {probe}"


# -- the architecture page ---------------------------------------------------------------
def _layer_picture_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "make_layer_picture", ROOT / "scripts" / "make_layer_picture.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_layer_picture_is_the_current_one():
    """docs/layers.svg is drawn from the layers contract and the imports in the source: a
    move of a module or a new import between packages shows as a stale picture here."""
    picture = _layer_picture_module()
    assert picture.main(["--check"]) == 0, "run scripts/make_layer_picture.py"


def test_the_layer_picture_draws_every_package_and_no_arrow_up():
    picture = _layer_picture_module()
    rows = picture.layer_rows()
    drawn = {name for row in rows for name in row}
    packages = {p.parent.name for p in (ROOT / "stylize").glob("*/__init__.py")}
    assert drawn == packages
    level = {name: index for index, row in enumerate(rows) for name in row}
    imports = picture.package_imports()
    assert imports, "the imports between packages were found"
    assert all(level[b] > level[a] for a, b in imports), sorted(
        (a, b) for a, b in imports if level[b] <= level[a])


def test_the_api_page_shows_every_package_in_the_layers_order():
    """docs/api.md's ``<!-- public-api: PACKAGE -->`` lines (scripts/mkdocs_hooks.py): the
    top-level package, then every subpackage, top layer first as the contract lists them."""
    listed = re.findall(r"^<!-- public-api: ([\w.]+) -->$",
                        (ROOT / "docs" / "api.md").read_text("utf-8"), re.MULTILINE)
    assert listed[0] == "stylize"
    subpackages = [name.split(".")[1] for name in listed[1:]]
    rows = _layer_picture_module().layer_rows()
    assert set(subpackages) == {name for row in rows for name in row}
    level = {name: index for index, row in enumerate(rows) for name in row}
    levels = [level[name] for name in subpackages]
    assert levels == sorted(levels), listed


# A path from the repository's root (not the tail of samples/app/...), with a file suffix;
# an upper-case part (stylize/cli/commands/NAME.py) is a pattern, not a file.
_SOURCE_PATH = re.compile(
    r"(?<![\w/.-])((?:stylize|shaders|app|tests|scripts|benchmarks)/[\w/.-]*\w\."
    r"(?:py|glsl|frag|vert|comp|js|css|html|json|sh|svg|png))\b")


def test_every_source_file_the_docs_name_exists():
    missing = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for name in _SOURCE_PATH.findall(path.read_text("utf-8")):
            if re.search(r"/[A-Z]+\.", name):
                continue
            if not (ROOT / name).exists():
                missing.append(f"{path.relative_to(ROOT)}: {name}")
    assert missing == []
