"""zarr 2 reading every array of DP3 replay buffers into numpy and splitting them into
episodes at meta/episode_ends, timed the way criterion reports it (median of runs).

Usage: python zarr_load.py RUNS STORE...   (a directory, or a .zip as zarr.ZipStore writes it)
"""
import sys

import numpy as np
import zarr

from timing import line, timed


def load_all(path):
    store = zarr.ZipStore(path, mode="r") if path.endswith(".zip") else path
    root = zarr.open_group(store, mode="r")
    arrays = {key: root["data"][key][:] for key in ("point_cloud", "state", "action")}
    ends = root["meta"]["episode_ends"][:]
    starts = np.concatenate([[0], ends[:-1]])
    episodes = [{k: v[s:e] for k, v in arrays.items()} for s, e in zip(starts, ends)]
    if path.endswith(".zip"):
        store.close()
    return arrays, episodes


def main():
    runs = int(sys.argv[1])
    for path in sys.argv[2:]:
        (arrays, _), median, low, high = timed(lambda: load_all(path), runs)
        cloud = arrays["point_cloud"]
        points = cloud.shape[0] * cloud.shape[1]
        print(line(f"zarr {zarr.__version__} {path.rsplit('/', 1)[-1]}", runs, median, low, high,
                   f"{points / median / 1e3:.1f} Mpoints/s"))

if __name__ == "__main__":
    main()
