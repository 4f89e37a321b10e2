#!/usr/bin/env bash
# Dataset import, side by side in one run: umr_core reading every episode of a dataset into
# validated episodes (criterion) and the Python library reading the same arrays.
# - DP3 zarr against zarr 2: 10 episodes of 200 frames of 1024 xyzrgb points in DP3's own codec
#   (Blosc zstd, byte shuffle), as a directory; the same in zarr.ZipStore with 5-row chunks.
# - robomimic HDF5 against h5py: 50 demos of 60 frames laid out as robomimic's Lift data
#   (gzip obs with 84x84 images, which neither reads).
# - LeRobot v3 against pyarrow: 200 episodes of 300 frames, 50 to a data file (snappy).
# Usage: bench/import_vs_python.sh
set -euo pipefail
cd "$(dirname "$0")/.."
python="$(scripts/python-env.sh)"
out="$(pwd)/target/bench/import"
rm -rf "$out"
mkdir -p "$out"
"$python" tests/python/dp3_fixture.py "$out/dp3" --points 1024 \
    --lengths 200,200,200,200,200,200,200,200,200,200 >/dev/null
"$python" bench/robomimic_h5py.py write "$out/lift_ph.hdf5"
"$python" tests/python/lerobot_fixture.py "$out/lerobot" --episodes 200 --frames 300
echo "== umr_core (criterion, median in the middle of each bracket) =="
UMR_BENCH_DP3="$out/dp3/zstd_shuffle.zarr:$out/dp3/zipstore.zarr.zip" \
    UMR_BENCH_HDF5="$out/lift_ph.hdf5" UMR_BENCH_LEROBOT="$out/lerobot/dataset" \
    cargo bench -p umr_core --bench import_read -- --noplot --discard-baseline 2>&1 \
    | awk '/^import_read\// && /time:/ {print; next} /^import_read\//{name=$1} /^ +time:/ && name {print name, $0; name=""} /^error|panicked|^import_read:/'
echo "== Python =="
"$python" bench/zarr_load.py 10 "$out/dp3/zstd_shuffle.zarr" "$out/dp3/zipstore.zarr.zip"
"$python" bench/robomimic_h5py.py load 10 "$out/lift_ph.hdf5"
"$python" bench/lerobot_pyarrow.py 10 "$out/lerobot/dataset"
