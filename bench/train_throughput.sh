#!/usr/bin/env bash
# Training throughput of two `umr` binaries side by side in one run: each trains the same
# episodes for STEPS steps at batch 8 on one thread, alternately, ROUNDS times, and the samples
# per second of the training loop (loading excluded) and the loading time are printed per run.
# Also one chunk of the bundled checkpoint on the bundled sample with each (`umr infer
# --repeat 15`, the median), and whether the two predicted the same Ego chunk.
# Usage (from the workspace root):
#   bench/train_throughput.sh BASELINE_UMR NEW_UMR [EPISODE.npz ...]
# Environment: STEPS (200), ROUNDS (2), TRAIN_FLAGS (extra `umr train` flags).
# Without episodes it trains on the bundled sample (assets/sample_lift.npz).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "$#" -lt 2 ]; then
    echo "usage: $0 BASELINE_UMR NEW_UMR [EPISODE.npz ...]" >&2
    exit 2
fi
baseline="$1"
new="$2"
shift 2
files=("$@")
[ "${#files[@]}" -gt 0 ] || files=(assets/sample_lift.npz)
steps="${STEPS:-200}"
rounds="${ROUNDS:-2}"
read -r -a train_flags <<< "${TRAIN_FLAGS:-}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

for round in $(seq "$rounds"); do
    for which in baseline new; do
        bin="$baseline"
        [ "$which" = new ] && bin="$new"
        RAYON_NUM_THREADS=1 "$bin" train "${files[@]}" --out "$work/$which" --steps "$steps" \
            --batch 8 --seed 0 "${train_flags[@]}" --force \
            2>/dev/null > "$work/$which.json"
        python3 -c '
import json, sys
d = json.load(open(sys.argv[1]))
rate, steps_s, loading_s = d["samples_per_s"], d["training_s"], d["loading_s"]
print(f"training, {sys.argv[2]} (round {sys.argv[3]}): {rate:.2f} samples/s, "
      f"{steps_s:.1f} s for the steps, {loading_s:.1f} s loading")
' "$work/$which.json" "$which" "$round"
    done
done

for round in $(seq "$rounds"); do
    for which in baseline new; do
        bin="$baseline"
        [ "$which" = new ] && bin="$new"
        RAYON_NUM_THREADS=1 "$bin" infer assets/policy assets/sample_lift.npz --frame 60 \
            --repeat 15 --json > "$work/infer_$which.json"
        python3 -c '
import json, sys
d = json.load(open(sys.argv[1]))
latency_ms, euler_ms = d["latency_ms"], d["stages_ms"]["euler_steps"]
print(f"inference, {sys.argv[2]} (round {sys.argv[3]}): {latency_ms:.1f} ms per chunk "
      f"(median of 15), Euler steps {euler_ms:.1f} ms")
' "$work/infer_$which.json" "$which" "$round"
    done
    python3 -c '
import json, sys
a, b = (json.load(open(p))["ego_actions"] for p in sys.argv[1:3])
print("the same Ego chunk: " + ("yes, bit for bit" if a == b else "no"))
' "$work/infer_baseline.json" "$work/infer_new.json"
done
