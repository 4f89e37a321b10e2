"""Write a LeRobot v3.0 dataset with pyarrow (the `lerobot` package needs torch), laid out as
LeRobot writes it: meta/info.json, meta/tasks.parquet, meta/episodes/chunk-000/file-000.parquet,
data/chunk-000/file-000.parquet and file-001.parquet (episodes packed several to a file), and a
video feature whose mp4 files are not written (umr does not read video). Also `truth.npz` with
the state and action rows, and `dataset.zip`, the directory zipped as a browser upload has it.
Usage: lerobot_fixture.py OUT_DIR [--episodes E --frames T]   (E episodes of T frames, 50 to a
data file, instead of the three test episodes)

observation.state rows are [x, y, z, qx, qy, qz, qw, gripper] (layout pos3,quat_xyzw4,gripper1);
action rows are 7-D with the gripper last in -1 ... +1.
"""

import json
import os
import sys
import zipfile

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from scipy.spatial.transform import Rotation

FPS = 15
LENGTHS = [21, 34, 13]
FILES = [[0, 1], [2]]  # episodes per data file
TASKS = ["pick up the red cube", "stack the cube on the green one"]


def main():
    global LENGTHS, FILES
    out = sys.argv[1]
    if "--episodes" in sys.argv:
        episodes = int(sys.argv[sys.argv.index("--episodes") + 1])
        frames = int(sys.argv[sys.argv.index("--frames") + 1])
        LENGTHS = [frames] * episodes
        FILES = [list(range(i, min(i + 50, episodes))) for i in range(0, episodes, 50)]
    root = os.path.join(out, "dataset")
    rng = np.random.default_rng(11)
    states, actions = [], []
    for frames in LENGTHS:
        t = np.linspace(0, 1, frames)
        position = np.stack([0.2 * t, 0.1 * np.sin(4 * t), 0.8 + 0.1 * t], axis=1)
        quat = Rotation.from_rotvec(np.stack([0.1 + t, -0.3 * t, 0.5 * t], axis=1)).as_quat()
        grip = (np.arange(frames) % 8 >= 4).astype(np.float64)
        states.append(np.concatenate([position, quat, grip[:, None]], axis=1).astype(np.float32))
        action = rng.uniform(-1, 1, (frames, 7))
        action[:, 6] = 2 * grip - 1
        actions.append(action.astype(np.float32))
    features = {
        "observation.state": {"dtype": "float32", "shape": [8],
                              "names": ["x", "y", "z", "qx", "qy", "qz", "qw", "gripper"]},
        "action": {"dtype": "float32", "shape": [7], "names": None},
        "observation.images.front": {"dtype": "video", "shape": [96, 96, 3],
                                     "names": ["height", "width", "channels"]},
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }
    os.makedirs(os.path.join(root, "meta", "episodes", "chunk-000"), exist_ok=True)
    os.makedirs(os.path.join(root, "data", "chunk-000"), exist_ok=True)
    info = {
        "codebase_version": "v3.0", "robot_type": "panda", "total_episodes": len(LENGTHS),
        "total_frames": sum(LENGTHS), "total_tasks": len(TASKS), "chunks_size": 1000,
        "data_files_size_in_mb": 100, "video_files_size_in_mb": 500, "fps": FPS,
        "splits": {"train": f"0:{len(LENGTHS)}"},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
        "features": features,
    }
    with open(os.path.join(root, "meta", "info.json"), "w") as f:
        json.dump(info, f, indent=4)
    pq.write_table(pa.table({"task_index": pa.array([0, 1], pa.int64()),
                             "task": pa.array(TASKS)}),
                   os.path.join(root, "meta", "tasks.parquet"))
    episode_rows = {"episode_index": [], "tasks": [], "length": [], "data/chunk_index": [],
                    "data/file_index": [], "dataset_from_index": [], "dataset_to_index": []}
    index = 0
    for file_index, episodes in enumerate(FILES):
        columns = {k: [] for k in ["observation.state", "action", "timestamp", "frame_index",
                                   "episode_index", "index", "task_index"]}
        for e in episodes:
            frames = LENGTHS[e]
            columns["observation.state"].extend(states[e].tolist())
            columns["action"].extend(actions[e].tolist())
            columns["timestamp"].extend((np.arange(frames) / FPS).astype(np.float32).tolist())
            columns["frame_index"].extend(range(frames))
            columns["episode_index"].extend([e] * frames)
            columns["index"].extend(range(index, index + frames))
            columns["task_index"].extend([e % len(TASKS)] * frames)
            for key, value in [("episode_index", e), ("tasks", [TASKS[e % len(TASKS)]]),
                               ("length", frames), ("data/chunk_index", 0),
                               ("data/file_index", file_index), ("dataset_from_index", index),
                               ("dataset_to_index", index + frames)]:
                episode_rows[key].append(value)
            index += frames
        table = pa.table({
            "observation.state": pa.array(columns["observation.state"], pa.list_(pa.float32(), 8)),
            "action": pa.array(columns["action"], pa.list_(pa.float32())),
            "timestamp": pa.array(columns["timestamp"], pa.float32()),
            "frame_index": pa.array(columns["frame_index"], pa.int64()),
            "episode_index": pa.array(columns["episode_index"], pa.int64()),
            "index": pa.array(columns["index"], pa.int64()),
            "task_index": pa.array(columns["task_index"], pa.int64()),
        })
        pq.write_table(table, os.path.join(root, "data", "chunk-000", f"file-{file_index:03d}.parquet"),
                       compression="snappy")
    pq.write_table(pa.table(episode_rows),
                   os.path.join(root, "meta", "episodes", "chunk-000", "file-000.parquet"))
    np.savez(os.path.join(out, "truth.npz"),
             **{f"state_{e}": s.astype(np.float64) for e, s in enumerate(states)},
             **{f"action_{e}": a.astype(np.float64) for e, a in enumerate(actions)})
    with zipfile.ZipFile(os.path.join(out, "dataset.zip"), "w", zipfile.ZIP_DEFLATED) as archive:
        for folder, _, files in os.walk(root):
            for name in files:
                path = os.path.join(folder, name)
                archive.write(path, os.path.join("dataset", os.path.relpath(path, root)))


if __name__ == "__main__":
    main()
