"""Submit a umr dataset command as one Ray task per shard, and merge the shards' manifests."""

from __future__ import annotations

import ctypes
import json
import os
import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import ray

# Linux's prctl(PR_SET_PDEATHSIG): the umr process is killed when its Ray worker dies, so that a
# lost worker never leaves a umr running beside the task's retry.
PR_SET_PDEATHSIG = 1
COMMANDS = ("segment", "augment", "convert")


def _die_with_parent() -> None:
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:
        pass


def split_umr_flags(argv: list[str]) -> tuple[list[str], list[str]]:
    """A command line's own arguments, and those after `--` that go to umr."""
    if "--" not in argv:
        return argv, []
    at = argv.index("--")
    return argv[:at], argv[at + 1 :]


def umr_argv(
    umr: str,
    command: str,
    inputs: list[str],
    out: str,
    shard: int,
    shards: int,
    threads: int,
    extra: list[str],
) -> list[str]:
    """The command line of one shard's task."""
    if command not in COMMANDS:
        raise ValueError(f"{command!r}: the dataset commands are {', '.join(COMMANDS)}")
    argv = [umr, command, *inputs]
    if command == "convert":
        if len(inputs) != 1:
            raise ValueError("convert takes one input (a directory or a quoted glob)")
        argv.append(out)
    else:
        argv += ["--out", out]
    return argv + [
        "--shard",
        f"{shard}/{shards}",
        "--threads",
        str(threads),
        "--jobs",
        "1",
        *extra,
    ]


def kill_once(marker: str | None, label: str, line: str) -> None:
    """The fault-injection hook (tests only): the first task anywhere in the cluster to see an
    input finish kills its own worker, once (`marker` is created exclusively)."""
    if marker is None or "] ok " not in line:
        return
    try:
        fd = os.open(marker, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
    except FileExistsError:
        return
    with os.fdopen(fd, "w") as f:
        json.dump({"shard": label, "pid": os.getpid(), "after": line.strip()}, f)
    os.kill(os.getpid(), signal.SIGKILL)


def run_umr(argv: list[str], label: str, fault_marker: str | None) -> dict:
    """Run one shard's umr process; its log lines go to the worker's log as they come."""
    process = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_die_with_parent,
    )
    assert process.stderr is not None and process.stdout is not None
    log = []
    for line in process.stderr:
        print(f"[shard {label}] {line.rstrip()}", flush=True)
        log.append(line.rstrip())
        kill_once(fault_marker, label, line)
    stdout = process.stdout.read()
    return {
        "shard": label,
        "returncode": process.wait(),
        "stdout": stdout,
        "log": log,
        "pid": os.getpid(),
        "node": ray.get_runtime_context().get_node_id(),
    }


@ray.remote
def _shard_task(argv: list[str], label: str, fault_marker: str | None) -> dict:
    return run_umr(argv, label, fault_marker)


@dataclass
class ShardResult:
    """How one shard's task ended."""

    shard: str
    returncode: int | None
    stdout: str = ""
    log: list[str] = field(default_factory=list)
    error: str | None = None
    node: str | None = None


@dataclass
class RunReport:
    """A whole run: every shard's result and the merged manifest's counts."""

    shards: list[ShardResult]
    manifest: str
    merge: dict

    @property
    def ok(self) -> bool:
        return all(s.returncode == 0 for s in self.shards) and not self.merge.get("failed")


def run(
    command: str,
    inputs: list[str],
    out: str,
    shards: int,
    umr: str,
    extra: list[str] | None = None,
    cpus_per_task: int = 1,
    max_retries: int = 3,
    fault_marker: str | None = None,
) -> RunReport:
    """Run `umr COMMAND INPUTS` into `out` as `shards` Ray tasks (Ray must be initialised) and
    merge their manifests into `out/manifest.jsonl`.

    Every worker must see `umr`, the inputs and `out` at the same paths (a shared file system;
    docs/scale.md). A task whose worker dies is retried up to `max_retries` times; umr's own
    failures (a bad input) are not retried but listed in the manifest."""
    if shards < 1:
        raise ValueError("shards must be at least 1")
    umr = str(Path(umr).resolve())
    inputs = [str(Path(i).absolute()) for i in inputs]
    out = str(Path(out).absolute())
    Path(out).mkdir(parents=True, exist_ok=True)
    task = _shard_task.options(num_cpus=cpus_per_task, max_retries=max_retries, retry_exceptions=False)
    pending = {}
    for shard in range(shards):
        argv = umr_argv(umr, command, inputs, out, shard, shards, cpus_per_task, extra or [])
        label = f"{shard}/{shards}"
        pending[task.remote(argv, label, fault_marker)] = label
    results = []
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        for ref in done:
            label = pending.pop(ref)
            try:
                r = ray.get(ref)
                results.append(
                    ShardResult(label, r["returncode"], r["stdout"], r["log"], node=r["node"])
                )
            except Exception as error:  # a task that failed even after its retries
                results.append(ShardResult(label, None, error=str(error)))
    results.sort(key=lambda r: int(r.shard.split("/")[0]))
    manifest = str(Path(out) / "manifest.jsonl")
    merged = subprocess.run(
        [umr, "manifest", "merge", out, "--out", manifest, "--json"],
        capture_output=True,
        text=True,
        check=False,
    )
    if merged.returncode != 0:
        raise RuntimeError(f"umr manifest merge failed: {merged.stderr.strip()}")
    return RunReport(results, manifest, json.loads(merged.stdout))
