#!/usr/bin/env bash
# The robosuite integration's venv: integrations/robosuite/.venv with requirements.lock,
# installed without dependency resolution (robosuite 1.5.2's metadata pulls a newer MuJoCo
# whose split packages it cannot use) and this package on its path. Installs Debian's
# OSMesa (software OpenGL for the cameras) when it is missing. Prints the venv's python.
# Made once, and again only when requirements.lock changes. Usage: integrations/robosuite/setup.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if ! ldconfig -p 2>/dev/null | grep -q libOSMesa && command -v apt-get >/dev/null 2>&1; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    echo "installing libosmesa6" >&2
    $sudo apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq libosmesa6 >&2
fi
exec "$here/../../scripts/locked-venv.sh" "$here"
