#!/usr/bin/env bash
# The venv of an integration: DIR/.venv with every package of DIR/requirements.lock, installed
# without dependency resolution (the lock pins them all), and DIR on the venv's path. Made once,
# and again only when the lock changes. Prints the venv's python.
# Usage: scripts/locked-venv.sh integrations/<name>
set -euo pipefail
here="$(cd "$1" && pwd)"
venv="$here/.venv"
lock="$here/requirements.lock"
stamp="$venv/requirements.sha256"
want="$(sha256sum "$lock" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    echo "creating $venv from $lock" >&2
    rm -rf "$venv"
    python3 -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet --no-deps --no-cache-dir -r "$lock" >&2
    site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    echo "$here" > "$site/umr_$(basename "$here").pth"
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
