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
exec .venv/bin/python -m pytest "$@"

