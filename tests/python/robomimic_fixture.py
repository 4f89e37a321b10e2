"""Write a robomimic and a LIBERO HDF5 dataset with h5py, laid out as those projects' own
scripts write them, plus `truth.npz` with every demo's arrays as numpy has them, for the Rust
importer test to compare with. Usage: robomimic_fixture.py OUT_DIR

robomimic.hdf5: data/demo_{0,1,2,10} (numbered out of lexical order), obs/robot0_eef_pos,
robot0_eef_quat (x y z w), robot0_gripper_qpos, gzip-compressed as robomimic's dataset scripts
do; actions (T, 7) OSC with the gripper last in -1 ... +1; states; data attrs env_args (JSON,
control_freq 10 Hz) and total. demo_bad_actions.hdf5: one demo whose actions are 6-D.
robomimic_depth.hdf5: one demo of 6 frames with obs/agentview_depth (robosuite's normalised depth,
near 0.05 m, far 4 m) and agentview_image of a camera 1 m above the table looking down, a 5 cm
box in the middle, and frame t with t pixels at the far plane (no depth); the camera is
DEPTH_CAMERA below.
libero.hdf5: data/demo_{0,1} with obs/ee_pos, ee_ori (rotation vector), gripper_states,
joint_states, agentview_rgb (stored upside down, as LIBERO does); data attrs problem_info
(JSON with language_instruction) and env_args.
"""

import json
import os
import sys

import h5py
import numpy as np
from scipy.spatial.transform import Rotation

LENGTHS = {"demo_0": 30, "demo_1": 45, "demo_2": 12, "demo_10": 20}
LIBERO_LENGTHS = {"demo_0": 25, "demo_1": 18}


def trajectory(rng, frames):
    t = np.linspace(0.0, 1.0, frames)
    position = np.stack([0.1 * np.cos(2 * t), 0.05 + 0.2 * t, 0.9 + 0.1 * np.sin(3 * t)], axis=1)
    rotvec = np.stack([0.2 * t, -0.4 + 0.3 * t, 1.0 + 0.5 * t], axis=1) + rng.normal(0, 0.01, (frames, 3))
    actions = rng.uniform(-1, 1, (frames, 7))
    actions[:, 6] = np.where(np.arange(frames) % 9 < 4, -1.0, 1.0)
    return position, rotvec, actions


def robomimic(out, truth, rng):
    with h5py.File(os.path.join(out, "robomimic.hdf5"), "w") as f:
        data = f.create_group("data")
        data.attrs["env_args"] = json.dumps(
            {"env_name": "Lift", "type": 1, "env_kwargs": {"control_freq": 10, "robots": ["Panda"]}})
        total = 0
        for name, frames in LENGTHS.items():
            position, rotvec, actions = trajectory(rng, frames)
            quat = Rotation.from_rotvec(rotvec).as_quat()  # x y z w
            demo = data.create_group(name)
            demo.attrs["num_samples"] = frames
            obs = demo.create_group("obs")
            obs.create_dataset("robot0_eef_pos", data=position, compression="gzip")
            obs.create_dataset("robot0_eef_quat", data=quat, compression="gzip")
            obs.create_dataset("robot0_gripper_qpos",
                               data=rng.uniform(-0.04, 0.04, (frames, 2)), compression="gzip")
            demo.create_dataset("actions", data=actions)
            demo.create_dataset("states", data=rng.normal(size=(frames, 32)))
            demo.create_dataset("rewards", data=np.zeros(frames))
            truth[f"robomimic/{name}/pos"] = position
            truth[f"robomimic/{name}/quat"] = quat
            truth[f"robomimic/{name}/actions"] = actions
            total += frames
        data.attrs["total"] = total
    with h5py.File(os.path.join(out, "demo_bad_actions.hdf5"), "w") as f:
        demo = f.create_group("data").create_group("demo_0")
        position, rotvec, actions = trajectory(rng, 8)
        demo.create_dataset("obs/robot0_eef_pos", data=position)
        demo.create_dataset("obs/robot0_eef_quat", data=Rotation.from_rotvec(rotvec).as_quat())
        demo.create_dataset("actions", data=actions[:, :6])


# The depth camera: fx, fy, cx, cy; world_from_camera row-major (OpenCV axes, looking down from
# 1 m); near and far planes; image size.
DEPTH_CAMERA = {"pinhole": [30.0, 30.0, 16.0, 12.0],
                "world_from_camera": [1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 1, 0, 0, 0, 1],
                "near": 0.05, "far": 4.0, "size": (24, 32)}


def robomimic_depth(out, truth, rng):
    frames, (height, width) = 6, DEPTH_CAMERA["size"]
    near, far = DEPTH_CAMERA["near"], DEPTH_CAMERA["far"]
    v, u = np.mgrid[0:height, 0:width]
    box = (abs(u - width / 2) < 6) & (abs(v - height / 2) < 4)
    z = np.where(box, 0.95, 1.0)
    normalized = (1 - near / z) / (1 - near / far)
    depth = np.repeat(normalized[None], frames, axis=0)
    flat = depth.reshape(frames, -1)
    for t in range(frames):
        flat[t, rng.choice(height * width, size=t, replace=False)] = 1.0
    image = np.zeros((frames, height, width, 3), np.uint8)
    image[..., 0] = (u * 7) % 256
    image[..., 1] = (v * 9) % 256
    image[..., 2] = np.arange(frames)[:, None, None]
    position, rotvec, actions = trajectory(rng, frames)
    with h5py.File(os.path.join(out, "robomimic_depth.hdf5"), "w") as f:
        demo = f.create_group("data").create_group("demo_0")
        demo.create_dataset("obs/robot0_eef_pos", data=position)
        demo.create_dataset("obs/robot0_eef_quat", data=Rotation.from_rotvec(rotvec).as_quat())
        demo.create_dataset("obs/agentview_depth", data=depth[..., None].astype(np.float32))
        demo.create_dataset("obs/agentview_image", data=image)
        demo.create_dataset("actions", data=actions)
    truth["depth/image"] = image.astype(np.float64)


def libero(out, truth, rng):
    with h5py.File(os.path.join(out, "libero.hdf5"), "w") as f:
        data = f.create_group("data")
        data.attrs["problem_info"] = json.dumps(
            {"problem_name": "libero_tabletop_manipulation",
             "domain_name": "kitchen", "language_instruction": "put the bowl on the plate"})
        data.attrs["env_args"] = json.dumps({"env_name": "Libero_Tabletop_Manipulation",
                                             "env_kwargs": {"control_freq": 20}})
        for name, frames in LIBERO_LENGTHS.items():
            position, rotvec, actions = trajectory(rng, frames)
            demo = data.create_group(name)
            obs = demo.create_group("obs")
            obs.create_dataset("ee_pos", data=position)
            obs.create_dataset("ee_ori", data=rotvec)
            obs.create_dataset("gripper_states", data=rng.uniform(-0.04, 0.04, (frames, 2)))
            obs.create_dataset("joint_states", data=rng.normal(size=(frames, 7)))
            image = rng.integers(0, 256, (frames, 32, 32, 3), dtype=np.uint8)
            obs.create_dataset("agentview_rgb", data=image[:, ::-1])
            demo.create_dataset("actions", data=actions)
            demo.create_dataset("states", data=rng.normal(size=(frames, 20)))
            truth[f"libero/{name}/pos"] = position
            truth[f"libero/{name}/rotvec"] = rotvec
            truth[f"libero/{name}/actions"] = actions


def main():
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    rng = np.random.default_rng(3)
    truth = {}
    robomimic(out, truth, rng)
    robomimic_depth(out, truth, rng)
    libero(out, truth, rng)
    np.savez(os.path.join(out, "truth.npz"), **truth)


if __name__ == "__main__":
    main()
