#!/usr/bin/env bash
# What building the tests' dependencies unoptimised (Cargo.toml's `"*"` override at opt-level 0,
# the crates the tests run hot kept at 2) saves, side by side in one run: a clean
# `cargo test --workspace --no-run` (the test step's build in scripts/check.sh) in a fresh
# target directory, first with the `"*"` override back at opt-level 2 (`--config`, as before),
# then as the manifest has it; then, in each build, `cargo test --workspace` itself, so the
# price the tests pay at run time is beside the build time saved. Prints the wall times.
# Usage (from the workspace root): bench/test_build_time.sh
# Environment: KEEP=1 keeps the target directories (under target/test_build_time/).
set -euo pipefail
cd "$(dirname "$0")/.."
work="$PWD/target/test_build_time"
rm -rf "$work"
mkdir -p "$work"
if [ "${KEEP:-0}" != 1 ]; then trap 'rm -rf "$work"' EXIT; fi
export CARGO_INCREMENTAL=0
seconds() { awk -v ns="$1" 'BEGIN { printf "%7.1f s", ns / 1e9 }'; }
# A failed build or test run shows its log's end before the trap removes it.
run_logged() {
    local log="$1"
    shift
    "$@" >"$log" 2>&1 || { tail -n 40 "$log" >&2; echo "$0: failed: $*" >&2; exit 1; }
}
echo "clean cargo test --workspace --no-run, then cargo test --workspace; $(nproc) cores"
for which in opt2 manifest; do
    extra=()
    if [ "$which" = opt2 ]; then extra=(--config 'profile.dev.package."*".opt-level=2'); fi
    start="$(date +%s%N)"
    run_logged "$work/$which.build.log" \
        cargo test --workspace --locked --quiet --no-run "${extra[@]}" --target-dir "$work/$which"
    built="$(date +%s%N)"
    run_logged "$work/$which.test.log" \
        cargo test --workspace --locked --quiet "${extra[@]}" --target-dir "$work/$which"
    tested="$(date +%s%N)"
    printf '%-8s build %s   tests %s\n' "$which" "$(seconds "$((built - start))")" \
        "$(seconds "$((tested - built))")"
    if [ "${KEEP:-0}" != 1 ]; then rm -rf "${work:?}/$which"; fi
done
