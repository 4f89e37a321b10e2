"""np.load of every array of an episode NPZ, timed the way criterion reports it (median of runs).

Usage: python numpy_load.py FILE [RUNS]
"""
import statistics
import sys
import time

import numpy as np


def load_all(path):
    with np.load(path) as archive:
        return {key: archive[key] for key in archive.files}


def main():
    path = sys.argv[1]
    runs = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    load_all(path)  # warm the page cache as criterion's warm-up does
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        arrays = load_all(path)
        times.append(time.perf_counter() - start)
    points = arrays["points"].shape[0] * arrays["points"].shape[1]
    median = statistics.median(times)
    print(f"numpy {np.__version__} np.load (all arrays): median {median * 1e3:.2f} ms, "
          f"min {min(times) * 1e3:.2f} ms, max {max(times) * 1e3:.2f} ms over {runs} runs "
          f"({points / median / 1e6:.1f} Mpoints/s)")


if __name__ == "__main__":
    main()
