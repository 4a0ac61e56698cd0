#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian 12 / Ubuntu machine (run as root, or with sudo):
# system libraries through apt-get, a virtual environment at .venv, stylize installed editable
# with its extras (cluster: Ray, for `stylize photo --ray`; window: moderngl-window, for
# samples/live_window.py; and their tests). Quick when nothing is missing: apt is asked only
# for absent packages, pip only when pyproject.toml changed since the last install.
#   scripts/setup.sh            engine, photo, mesh and app
#   scripts/setup.sh --browser  also Chromium, for the browser tests
#   scripts/setup.sh --gmic     also G'MIC, the optional baseline of `stylize evaluate photos`
#                               (about a hundred packages, so not in the default set)
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libglib2.0-0 libgomp1)
for option in "$@"; do
    case "$option" in
        --browser) packages+=(chromium fonts-dejavu-core) ;;
        --gmic) packages+=(gmic) ;;
        *) echo "setup: unknown option $option (--browser, --gmic)" >&2; exit 2 ;;
    esac
done

python=""
for candidate in python3.13 python3.12 python3.11 python3; do
    if command -v "$candidate" >/dev/null 2>&1 &&
        "$candidate" -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
        python=$(command -v "$candidate")
        break
    fi
done
if [[ -z "$python" ]]; then
    packages+=(python3 python3-venv)
elif [[ ! -x .venv/bin/python ]] && ! "$python" -c 'import ensurepip' 2>/dev/null; then
    packages+=(python3-venv)
fi

missing=()
for package in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$package")
    fi
done
if ((${#missing[@]})); then
    echo "setup: installing system packages: ${missing[*]}" >&2
    sudo=""
    if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends \
        "${missing[@]}" >/dev/null
fi
if [[ -z "$python" ]]; then
    python=$(command -v python3)
fi

if [[ ! -x .venv/bin/python ]]; then
    echo "setup: creating .venv with $python" >&2
    "$python" -m venv .venv
fi
stamp=.venv/.stylize-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [[ ! -f "$stamp" || "$(cat "$stamp")" != "$want" ]] || ! .venv/bin/python -c 'import stylize' 2>/dev/null; then
    echo "setup: installing stylize and its dependencies into .venv" >&2
    # pip's and the build backend's chatter goes to a log, shown only when the install fails.
    log=.venv/install.log
    if ! { .venv/bin/python -m pip install -q --upgrade pip "setuptools>=77" &&
        .venv/bin/python -m pip install -q -e ".[mesh,app,bench,cluster,window,dev]"; } >"$log" 2>&1; then
        cat "$log" >&2
        echo "setup: the install failed (log: $log)" >&2
        exit 1
    fi
    echo "$want" >"$stamp"
fi
