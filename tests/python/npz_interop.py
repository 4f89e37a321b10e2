"""numpy's side of tests/tests/numpy_interop.rs: numpy writes an episode, umr reads and rewrites
it, and numpy checks that every array it reads back, and every `.npy` member's bytes, are what
it wrote.

Usage:
  npz_interop.py write OUT.npz [--stored]   write the episode (np.savez_compressed, or np.savez)
  npz_interop.py compare NUMPY.npz UMR.npz   exit 0 when both hold the same members, in the same
                                            order, byte for byte, and np.load agrees on them
"""

import sys
import zipfile

import numpy as np

T, N = 6, 50


def episode():
    """The arrays, in the order the episode format writes them (layers, then other entries)."""
    t = np.arange(T)[:, None]
    i = np.arange(N)[None, :]
    points = np.stack(
        [0.001 * i + 0.01 * t + 0 * i, np.sin(i + 0 * t), np.cos(t + i)], axis=-1
    ).astype(np.float32)
    colors = np.stack([(i * 7 + t) % 256, (i + 3 * t) % 256, (2 * i) % 256 + 0 * t], axis=-1)
    ee_pose = np.zeros((T, 4, 4))
    for k in range(T):
        c, s = np.cos(0.1 * k), np.sin(0.1 * k)
        ee_pose[k] = [[c, -s, 0, 0.1 * k], [s, c, 0, 0.0], [0, 0, 1, 0.5], [0, 0, 0, 1]]
    return {
        "points": points,
        "colors": colors.astype(np.uint8),
        "ee_pose": ee_pose,
        "gripper": np.array([0, 0, 1, 1, 1, 0], dtype=np.float32),
        "timestamps": 0.05 * np.arange(T, dtype=np.float64),
        "instruction": np.array("pick up the cube"),
        "camera_intrinsics": np.array([[100.0, 0, 80], [0, 100, 80], [0, 0, 1]]),
        "camera_extrinsics": np.eye(4),
        "labels": ((i + 0 * t) % 3).astype(np.int32),
        "frame_score": np.linspace(0.0, 1.0, T),
        "notes": np.array(["a", "bb"]),
    }


def members(path):
    with zipfile.ZipFile(path) as z:
        return [(name, z.read(name)) for name in z.namelist()]


def main(argv):
    if argv[1] == "write":
        save = np.savez if "--stored" in argv else np.savez_compressed
        save(argv[2], **episode())
        return 0
    if argv[1] == "compare":
        a, b = members(argv[2]), members(argv[3])
        if [n for n, _ in a] != [n for n, _ in b]:
            print(f"members differ: {[n for n, _ in a]} vs {[n for n, _ in b]}")
            return 1
        for (name, x), (_, y) in zip(a, b):
            if x != y:
                print(f"{name}: the .npy bytes differ ({len(x)} vs {len(y)} bytes)")
                return 1
        with np.load(argv[2]) as x, np.load(argv[3]) as y:
            for key in x.files:
                if x[key].dtype != y[key].dtype or not np.array_equal(x[key], y[key]):
                    print(f"{key}: np.load reads different arrays")
                    return 1
        print(f"OK {len(a)} members")
        return 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
