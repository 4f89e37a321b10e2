# Sourced by the bench scripts: `shared_file RELATIVE_PATH` prints the path of a file of the
# shared material (`$UMR_SHARED_DIR`, default `<workspace>/../shared`) or stops the script
# naming it; `$python` is the project venv's Python (scripts/python-env.sh). Run from the
# workspace root.
shared="${UMR_SHARED_DIR:-$(pwd)/../shared}"
shared_file() {
    local path="$shared/$1"
    [ -e "$path" ] || { echo "missing $path (set UMR_SHARED_DIR)" >&2; exit 1; }
    printf '%s\n' "$path"
}
python="$(scripts/python-env.sh)"
