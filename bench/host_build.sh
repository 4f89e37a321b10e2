#!/usr/bin/env bash
# Compile time of the build-time crates (proc macros, build-script helpers) and the C libraries
# the tests never run, which Cargo.toml's `[profile.dev.package]` table builds at opt-level 0,
# side by side in one run: each round builds all of them from scratch in a fresh target
# directory, once as the baseline (the same table overridden on the command line with `--config`
# back to the opt-level 2 of the `"*"` override, as before the table existed) and once as the
# manifest has it, and prints the wall time of each build.
# Usage (from the workspace root): bench/host_build.sh
# Environment: ROUNDS (1), JOBS (cargo's -j; its default when unset).
set -euo pipefail
cd "$(dirname "$0")/.."
rounds="${ROUNDS:-1}"
jobs=()
if [ -n "${JOBS:-}" ]; then jobs=(-j "$JOBS"); fi
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# The table's crate names, and as package specs every resolved version of those that are proc
# macros or C libraries (`-sys`): the rest (syn, quote, cc, ...) are built as their
# dependencies (cargo cannot build a crate that is only ever a build dependency with `-p`).
mapfile -t names < <(sed -n 's/^\([A-Za-z0-9_-]*\) = { opt-level = 0 }$/\1/p' Cargo.toml)
if [ "${#names[@]}" -eq 0 ]; then
    echo "$0: no '<name> = { opt-level = 0 }' lines in Cargo.toml" >&2
    exit 1
fi
cargo metadata --format-version 1 --locked > "$work/metadata.json"
mapfile -t specs < <(python3 - "$work/metadata.json" "${names[@]}" <<'EOF'
import json, sys
meta = json.load(open(sys.argv[1]))
resolved = {node["id"] for node in meta["resolve"]["nodes"]}
wanted = set(sys.argv[2:])
for package in meta["packages"]:
    kinds = {kind for target in package["targets"] for kind in target["kind"]}
    macro_or_c = "proc-macro" in kinds or package["name"].endswith("-sys")
    if package["id"] in resolved and package["name"] in wanted and macro_or_c:
        print(f'{package["name"]}@{package["version"]}')
EOF
)
baseline_config=()
for name in "${names[@]}"; do
    baseline_config+=(--config "profile.dev.package.$name.opt-level=2")
done
echo "${#names[@]} crates in the table; building ${#specs[@]} proc macros and C libraries; $(nproc) cores"

package_args=()
for spec in "${specs[@]}"; do package_args+=(-p "$spec"); done
for round in $(seq "$rounds"); do
    for which in baseline table; do
        extra=()
        if [ "$which" = baseline ]; then extra=("${baseline_config[@]}"); fi
        start="$(date +%s%N)"
        CARGO_INCREMENTAL=0 cargo build --locked --quiet "${jobs[@]}" "${extra[@]}" \
            --target-dir "$work/$which-$round" "${package_args[@]}"
        end="$(date +%s%N)"
        awk -v r="$round" -v w="$which" -v ns="$((end - start))" 'BEGIN { printf "round %d %-8s %7.1f s\n", r, w, ns / 1e9 }'
        rm -rf "$work/$which-$round"
    done
done
