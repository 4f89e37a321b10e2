"""Record scripted demonstrations in the UMR episode format (with ``.truth.npz`` labels).

    python -m umr_robosuite record --task lift --seed 0 --episodes 3 --out DIR
        [--half-range-m M] [--points 8192] [--image-size 160] [--finish place|hold]
        [--keep-failures] [--overwrite]

Episode ``i`` uses seed ``seed + i`` for the object placement and the plan's timing; the files
are ``DIR/<task>_s<seed>.npz`` and ``.truth.npz``. Each frame is observed before its control
step: the cloud, the grip site's ``world_from_ee`` and the gripper command of that step. A
demonstration whose task check never succeeded is reported and not written (unless
``--keep-failures``). One JSON line per episode goes to stdout. ``--finish hold`` (Lift only)
ends each demonstration holding the cube up instead of setting it down (see ``scripted``).
"""

import json
import os
import sys
import time

import numpy as np

from . import scripted
from .episode_file import write_episode
from .scene import CONTROL_FREQ_HZ, Scene


def record_one(scene, seed, half_range_m, finish="place"):
    """Run one scripted demonstration; returns (frames, succeeded)."""
    scene.reset(seed, half_range_m)
    rng = np.random.default_rng([seed, 1])
    cloud_rng = np.random.default_rng([seed, 2])
    plan = scripted.plan(scene, rng, finish)
    poses, grippers = scripted.targets(scene.world_from_ee(), plan)
    frames = []
    succeeded = False
    body = f"{scene.spec['objects'][0]}_main"
    for step in range(len(poses) + 1):
        points, colors, labels = scene.cloud(cloud_rng)
        gripper = grippers[min(step, len(grippers) - 1)]
        frames.append(
            {
                "points": points,
                "colors": colors,
                "labels": labels,
                "ee_pose": scene.world_from_ee(),
                "gripper": gripper,
                "time_s": step / CONTROL_FREQ_HZ,
                "object_pose": scene.object_pose(0),
                "object_body": body,
            }
        )
        if step < len(poses):
            scene.step(poses[step], gripper)
        succeeded = succeeded or scene.success()
    return frames, succeeded


def main(args):
    scripted.check_finish(args.task, args.finish)
    scene = Scene(args.task, cameras=True, image_size=args.image_size, points=args.points)
    intrinsics, world_from_camera = scene.camera()
    failures = 0
    for i in range(args.episodes):
        seed = args.seed + i
        started = time.monotonic()
        frames, succeeded = record_one(scene, seed, args.half_range_m, args.finish)
        path = os.path.join(args.out, f"{args.task}_s{seed}.npz")
        report = {
            "task": args.task,
            "finish": args.finish,
            "seed": seed,
            "frames": len(frames),
            "succeeded": succeeded,
            "wall_s": round(time.monotonic() - started, 2),
        }
        if succeeded or args.keep_failures:
            write_episode(
                path, frames, scene.instruction, intrinsics, world_from_camera, args.overwrite
            )
            report["file"] = path
        else:
            failures += 1
        print(json.dumps(report), flush=True)
    scene.close()
    return 1 if failures == args.episodes else 0


def add_arguments(parser):
    parser.add_argument("--task", default="lift", choices=["lift", "stack", "stackon"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--out", required=True)
    parser.add_argument("--half-range-m", type=float, default=None)
    parser.add_argument("--points", type=int, default=8192)
    parser.add_argument("--image-size", type=int, default=160)
    parser.add_argument("--finish", default="place", choices=scripted.FINISHES)
    parser.add_argument("--keep-failures", action="store_true")
    parser.add_argument("--overwrite", action="store_true")


if __name__ == "__main__":
    sys.exit("run it as: python -m umr_robosuite record ...")
