"""UMR Studio's dataset commands on a Ray cluster.

`umr segment|augment|convert DATA --out OUT --shard I/N` does the work of shard I; this package
submits one Ray task per shard, each running the `umr` binary on a worker, lets Ray retry a task
whose worker was lost, and merges the shards' manifests with `umr manifest merge`. A task that
runs twice does no harm: `umr` writes atomically and skips what its manifest says is done and
verified, so the outcome is one valid output and one manifest line per input.
"""

from umr_ray.driver import RunReport, ShardResult, run

__all__ = ["RunReport", "ShardResult", "run"]
