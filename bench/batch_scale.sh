#!/usr/bin/env bash
# Dataset runs, side by side in one run: episodes per second of `umr segment` and `umr augment`
# over a directory of N episodes (default 50) with 1 and 2 workers, and the Ray path (a local
# cluster of two one-CPU worker nodes, eight shards as tasks, integrations/ray) against the plain
# batch command with 2 workers. The dataset is made first: N DES variants of the bundled sample
# (222 frames x 4096 points, with labels) in five folders. Every configuration starts from an
# empty output directory.
# Usage: bench/batch_scale.sh [N]
set -euo pipefail
cd "$(dirname "$0")/.."
n="${1:-50}"
work="$PWD/target/bench/batch"
rm -rf "$work"
mkdir -p "$work/data"
cargo build --release --quiet --bin umr
umr="$PWD/target/release/umr"
ray_python="$(integrations/ray/setup.sh)"
echo "machine: $(nproc) cores; umr $("$umr" --version); ray $("$ray_python" -c 'import ray; print(ray.__version__)')"

"$umr" augment assets/sample_lift.npz --count "$n" --seed 100 --out "$work/made" >/dev/null
i=0
for file in "$work"/made/*.npz; do
    mkdir -p "$work/data/g$((i % 5))"
    mv "$file" "$work/data/g$((i % 5))/"
    i=$((i + 1))
done
echo "dataset: $i episodes in $work/data ($(du -sh "$work/data" | cut -f1))"

now() { date +%s.%N; }
report() { # label seconds
    awk -v l="$1" -v s="$2" -v n="$n" 'BEGIN { printf "%-44s %7.2f s  %6.2f episodes/s\n", l, s, n / s }'
}
plain() { # label out-dir umr-args...
    local label="$1" out="$2"
    shift 2
    local start end
    start=$(now)
    "$umr" "$@" >"$out.log" 2>&1 || { cat "$out.log"; exit 1; }
    end=$(now)
    report "$label" "$(echo "$end - $start" | bc)"
}
ray_run() { # label out-dir command umr-flags...
    local label="$1" out="$2" command="$3"
    shift 3
    local start end
    start=$(now)
    "$ray_python" -m umr_ray.local "$command" "$work/data" --out "$out" --umr "$umr" \
        --workers 2 --report "$out.json" -- "$@" >"$out.log" 2>&1 || { cat "$out.log"; exit 1; }
    end=$(now)
    report "$label, whole (cluster up and down)" "$(echo "$end - $start" | bc)"
    local run_s up_s
    run_s=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['run_s'])" "$out.json")
    up_s=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['cluster_up_s'])" "$out.json")
    report "$label, tasks and merge" "$run_s"
    printf '%-44s %7.2f s\n' "$label, cluster start-up" "$up_s"
}

echo "== segment"
plain "segment, 1 worker (--jobs 1 --threads 1)" "$work/seg1" \
    segment "$work/data" --out "$work/seg1" --jobs 1 --threads 1
plain "segment, 1 job on 2 threads" "$work/seg12" \
    segment "$work/data" --out "$work/seg12" --jobs 1 --threads 2
plain "segment, 2 workers (--jobs 2 --threads 2)" "$work/seg2" \
    segment "$work/data" --out "$work/seg2" --jobs 2 --threads 2
ray_run "segment, Ray, 2 workers" "$work/segray" segment

echo "== augment (2 variants per source)"
plain "augment, 1 worker (--jobs 1 --threads 1)" "$work/aug1" \
    augment "$work/data" --out "$work/aug1" --count 2 --jobs 1 --threads 1
plain "augment, 2 workers (--jobs 2 --threads 2)" "$work/aug2" \
    augment "$work/data" --out "$work/aug2" --count 2 --jobs 2 --threads 2
ray_run "augment, Ray, 2 workers" "$work/augray" augment --count 2

# The plain and the Ray runs wrote the same outputs (the teacher is deterministic).
python3 - "$work/seg2/manifest.jsonl" "$work/segray/manifest.jsonl" <<'PY'
import json, sys
plain, ray = ({(l["relative"], l["output_sha256"]) for l in map(json.loads, open(p))} for p in sys.argv[1:])
print(f"segment: {len(plain)} outputs; the plain and the Ray runs wrote "
      + ("identical outputs" if plain == ray else "DIFFERENT outputs"))
PY
