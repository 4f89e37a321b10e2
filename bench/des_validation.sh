#!/usr/bin/env bash
# DES variants checked open loop in robosuite (issue 16): record DEMOS scripted demonstrations
# of TASK (seeds 100, 101, ...), then for each `umr augment --validate` draws VARIANTS DES
# variants (seeds 0 ..), moves the cube(s) in the simulator as DES moved them, replays the edited
# end-effector trajectory through `umr robot --no-sim --use-sim-time` and keeps the variants that
# succeed. Prints each run's report and the total fraction that succeeded.
# Usage: bench/des_validation.sh [TASK] [DEMOS] [VARIANTS] [extra umr augment flags...]
# Environment: UMR_BIN (default target/release/umr, built if missing), PORT (default 9398),
# OUT (default target/bench/des_validation/TASK).
set -euo pipefail
cd "$(dirname "$0")/.."
task="${1:-lift}"
demos="${2:-3}"
variants="${3:-20}"
shift $(( $# < 3 ? $# : 3 ))
bin="${UMR_BIN:-target/release/umr}"
port="${PORT:-9398}"
out="${OUT:-target/bench/des_validation/$task}"
if [ ! -x "$bin" ]; then cargo build --release --bin umr >&2; fi
python="$(integrations/robosuite/setup.sh)"
started=$(date +%s)
mkdir -p "$out/demos"
"$python" -m umr_robosuite record --task "$task" --seed 100 --episodes "$demos" \
    --out "$out/demos" --overwrite >&2
"$bin" robot --no-sim --use-sim-time --listen "127.0.0.1:$port" 2>/dev/null &
server=$!
"$python" -m umr_robosuite robot --url "ws://127.0.0.1:$port" --task "$task" \
    --max-steps 100000 >/dev/null 2>&1 &
robot=$!
trap 'kill $robot $server 2>/dev/null || true' EXIT
sleep 10
kept=0
tried=0
for demo in "$out"/demos/"$task"_s*.npz; do
    case "$demo" in *.truth.npz) continue ;; esac
    name="$(basename "$demo" .npz)"
    report="$("$bin" augment "$demo" --count "$variants" --seed 0 --out "$out/variants/$name" \
        --force --validate "ws://127.0.0.1:$port" --timeout-s 60 "$@")"
    echo "$report"
    line="$(grep '^validation:' <<<"$report")"
    k="$(sed -E 's/^validation: ([0-9]+) of ([0-9]+).*/\1/' <<<"$line")"
    n="$(sed -E 's/^validation: ([0-9]+) of ([0-9]+).*/\2/' <<<"$line")"
    kept=$(( kept + k ))
    tried=$(( tried + n ))
done
echo "$task: $kept of $tried DES variants succeeded open loop in robosuite"
echo "wall time: $(( $(date +%s) - started )) s"
