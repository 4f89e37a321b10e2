"""`python -m umr_ray.local [--workers 2] --report REPORT COMMAND INPUT... --out OUT [-- FLAGS]`.

The Ray path on one machine, for tests and benchmarks: a local Ray cluster (`ray.cluster_utils.
Cluster`: a head without CPUs and WORKERS worker nodes of one CPU each, no dashboard) runs
`umr COMMAND` over the dataset as one task per shard (default: four shards per worker, so
that the shards' uneven sizes even out), then
shuts down. Writes the run's report as JSON to REPORT (Ray prints its own messages on stdout):
the cluster's start-up time, the run's time, every shard's result and the merged manifest's
counts.

`--fault-kill-once MARKER` is the fault-injection hook: the first task anywhere in the cluster
to see one of its inputs finish kills its own worker process, once (MARKER, created
exclusively, records which and after what). Ray retries the task on a worker; the retry skips
what the killed attempt finished and verified."""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict

import ray
from ray.cluster_utils import Cluster

from umr_ray.driver import COMMANDS, run, split_umr_flags

OBJECT_STORE_BYTES = 80 * 1024 * 1024


def main(argv: list[str] | None = None) -> int:
    argv, extra = split_umr_flags(list(sys.argv[1:] if argv is None else argv))
    parser = argparse.ArgumentParser(prog="python -m umr_ray.local", description=__doc__)
    parser.add_argument("command", choices=COMMANDS)
    parser.add_argument("inputs", nargs="+")
    parser.add_argument("--out", required=True)
    parser.add_argument("--umr", required=True, help="the umr binary")
    parser.add_argument("--report", required=True, help="where the JSON report goes")
    parser.add_argument("--workers", type=int, default=2, help="worker nodes of one CPU")
    parser.add_argument("--shards", type=int, default=None, help="tasks (default: 4 x --workers)")
    parser.add_argument("--fault-kill-once", metavar="MARKER", default=None)
    args = parser.parse_args(argv)
    started = time.monotonic()
    cluster = Cluster(
        initialize_head=True,
        head_node_args={
            "num_cpus": 0,
            "include_dashboard": False,
            "object_store_memory": OBJECT_STORE_BYTES,
        },
    )
    try:
        for _ in range(args.workers):
            cluster.add_node(num_cpus=1, object_store_memory=OBJECT_STORE_BYTES)
        ray.init(address=cluster.address, include_dashboard=False, log_to_driver=False)
        cluster.wait_for_nodes()
        up_s = time.monotonic() - started
        running = time.monotonic()
        report = run(
            args.command,
            args.inputs,
            args.out,
            args.shards or 4 * args.workers,
            args.umr,
            extra,
            cpus_per_task=1,
            max_retries=3,
            fault_marker=args.fault_kill_once,
        )
        run_s = time.monotonic() - running
    finally:
        ray.shutdown()
        cluster.shutdown()
    with open(args.report, "w") as f:
        json.dump(
            {
                "ok": report.ok,
                "cluster_up_s": up_s,
                "run_s": run_s,
                "seconds": time.monotonic() - started,
                "manifest": report.manifest,
                "merge": report.merge,
                "shards": [asdict(s) for s in report.shards],
            },
            f,
        )
    return 0 if report.ok else 1


if __name__ == "__main__":
    sys.exit(main())
