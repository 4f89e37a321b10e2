"""pyarrow reading a LeRobot v3 dataset's data files and splitting them into episodes by
episode_index, as umr's importer does, timed the way criterion reports it (median of runs).

Usage: python lerobot_pyarrow.py RUNS DATASET_DIR
"""
import glob
import os
import sys

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from timing import line, timed


def load(root):
    files = sorted(glob.glob(os.path.join(root, "data", "chunk-*", "file-*.parquet")))
    table = pa.concat_tables([pq.read_table(f) for f in files])
    index = table["episode_index"].to_numpy()
    state = np.stack(table["observation.state"].to_numpy(zero_copy_only=False))
    action = np.stack(table["action"].to_numpy(zero_copy_only=False))
    episodes = {}
    for e in np.unique(index):
        rows = index == e
        episodes[int(e)] = (state[rows], action[rows])
    return episodes


def main():
    runs, root = int(sys.argv[1]), sys.argv[2]
    episodes, median, low, high = timed(lambda: load(root), runs)
    frames = sum(len(s) for s, _ in episodes.values())
    print(line(f"pyarrow {pa.__version__} {os.path.basename(root.rstrip('/'))}", runs, median,
               low, high, f"{len(episodes)} episodes, {frames} frames"))

if __name__ == "__main__":
    main()
