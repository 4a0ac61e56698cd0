#!/usr/bin/env bash
# The main job on the bundled samples: set up what is missing, render every bundled preset
# (and the photo samples) into out/, then open the web app on a bundled sample.
#   ./run.sh             set up, render, serve at http://127.0.0.1:8000
#   ./run.sh --no-serve  set up and render only
set -euo pipefail
cd "$(dirname "$0")"
scripts/setup.sh
.venv/bin/stylize gallery out
if [[ "${1:-}" != "--no-serve" ]] && .venv/bin/stylize serve --help >/dev/null 2>&1; then
    exec .venv/bin/stylize serve
fi
