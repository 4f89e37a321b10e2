#!/usr/bin/env bash
# The one Python environment of the tests and benchmarks: <workspace>/.venv with the packages
# pinned in scripts/requirements.txt. Created on the first run and again only when the
# requirements change; prints the path of its python. Usage: scripts/python-env.sh
set -euo pipefail
cd "$(dirname "$0")/.."
venv="$PWD/.venv"
requirements="$PWD/scripts/requirements.txt"
stamp="$venv/requirements.sha256"
want="$(sha256sum "$requirements" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    echo "creating $venv from $requirements" >&2
    rm -rf "$venv"
    if ! python3 -m venv "$venv" >&2 2>/dev/null; then
        # Debian's system python needs its venv module as a package.
        if command -v apt-get >/dev/null 2>&1; then
            sudo=""
            if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
            $sudo apt-get update -qq >&2
            DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq python3-venv >&2
        fi
        rm -rf "$venv"
        python3 -m venv "$venv" >&2
    fi
    "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet -r "$requirements" >&2
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
