#!/usr/bin/env bash
# Every test and check of UMR Studio, exactly as CI runs it (.ci/run calls this).
# Installs its own prerequisites on a fresh Debian machine with rustup.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s (at %d s)\n' "$*" "$SECONDS"; }

# A clean build gains nothing from incremental compilation, whose caches would double the
# disk the debug build needs (CI's disk is small).
export CARGO_INCREMENTAL="${CARGO_INCREMENTAL:-0}"

step "prerequisites"
if command -v rustup >/dev/null 2>&1; then
    rustup component add rustfmt clippy >/dev/null
    rustup target add wasm32-unknown-unknown >/dev/null
fi

# Debian packages: a software Vulkan adapter (Mesa lavapipe) for the headless renderer on
# machines without a GPU; Chromium and ChromeDriver for the browser test; binaryen's wasm-opt.
packages=()
if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
    packages+=(mesa-vulkan-drivers libvulkan1)
fi
if ! command -v chromium >/dev/null 2>&1; then packages+=(chromium); fi
if ! command -v chromedriver >/dev/null 2>&1; then packages+=(chromium-driver); fi
if ! command -v wasm-opt >/dev/null 2>&1; then packages+=(binaryen); fi
if [ "${#packages[@]}" -gt 0 ] && command -v apt-get >/dev/null 2>&1; then
    sudo=""
    if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
    echo "installing ${packages[*]}"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${packages[@]}" >/dev/null
fi

# The one Python environment of the tests and benchmarks (.venv, scripts/requirements.txt).
UMR_PYTHON="$(scripts/python-env.sh)"
export UMR_PYTHON
echo "python: $UMR_PYTHON ($("$UMR_PYTHON" --version))"

# The robosuite integration's own venv (integrations/robosuite/setup.sh: OSMesa, pinned robosuite).
UMR_ROBOSUITE_PYTHON="$(integrations/robosuite/setup.sh)"
export UMR_ROBOSUITE_PYTHON
echo "robosuite python: $UMR_ROBOSUITE_PYTHON"

# The Ray integration's venv (integrations/ray/setup.sh: the pinned ray package).
UMR_RAY_PYTHON="$(integrations/ray/setup.sh)"
export UMR_RAY_PYTHON
echo "ray python: $UMR_RAY_PYTHON"

step "cargo fmt --check"
cargo fmt --all -- --check

step "clippy (native, all targets, -D warnings)"
cargo clippy --workspace --all-targets --locked -- -D warnings

step "clippy (wasm32: umr_core, umr_app, umr_web)"
cargo clippy -p umr_core -p umr_app -p umr_web --lib --target wasm32-unknown-unknown --locked -- -D warnings

step "wasm32 check of umr_core"
cargo check -p umr_core --target wasm32-unknown-unknown --locked

step "tests (unit, integration, doc)"
cargo test --workspace --locked

step "browser build with the test hooks (web/build.sh: wasm-bindgen-cli at the Cargo.lock version, wasm-opt)"
site="$PWD/target/site"
web/build.sh --test-hooks "$site"

step "tests that need the site or the venvs (headless Chromium, numpy, robosuite)"
# --workspace keeps the feature set of the test step above, so nothing is rebuilt.
UMR_WEB_DIST="$site" cargo test --workspace --locked -- --ignored --nocapture

step "all checks passed"
