"""`python -m umr_ray [options] COMMAND INPUT... --out OUT [-- UMR_FLAGS...]`.

Runs `umr COMMAND INPUT...` over a dataset as one Ray task per shard, retrying tasks whose
worker was lost, then merges the shards' manifests into OUT/manifest.jsonl and prints a summary
(JSON with --json). Exits 1 when any input or shard failed."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from dataclasses import asdict

import ray

from umr_ray.driver import COMMANDS, run, split_umr_flags


def main(argv: list[str] | None = None) -> int:
    argv, extra = split_umr_flags(list(sys.argv[1:] if argv is None else argv))
    parser = argparse.ArgumentParser(prog="python -m umr_ray", description=__doc__)
    parser.add_argument("command", choices=COMMANDS)
    parser.add_argument("inputs", nargs="+", help="directories or quoted globs of the dataset")
    parser.add_argument("--out", required=True, help="output directory (shared by all workers)")
    parser.add_argument("--shards", type=int, default=None, help="tasks (default: 4 per task slot, the cluster's CPUs / --cpus-per-task, so that uneven shards even out)")
    parser.add_argument("--address", default=None, help="Ray cluster (default: start a local one; 'auto': the running one)")
    parser.add_argument("--umr", default=shutil.which("umr"), help="the umr binary, at the same path on every worker")
    parser.add_argument("--cpus-per-task", type=int, default=1, help="CPUs of each task (umr's --threads)")
    parser.add_argument("--retries", type=int, default=3, help="retries of a task whose worker was lost")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--fault-kill-once", metavar="MARKER", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not args.umr:
        parser.error("no umr on the PATH: give --umr")
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False)
    slots = max(1, int(ray.cluster_resources().get("CPU", 1)) // args.cpus_per_task)
    shards = args.shards or 4 * slots
    report = run(
        args.command,
        args.inputs,
        args.out,
        shards,
        args.umr,
        extra,
        cpus_per_task=args.cpus_per_task,
        max_retries=args.retries,
        fault_marker=args.fault_kill_once,
    )
    ray.shutdown()
    if args.json:
        print(json.dumps({"ok": report.ok, "manifest": report.manifest, "merge": report.merge,
                          "shards": [asdict(s) for s in report.shards]}, indent=2))
    else:
        for s in report.shards:
            state = "ok" if s.returncode == 0 else f"failed ({s.error or f'exit {s.returncode}'})"
            print(f"shard {s.shard}: {state}")
            if s.stdout.strip():
                print("  " + s.stdout.strip().replace("\n", "\n  "))
        m = report.merge
        print(f"{m['inputs']} input(s): {m['ok']} ok, {len(m['failed'])} failed; manifest {report.manifest}")
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
