"""The UMR episode NPZ (``../shared/data/robosuite_lift/README.md`` has the keys) and its
``.truth.npz``, written atomically: to a temporary file beside the target, then renamed, so a
reader never sees half a file; an existing file is kept unless overwriting is asked for.
"""

import os
import tempfile

import numpy as np


class EpisodeFileError(Exception):
    """An episode that cannot be written."""


def _write_npz_atomic(path, arrays, overwrite):
    if os.path.exists(path) and not overwrite:
        raise EpisodeFileError(f"{path}: exists; pass --overwrite to replace it")
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=".partial-", suffix=".npz", dir=folder)
    try:
        with os.fdopen(handle, "wb") as out:
            np.savez_compressed(out, **arrays)
            out.flush()
            os.fsync(out.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.remove(temporary)
        raise


def write_episode(path, frames, instruction, intrinsics, world_from_camera, overwrite=False):
    """``frames``: dicts with points (N,3) float32, colors (N,3) uint8, labels (N,) int32,
    ee_pose (4,4), gripper (0 open ... 1 closed), time_s and object_pose (4,4). Writes
    ``path`` and ``path`` with ``.truth.npz`` for ``.npz``; returns the truth file's path."""
    if not path.endswith(".npz"):
        raise EpisodeFileError(f"{path}: an episode file's name ends in .npz")
    if not frames:
        raise EpisodeFileError(f"{path}: no frames to write")
    truth_path = path[: -len(".npz")] + ".truth.npz"
    episode = {
        "points": np.stack([f["points"] for f in frames]).astype(np.float32),
        "colors": np.stack([f["colors"] for f in frames]).astype(np.uint8),
        "ee_pose": np.stack([f["ee_pose"] for f in frames]).astype(np.float64),
        "gripper": np.array([f["gripper"] for f in frames], dtype=np.float32),
        "timestamps": np.array([f["time_s"] for f in frames], dtype=np.float64),
        "instruction": np.array(instruction),
        "camera_intrinsics": np.asarray(intrinsics, dtype=np.float64),
        "camera_extrinsics": np.asarray(world_from_camera, dtype=np.float64),
    }
    truth = {
        "labels": np.stack([f["labels"] for f in frames]).astype(np.int32),
        "obj_pose": np.stack([f["object_pose"] for f in frames]).astype(np.float64),
        "obj_body": np.array(frames[0]["object_body"]),
    }
    _write_npz_atomic(truth_path, truth, overwrite)
    _write_npz_atomic(path, episode, overwrite)
    return truth_path
