"""Write DP3 / DemoGen replay buffers with zarr 2 and numcodecs, as DP3's own recorder lays them
out (data/point_cloud, data/state, data/action, meta/episode_ends), in several stores and codecs,
plus `truth.npz` holding the same arrays as numpy has them, for the Rust importer test to compare
with. Usage: dp3_fixture.py OUT_DIR [--points P] [--lengths 37,50,23]

The state rows are 7 joint positions, then the end-effector position and quaternion (xyzw);
the action rows a 6-D delta and the gripper command in -1 (open) ... +1 (closed), as robosuite's
OSC controller takes it. Their layouts: `skip7,pos3,quat_xyzw4` and `skip6,gripper_pm1`.
"""

import argparse
import os
import zipfile

import numcodecs
import numpy as np
import zarr


def arrays(lengths, points, seed):
    rng = np.random.default_rng(seed)
    rows = sum(lengths)
    t = np.linspace(0.0, 1.0, rows)
    xyz = rng.uniform([-0.3, -0.3, 0.8], [0.3, 0.3, 1.1], size=(rows, points, 3))
    rgb = rng.integers(0, 256, size=(rows, points, 3)).astype(np.float64)
    cloud = np.concatenate([xyz, rgb], axis=2).astype(np.float32)
    position = np.stack([0.1 * np.sin(3 * t), 0.2 * t - 0.1, 1.0 - 0.1 * t], axis=1)
    half = 0.5 * (0.3 + 2.0 * t)
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    quat_xyzw = np.concatenate([np.sin(half)[:, None] * axis, np.cos(half)[:, None]], axis=1)
    joints = rng.uniform(-2.0, 2.0, size=(rows, 7))
    state = np.concatenate([joints, position, quat_xyzw], axis=1).astype(np.float32)
    delta = rng.uniform(-1.0, 1.0, size=(rows, 6))
    grip = np.where((np.arange(rows) % 20) < 9, -1.0, 1.0)
    action = np.concatenate([delta, grip[:, None]], axis=1).astype(np.float32)
    ends = np.cumsum(lengths).astype(np.int64)
    return cloud, state, action, ends


def write(store, cloud, state, action, ends, compressor, chunk_rows):
    root = zarr.group(store=store, overwrite=True)
    data = root.create_group("data")
    meta = root.create_group("meta")
    points = cloud.shape[1]
    data.create_dataset("point_cloud", data=cloud, chunks=(chunk_rows, points, 6),
                        dtype="float32", compressor=compressor)
    data.create_dataset("state", data=state, chunks=(chunk_rows, state.shape[1]),
                        dtype="float32", compressor=compressor)
    data.create_dataset("action", data=action, chunks=(chunk_rows, action.shape[1]),
                        dtype="float32", compressor=compressor)
    meta.create_dataset("episode_ends", data=ends, chunks=ends.shape, dtype="int64",
                        compressor=None)


def zip_directory(directory, out):
    """A zip of the directory with its folder at the top, as a browser upload would have it."""
    base = os.path.basename(directory.rstrip("/"))
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as archive:
        for folder, _, files in os.walk(directory):
            for name in files:
                path = os.path.join(folder, name)
                archive.write(path, os.path.join(base, os.path.relpath(path, directory)))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("--points", type=int, default=256)
    parser.add_argument("--lengths", default="37,50,23")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()
    lengths = [int(n) for n in args.lengths.split(",")]
    os.makedirs(args.out, exist_ok=True)
    cloud, state, action, ends = arrays(lengths, args.points, args.seed)
    np.savez(os.path.join(args.out, "truth.npz"), point_cloud=cloud, state=state,
             action=action, episode_ends=ends)
    Blosc = numcodecs.Blosc
    variants = {
        # DP3's own setting.
        "zstd_shuffle.zarr": Blosc(cname="zstd", clevel=3, shuffle=Blosc.SHUFFLE),
        "lz4_shuffle.zarr": Blosc(cname="lz4", clevel=5, shuffle=Blosc.SHUFFLE),
        "lz4hc_noshuffle.zarr": Blosc(cname="lz4hc", clevel=9, shuffle=Blosc.NOSHUFFLE),
        "zlib_shuffle.zarr": Blosc(cname="zlib", clevel=1, shuffle=Blosc.SHUFFLE),
        "raw.zarr": None,
        "bitshuffle.zarr": Blosc(cname="lz4", clevel=5, shuffle=Blosc.BITSHUFFLE),
    }
    for name, compressor in variants.items():
        write(zarr.DirectoryStore(os.path.join(args.out, name)), cloud, state, action, ends,
              compressor, chunk_rows=16)
    # zarr's own zip store, small chunks (short last blocks) and DP3's codec.
    store = zarr.ZipStore(os.path.join(args.out, "zipstore.zarr.zip"), mode="w")
    write(store, cloud, state, action, ends,
          Blosc(cname="zstd", clevel=3, shuffle=Blosc.SHUFFLE), chunk_rows=5)
    store.close()
    zip_directory(os.path.join(args.out, "lz4_shuffle.zarr"),
                  os.path.join(args.out, "uploaded.zip"))


if __name__ == "__main__":
    main()
