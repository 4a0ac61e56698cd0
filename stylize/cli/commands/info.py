"""``stylize info FILE``: print the parameters stored in an output, as a preset JSON."""

from __future__ import annotations

import json


def register(subparsers) -> None:
    p = subparsers.add_parser("info", help="print the preset JSON stored in an output file",
                              description="Prints only the JSON, so `stylize info a.png > "
                                          "p.json; stylize texture p.json -o b.png` renders "
                                          "the same image.")
    p.add_argument("file", metavar="FILE")
    p.set_defaults(run=run)


def run(args) -> int:
    from ...io.images import read_params

    print(json.dumps(read_params(args.file), indent=2, sort_keys=True))
    return 0
