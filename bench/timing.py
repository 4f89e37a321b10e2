"""Timing as criterion reports it, for the Python sides of the benchmarks: one warm-up call (the
page cache, imports), then `runs` timed calls; the median, min and max in milliseconds."""
import statistics
import time


def timed(call, runs):
    """(last result, median ms, min ms, max ms) of `runs` calls of `call` after one warm-up."""
    call()
    times = []
    result = None
    for _ in range(runs):
        start = time.perf_counter()
        result = call()
        times.append((time.perf_counter() - start) * 1e3)
    return result, statistics.median(times), min(times), max(times)


def line(label, runs, median_ms, min_ms, max_ms, extra=""):
    """One report line: `label: median M ms, min m ms, max x ms over R runs (extra)`."""
    tail = f" ({extra})" if extra else ""
    return (f"{label}: median {median_ms:.1f} ms, min {min_ms:.1f} ms, max {max_ms:.1f} ms "
            f"over {runs} runs{tail}")
