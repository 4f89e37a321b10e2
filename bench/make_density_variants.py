"""Episodes of the same scene at other point densities, for the segmentation scaling benchmark:
N = 4096 keeps the first 4096 points of every frame; N = 16384 and 32768 add 1 and 3 copies of
every point, each moved by an independent 2 mm Gaussian jitter (a denser sampling of the same
surfaces). Usage: make_density_variants.py EPISODE.npz OUT_DIR"""

import sys
from pathlib import Path

import numpy as np


def main():
    source, out_dir = sys.argv[1], Path(sys.argv[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    data = dict(np.load(source))
    points, colors = data["points"], data["colors"]
    rng = np.random.default_rng(0)
    for n in (4096, 16384, 32768):
        variant = dict(data)
        if n < points.shape[1]:
            variant["points"] = points[:, :n]
            variant["colors"] = colors[:, :n]
        else:
            copies = n // points.shape[1]
            jitter = [rng.normal(0.0, 0.002, points.shape).astype(np.float32) for _ in range(copies - 1)]
            variant["points"] = np.concatenate([points] + [points + j for j in jitter], axis=1)
            variant["colors"] = np.concatenate([colors] * copies, axis=1)
        np.savez(out_dir / f"n{n}.npz", **variant)


if __name__ == "__main__":
    main()
