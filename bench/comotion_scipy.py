"""The co-motion evidence g of motion-aware segmentation (paper eqs. 6-7), computed with
scipy.spatial.cKDTree exactly as umr_core does it: every cloud in its own end-effector frame,
offsets +-{1,2,4,8,16,31} dropped where they leave the episode, d_mov and d_sta by
nearest-neighbour queries (workers=-1, no distance cap), gap = (d_sta - d_mov) /
(d_sta + d_mov + 0.005), weight w = sigmoid((|dt| + 0.08 theta - 0.015) / 0.005), and g the
mean of the 3 largest w * gap.

Usage: comotion_scipy.py EPISODE.npz [--compare UMR_OUTPUT.npz] [--end-to-end OUT.npz]
Prints the time of the co-motion part (trees and queries, after loading) and, with --compare,
the largest difference from the `comotion_g` layer that `umr segment` wrote. With
--end-to-end, also the whole file-to-file time of a Python pipeline: np.load of every array,
the co-motion stage, and np.savez_compressed of the input's arrays with g added (one layer,
where `umr segment` writes six).
"""

import sys
import time

import numpy as np
from scipy.spatial import cKDTree

OFFSETS = [1, 2, 4, 8, 16, 31]


def rotation_angle(r):
    return np.arccos(np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0))


def comotion(points, ee_pose):
    frames, n, _ = points.shape
    inv = np.linalg.inv(ee_pose)
    clouds = [
        (points[t].astype(np.float64) @ inv[t, :3, :3].T + inv[t, :3, 3]).astype(np.float32)
        for t in range(frames)
    ]
    trees = [cKDTree(c) for c in clouds]
    queries = 0
    g = np.zeros((frames, n), dtype=np.float32)
    signed = sorted({s * k for k in OFFSETS for s in (-1, 1)})
    for t in range(frames):
        values = []
        for k in signed:
            u = t + k
            if u < 0 or u >= frames:
                continue
            delta = inv[t] @ ee_pose[u]
            motion = np.linalg.norm(delta[:3, 3]) + 0.08 * rotation_angle(delta[:3, :3])
            w = 1.0 / (1.0 + np.exp(-(motion - 0.015) / 0.005))
            back = np.linalg.inv(delta)
            x = clouds[t]
            x_static = (x.astype(np.float64) @ back[:3, :3].T + back[:3, 3]).astype(np.float32)
            d_mov, _ = trees[u].query(x, k=1, workers=-1)
            d_sta, _ = trees[u].query(x_static, k=1, workers=-1)
            queries += 2 * n
            values.append(w * (d_sta - d_mov) / (d_sta + d_mov + 0.005))
        if values:
            v = np.sort(np.stack(values), axis=0)[::-1]
            g[t] = v[: min(3, len(values))].mean(axis=0)
    return g, queries


def main():
    path = sys.argv[1]
    file_start = time.perf_counter()
    data = np.load(path)
    arrays = {key: data[key] for key in data.files}
    points, ee_pose = arrays["points"], arrays["ee_pose"]
    start = time.perf_counter()
    g, queries = comotion(points, ee_pose)
    seconds = time.perf_counter() - start
    if "--end-to-end" in sys.argv:
        out = sys.argv[sys.argv.index("--end-to-end") + 1]
        np.savez_compressed(out, **arrays, comotion_g=g)
        print(f"python end to end (np.load, co-motion, np.savez_compressed): "
              f"{time.perf_counter() - file_start:.2f} s")
    frames, n, _ = points.shape
    print(
        f"scipy cKDTree: {frames} x {n} points, {queries} queries in {seconds:.2f} s "
        f"({queries / seconds / 1e6:.2f} M queries/s)"
    )
    if "--compare" in sys.argv:
        ours = np.load(sys.argv[sys.argv.index("--compare") + 1])["comotion_g"]
        print(f"largest |g_scipy - g_umr| = {np.abs(ours - g).max():.2e}")


if __name__ == "__main__":
    main()
