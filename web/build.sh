#!/usr/bin/env bash
# Build the browser version of UMR Studio as a static site in OUT_DIR (default: dist/):
#   index.html, umr_web.js (wasm-bindgen's glue), umr_web_bg.wasm, umr_worker.js (the
#   segmentation Web Worker, which loads the same module) and the bundled sample.
# Serve it with any static file server, e.g. `python3 -m http.server -d dist`.
# Usage: web/build.sh [--test-hooks] [OUT_DIR]
#   --test-hooks  adds the hooks only the browser test uses (WebHandle.debug_panic,
#                 debug_worker_script); the published site is built without them.
# Installs what it needs when missing: the wasm32 target and wasm-bindgen-cli at the exact
# version of wasm-bindgen in Cargo.lock. Runs wasm-opt (Debian's binaryen) when present.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
features=()
if [ "${1:-}" = "--test-hooks" ]; then
    features=(--features test-hooks)
    shift
fi
out="${1:-$root/dist}"
mkdir -p "$out"
out="$(cd "$out" && pwd)"
cd "$root"

if command -v rustup >/dev/null 2>&1; then
    rustup target add wasm32-unknown-unknown >/dev/null
fi

version="$(awk '/^name = "wasm-bindgen"$/ { getline; gsub(/version = |"/, ""); print; exit }' Cargo.lock)"
if [ -z "$version" ]; then
    echo "web/build.sh: no wasm-bindgen in Cargo.lock" >&2
    exit 1
fi
if [ "$(wasm-bindgen --version 2>/dev/null || true)" != "wasm-bindgen $version" ]; then
    echo "installing wasm-bindgen-cli $version (a few minutes)"
    # Not --locked: the registry here lacks one of the CLI's locked dependencies.
    cargo install wasm-bindgen-cli --version "$version"
fi

cargo build -p umr_web --target wasm32-unknown-unknown --profile web --locked "${features[@]}"
wasm="$root/target/wasm32-unknown-unknown/web/umr_web.wasm"

stage="$(mktemp -d "$out/.build.XXXXXX")"
trap 'rm -rf "$stage"' EXIT
mkdir "$stage/opt"

# wasm-opt runs on rustc's module, before wasm-bindgen: binaryen 108 (Debian 12) writes the
# export of a second table (wasm-bindgen's externref table) as table 0, which breaks the page
# ("WebAssembly.Table.set(): Argument 1 is invalid"); rustc's module has only one table.
input="$wasm"
if command -v wasm-opt >/dev/null 2>&1; then
    # binaryen 108 needs the features rustc's wasm32 output uses spelled out.
    if wasm-opt -O2 --enable-bulk-memory --enable-nontrapping-float-to-int --enable-sign-ext \
        --enable-reference-types --enable-multivalue --enable-mutable-globals \
        "$wasm" -o "$stage/opt/umr_web.wasm"; then
        input="$stage/opt/umr_web.wasm"
    else
        echo "web/build.sh: wasm-opt refused the module; keeping the unoptimized one" >&2
    fi
else
    echo "web/build.sh: no wasm-opt (apt-get install binaryen); keeping the unoptimized module"
fi
wasm-bindgen --target web --no-typescript --out-dir "$stage" "$input"

cp index.html "$stage/index.html"
cp web/umr_worker.js "$stage/umr_worker.js"
cp assets/sample_lift.npz "$stage/sample_lift.npz"
# The bundled policy checkpoint, fetched by the page when its Policy panel is first opened.
mkdir -p "$stage/policy" "$out/policy"
cp assets/policy/config.json assets/policy/model.safetensors "$stage/policy/"
for file in index.html umr_web.js umr_worker.js umr_web_bg.wasm sample_lift.npz \
    policy/config.json policy/model.safetensors; do
    mv -f "$stage/$file" "$out/$file"
done
printf 'built %s: umr_web_bg.wasm %s bytes (%s)\n' "$out" "$(wc -c < "$out/umr_web_bg.wasm")" \
    "$([ "$input" = "$wasm" ] && echo "not optimized" || echo "wasm-opt -O2")"
