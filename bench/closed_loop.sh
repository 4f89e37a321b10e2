#!/usr/bin/env bash
# Closed loop in robosuite: `umr drive` runs a policy through `umr robot --no-sim --use-sim-time`
# on the robosuite robot (cameras on) for N seeded episodes and prints its JSON report (success
# per episode, observation-to-command latency p50/p99).
# Usage: bench/closed_loop.sh [MODEL] [EPISODES] [TASK] [extra umr drive flags...]
# Environment: UMR_BIN (default target/release/umr, built if missing), PORT (default 9397).
set -euo pipefail
cd "$(dirname "$0")/.."
model="${1:-assets/policy}"
episodes="${2:-10}"
task="${3:-lift}"
shift $(( $# < 3 ? $# : 3 ))
bin="${UMR_BIN:-target/release/umr}"
port="${PORT:-9397}"
if [ ! -x "$bin" ]; then cargo build --release --bin umr >&2; fi
python="$(integrations/robosuite/setup.sh)"
"$bin" robot --no-sim --use-sim-time --listen "127.0.0.1:$port" 2>/dev/null &
server=$!
"$python" -m umr_robosuite robot --url "ws://127.0.0.1:$port" --task "$task" --cameras >/dev/null 2>&1 &
robot=$!
trap 'kill $robot $server 2>/dev/null || true' EXIT
started=$(date +%s)
"$bin" drive "$model" --robot "ws://127.0.0.1:$port" --episodes "$episodes" --auto-confirm \
    --timeout-s 120 --json "$@"
echo "wall time: $(( $(date +%s) - started )) s" >&2
