#!/usr/bin/env bash
# Set up what is missing (Chromium included, for the browser tests), lint, check the import
# contracts (pyproject.toml), build the docs, run every test.
# Extra arguments go to pytest: ./test.sh -k filter
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh --browser
.venv/bin/python -m ruff check .
.venv/bin/lint-imports
NO_MKDOCS_2_WARNING=1 .venv/bin/mkdocs build --strict -q -d site   # the docs (docs/contributing.md)
# Two workers, a test file each at a time (its module fixtures, a server, a browser or a
# cluster, start once): most tests wait on one core for a subprocess, a page or a small
# render, so two files at once take two thirds of the time of one after the other.
# Extra arguments go after, so `-n 0` runs them in this process.
exec .venv/bin/python -m pytest -n 2 --dist loadfile "$@"

