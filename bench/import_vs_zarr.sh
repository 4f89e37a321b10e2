#!/usr/bin/env bash
# DP3 zarr import, side by side in one run: umr_core reading every episode of a replay buffer
# into validated episodes (criterion) and zarr 2 reading the same arrays into numpy and
# splitting them into episodes. The buffer is DP3-sized: 10 episodes of 200 frames of 1024
# xyzrgb points, in DP3's own codec (Blosc zstd, byte shuffle) as a directory and as a zip.
# Usage: bench/import_vs_zarr.sh
set -euo pipefail
cd "$(dirname "$0")/.."
python="$(scripts/python-env.sh)"
out="$(pwd)/target/bench/dp3"
rm -rf "$out"
"$python" tests/python/dp3_fixture.py "$out" --points 1024 \
    --lengths 200,200,200,200,200,200,200,200,200,200 >/dev/null
stores="$out/zstd_shuffle.zarr:$out/zipstore.zarr.zip"
echo "== umr_core (criterion, median in the middle of each bracket) =="
UMR_BENCH_DP3="$stores" cargo bench -p umr_core --bench import_read -- --noplot --discard-baseline 2>&1 \
    | awk '/^import_read\//{name=$1} /^ +time:/ && name {print name, $0; name=""}'
echo "== zarr =="
"$python" bench/zarr_load.py 10 "$out/zstd_shuffle.zarr" "$out/zipstore.zarr.zip"
