#!/usr/bin/env bash
# The robosuite integration's venv: integrations/robosuite/.venv with requirements.lock,
# installed without dependency resolution (robosuite 1.5.2's metadata pulls a newer MuJoCo
# whose split packages it cannot use) and this package on its path. Installs Debian's
# OSMesa (software OpenGL for the cameras) when it is missing. Prints the venv's python.
# Made once, and again only when requirements.lock changes. Usage: integrations/robosuite/setup.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
venv="$here/.venv"
lock="$here/requirements.lock"
stamp="$venv/requirements.sha256"
want="$(sha256sum "$lock" | cut -d' ' -f1)"
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa && command -v apt-get >/dev/null 2>&1; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    echo "installing libosmesa6" >&2
    $sudo apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq libosmesa6 >&2
fi
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
    echo "creating $venv from $lock" >&2
    rm -rf "$venv"
    python3 -m venv "$venv" >&2
    "$venv/bin/python" -m pip install --quiet --upgrade pip >&2
    "$venv/bin/python" -m pip install --quiet --no-deps --no-cache-dir -r "$lock" >&2
    site="$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')"
    echo "$here" > "$site/umr_robosuite.pth"
    echo "$want" > "$stamp"
fi
echo "$venv/bin/python"
