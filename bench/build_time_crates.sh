#!/usr/bin/env bash
# What Cargo.toml's `[profile.dev.package]` table of build-time crates (proc macros, build-script
# helpers, unused C libraries at opt-level 0) saves, side by side in one run: a clean
# `cargo check` of PACKAGE in a fresh target directory, first with the table overridden back to
# the opt-level 2 of the `"*"` override (`--config`, as before the table existed), then as the
# manifest has it; prints the wall time of each.
# Usage (from the workspace root): bench/build_time_crates.sh
# Environment: PACKAGE (umr_core).
set -euo pipefail
cd "$(dirname "$0")/.."
package="${PACKAGE:-umr_core}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mapfile -t names < <(sed -n 's/^\([A-Za-z0-9_-]*\) = { opt-level = 0 }$/\1/p' Cargo.toml)
if [ "${#names[@]}" -eq 0 ]; then
    echo "$0: no '<name> = { opt-level = 0 }' lines in Cargo.toml" >&2
    exit 1
fi
baseline_config=()
for name in "${names[@]}"; do
    baseline_config+=(--config "profile.dev.package.$name.opt-level=2")
done
echo "cargo check -p $package --lib; ${#names[@]} crates in the table; $(nproc) cores"
for which in baseline table; do
    extra=()
    if [ "$which" = baseline ]; then extra=("${baseline_config[@]}"); fi
    start="$(date +%s%N)"
    CARGO_INCREMENTAL=0 cargo check --locked --quiet -p "$package" --lib "${extra[@]}" \
        --target-dir "$work/$which"
    end="$(date +%s%N)"
    awk -v w="$which" -v ns="$((end - start))" 'BEGIN { printf "%-8s %7.1f s\n", w, ns / 1e9 }'
    rm -rf "$work/$which"
done
