"""``stylize presets``: list the bundled presets, or print a preset's JSON Schema."""

from __future__ import annotations

import json
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser("presets", help="list the bundled presets")
    p.add_argument("--json", action="store_true", help="machine-readable list")
    p.add_argument("--schema", action="store_true",
                   help="print the JSON Schema of a preset file instead (the one shipped as "
                        "preset.schema.json)")
    p.set_defaults(run=run)


def run(args) -> int:
    if args.schema:
        from ..preset_schema import complete_schema_text

        sys.stdout.write(complete_schema_text())
        return 0
    from ...engine.presets import bundled_preset_names, load_preset

    rows = []
    for name in bundled_preset_names():
        preset = load_preset(name)
        gaussians = len(preset.kernel) * preset.impulses_per_cell
        rows.append({"name": name, "description": preset.description,
                     "gaussians_per_cell": gaussians})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        width = max(len(r["name"]) for r in rows)
        for r in rows:
            print(f"{r['name']:<{width}}  {r['description']}")
    return 0
