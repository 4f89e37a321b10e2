"""A robomimic-sized HDF5 dataset, and h5py reading what umr's importer reads from it, timed the
way criterion reports it (median of runs).

Usage: python robomimic_h5py.py write FILE [--demos 50 --frames 60 --image 84]
       python robomimic_h5py.py load RUNS FILE

The file is laid out as robomimic's Lift "ph" data: per demo obs/robot0_eef_pos, robot0_eef_quat,
robot0_gripper_qpos, agentview_image (T, 84, 84, 3) uint8, gzip-compressed; actions (T, 7);
states (T, 32). `load` reads every demo's pose, actions and states into numpy, as the importer
does (the images are not read by either).
"""
import argparse
import json

import h5py
import numpy as np

from timing import line, timed


def write(path, demos, frames, image):
    rng = np.random.default_rng(0)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps({"env_name": "Lift", "env_kwargs": {"control_freq": 20}})
        for k in range(demos):
            demo = data.create_group(f"demo_{k}")
            obs = demo.create_group("obs")
            obs.create_dataset("robot0_eef_pos", data=rng.normal(size=(frames, 3)), compression="gzip")
            quat = rng.normal(size=(frames, 4))
            quat /= np.linalg.norm(quat, axis=1, keepdims=True)
            obs.create_dataset("robot0_eef_quat", data=quat, compression="gzip")
            obs.create_dataset("robot0_gripper_qpos", data=rng.normal(size=(frames, 2)), compression="gzip")
            obs.create_dataset("agentview_image", compression="gzip",
                               data=rng.integers(0, 256, (frames, image, image, 3), dtype=np.uint8))
            demo.create_dataset("actions", data=rng.uniform(-1, 1, (frames, 7)))
            demo.create_dataset("states", data=rng.normal(size=(frames, 32)))


def load(path):
    out = []
    with h5py.File(path, "r") as f:
        data = f["data"]
        for name in sorted(data.keys(), key=lambda n: int(n.split("_")[1])):
            demo = data[name]
            out.append({key: demo[key][:] for key in
                        ("obs/robot0_eef_pos", "obs/robot0_eef_quat", "actions", "states")})
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("mode", choices=["write", "load"])
    parser.add_argument("rest", nargs="+")
    parser.add_argument("--demos", type=int, default=50)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--image", type=int, default=84)
    args = parser.parse_args()
    if args.mode == "write":
        write(args.rest[0], args.demos, args.frames, args.image)
        return
    runs, path = int(args.rest[0]), args.rest[1]
    demos, median, low, high = timed(lambda: load(path), runs)
    frames = sum(len(d["actions"]) for d in demos)
    print(line(f"h5py {h5py.__version__} {path.rsplit('/', 1)[-1]}", runs, median, low, high,
               f"{len(demos)} demos, {frames} frames"))

if __name__ == "__main__":
    main()
