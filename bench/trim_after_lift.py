#!/usr/bin/env python3
"""A pick-and-place episode cut to its pick: the frames up to the first one at which the hand
has risen `--rise-m` above where the gripper first closed, with its `.truth.npz` cut alike.

    bench/trim_after_lift.py EPISODE.npz OUT_DIR [--rise-m 0.145]

The scripted Lift demonstrations (`integrations/robosuite`, `scripted.py`) grasp the cube, lift
it 15 cm, carry it 12-20 cm and set it down: the view "gripper closed on the cube resting on the
table" comes twice in every demonstration, once just before the lift and once just before the
release. This cuts the carry and the release, so an experiment can tell whether that aliasing is
what makes a policy let go of a cube it just grasped (BENCHMARKS.md). New Lift recordings that
end after the lift come straight from the recorder (`record --finish hold`); this cuts those
already made. Never writes over its
input (OUT_DIR must differ from the episode's directory); writes through a temporary file and a
rename. Needs numpy (the robosuite venv has it).
"""

import argparse
import os
import sys
import tempfile

import numpy as np


def cut_frame(ee_pose, gripper, rise_m):
    """The last frame kept (inclusive), or an error naming what is missing."""
    closed = np.flatnonzero(gripper >= 0.5)
    if closed.size == 0:
        raise ValueError("the gripper never closes")
    first = int(closed[0])
    z0 = ee_pose[first, 2, 3]
    risen = np.flatnonzero(ee_pose[first:, 2, 3] >= z0 + rise_m)
    if risen.size == 0:
        raise ValueError(f"the hand never rises {rise_m} m above where it closed")
    return first + int(risen[0])


def write_cut(source, out_dir, last):
    """`source`'s per-frame arrays (those whose first axis is the frame count) cut to frames
    0..=last, written atomically into out_dir under the same name."""
    with np.load(source) as z:
        frames = len(z["ee_pose"]) if "ee_pose" in z.files else len(z["labels"])
        arrays = {
            k: (z[k][: last + 1] if z[k].ndim > 0 and z[k].shape[0] == frames else z[k])
            for k in z.files
        }
    target = os.path.join(out_dir, os.path.basename(source))
    fd, tmp = tempfile.mkstemp(dir=out_dir, suffix=".npz.tmp")
    os.close(fd)
    try:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, target)
    except BaseException:
        os.unlink(tmp)
        raise
    return target, frames


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("episode")
    parser.add_argument("out_dir")
    parser.add_argument("--rise-m", type=float, default=0.145)
    args = parser.parse_args(argv)
    if os.path.realpath(os.path.dirname(os.path.abspath(args.episode))) == os.path.realpath(
        args.out_dir
    ):
        print(f"{args.out_dir}: the episode's own directory; refusing to write over it",
              file=sys.stderr)
        return 2
    try:
        with np.load(args.episode) as z:
            last = cut_frame(z["ee_pose"], z["gripper"], args.rise_m)
        os.makedirs(args.out_dir, exist_ok=True)
        _, frames = write_cut(args.episode, args.out_dir, last)
        truth = args.episode[: -len(".npz")] + ".truth.npz"
        if os.path.exists(truth):
            write_cut(truth, args.out_dir, last)
    except (OSError, KeyError, ValueError) as error:
        print(f"{args.episode}: {error}", file=sys.stderr)
        return 1
    print(f"{args.episode}: kept frames 0..{last} of {frames}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
