#!/usr/bin/env bash
# Success rates in robosuite (issue 16, the paper's Fig. 5a): for TASK, record the scripted
# demonstrations (seeds 200, 201, ...; the recorder's placement range), then for each count n
# in $DEMOS train a policy on the first n alone and on the same n with $DES DES variants per
# source (made in memory by `umr train --des`), and drive each through `umr robot --no-sim
# --use-sim-time` on $EPISODES seeded episodes (seeds 5000 ..) with the objects placed in a
# square of half-width $HALF_RANGE_M (wider than the demonstrations cover). Writes one table,
# with the date and the wall time, to $OUT/table.md and prints it: per policy the successes,
# the episodes in which the object was ever grasped, the median closest approach of the grip
# site to the object in the episodes that never grasped it, and those that closed the gripper
# without a grasp with how far beside the object (the simulator's `progress`); then
# the same per band of the object's start offset, and, for Stack-on-target, how near the
# target's centre the object was carried and whether it was let go where the target is
# (bench/success_by_placement.py).
#
# Usage: bench/success_rates.sh [TASK] [extra umr drive flags...]
# Environment (defaults: the full evaluation, hours on two cores):
#   DEMOS="3 10"  DES=10  STEPS=6000  BATCH=8  EPISODES=50  HALF_RANGE_M=0.1  MAX_CHUNKS=12
#   TRAIN_FLAGS (extra `umr train` flags, e.g. "--target-from-start"; recorded in the table),
#   RECORD_FLAGS (extra recorder flags, e.g. "--finish hold" for Lift demonstrations that end
#   holding the cube up; recorded in the table; demonstrations already in OUT/demos are kept),
#   UMR_BIN (target/release/umr, built if missing), PORT (9399),
#   OUT (target/bench/success_rates/TASK), RETRAIN=0 (keep models already trained in OUT).
# The policies are trained first, with no simulator running, then driven one after another.
set -euo pipefail
cd "$(dirname "$0")/.."
task="${1:-lift}"
shift $(( $# < 1 ? $# : 1 ))
demos_list="${DEMOS:-3 10}"
des="${DES:-10}"
steps="${STEPS:-6000}"
batch="${BATCH:-8}"
episodes="${EPISODES:-50}"
half_range_m="${HALF_RANGE_M:-0.1}"
max_chunks="${MAX_CHUNKS:-12}"
read -r -a train_flags <<< "${TRAIN_FLAGS:-}"
read -r -a record_flags <<< "${RECORD_FLAGS:-}"
bin="${UMR_BIN:-target/release/umr}"
port="${PORT:-9399}"
out="${OUT:-target/bench/success_rates/$task}"
if [ ! -x "$bin" ]; then cargo build --release --bin umr >&2; fi
python="$(integrations/robosuite/setup.sh)"
started=$(date +%s)
most=0
for n in $demos_list; do [ "$n" -gt "$most" ] && most=$n; done
mkdir -p "$out/demos"
# The recorder writes only the demonstrations that succeed: record until there are enough.
seed=200
while [ "$(find "$out/demos" -name "${task}_s*.npz" ! -name '*.truth.npz' | wc -l)" -lt "$most" ]; do
    [ -e "$out/demos/${task}_s$seed.npz" ] || "$python" -m umr_robosuite record --task "$task" \
        --seed "$seed" --episodes 1 --out "$out/demos" "${record_flags[@]}" >&2 || true
    seed=$(( seed + 1 ))
    [ "$seed" -lt 400 ] || { echo "cannot record $most demonstrations" >&2; exit 1; }
done
mapfile -t files < <(find "$out/demos" -name "${task}_s*.npz" ! -name '*.truth.npz' | sort -V)

# Train every policy first, with no simulator running beside it.
declare -A train_s
for n in $demos_list; do
    for d in 0 "$des"; do
        model="$out/models/n${n}_des${d}"
        if [ -e "$model/model.safetensors" ] && [ "${RETRAIN:-1}" = 0 ]; then continue; fi
        train_started=$(date +%s)
        "$bin" train "${files[@]:0:$n}" --out "$model" --steps "$steps" --batch "$batch" \
            --des "$d" --seed 0 "${train_flags[@]}" --force >&2
        train_s[$n,$d]=$(( $(date +%s) - train_started ))
    done
done

"$bin" robot --no-sim --use-sim-time --listen "127.0.0.1:$port" 2>/dev/null &
server=$!
"$python" -m umr_robosuite robot --url "ws://127.0.0.1:$port" --task "$task" --cameras \
    --half-range-m "$half_range_m" --max-steps 100000 >/dev/null 2>&1 &
robot=$!
trap 'kill $robot $server 2>/dev/null || true' EXIT
sleep 10

table="$out/table.md"
rows=""
reports=()
for n in $demos_list; do
    for d in 0 "$des"; do
        model="$out/models/n${n}_des${d}"
        report="$("$bin" drive "$model" --robot "ws://127.0.0.1:$port" --episodes "$episodes" \
            --seed 5000 --max-chunks "$max_chunks" --auto-confirm --timeout-s 120 --json "$@")"
        echo "$report" > "$model/drive.json"
        reports+=("$model/drive.json")
        row="$(python3 -c '
import json, sys
sys.path.insert(0, "bench")
from success_by_placement import summary
r = json.loads(sys.argv[1])
n, d, train_s = sys.argv[2:5]
eps = r["episodes"]
ok = r["succeeded"]
p50, p99 = r["latency_ms"]["p50"], r["latency_ms"]["p99"]
refused = sum(1 for e in eps if e.get("refused") or e.get("stopped"))
s = summary(eps)
held, reported = s["grasped"], s["reported"]
grasped = f"{held}/{reported}" if reported else "-"
closest = s["closest_cm"]
beside = s["closed_beside"]
fmt = lambda v: "-" if v is None else f"{v:.1f}"
print(f"| {n} | {d} | {ok}/{len(eps)} | {100 * ok / max(len(eps), 1):.0f} % | {grasped} | "
      f"{closest} | {beside} | {refused} | {fmt(p50)} / {fmt(p99)} | {train_s} |")
' "$report" "$n" "$d" "${train_s[$n,$d]:--}")"
        echo "$row" >&2
        rows+="$row"$'\n'
    done
done
wall_s=$(( $(date +%s) - started ))
{
    echo "$task, objects within ±$half_range_m m; $episodes episodes (seeds 5000 ..), up to" \
        "$max_chunks chunks each; trained $steps steps × batch $batch, seed 0," \
        "record flags: ${RECORD_FLAGS:-none}; train flags: ${TRAIN_FLAGS:-none};" \
        "drive flags: ${*:-none}. $(date -u +%Y-%m-%d), wall time $wall_s s."
    echo
    echo "| demos | DES per demo | succeeded | rate | grasped | closest approach when never grasped, median (cm) | closed without a grasp: episodes, median offset at closing | episodes ended by a refusal or a link stop | latency p50 / p99 (ms) | training (s) |"
    echo "|---|---|---|---|---|---|---|---|---|---|"
    printf '%s' "$rows"
    echo
    echo "By the object's start offset from the table's centre (bench/success_by_placement.py):"
    echo
    python3 bench/success_by_placement.py "${reports[@]}"
} > "$table"
cat "$table"
