#!/usr/bin/env bash
# The Ray integration's venv: integrations/ray/.venv with requirements.lock (every package
# pinned) and this package on its path. Made once, and again only when requirements.lock
# changes. Prints the venv's python. Usage: integrations/ray/setup.sh
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
exec "$here/../../scripts/locked-venv.sh" "$here"
