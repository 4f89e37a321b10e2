"""Scripted pick-and-place: waypoints from the scene's object poses, timed by minimum-jerk
segments that stay inside the robot link's default safety limits.

A segment from pose A to pose B over T seconds follows ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``
(tau = t / T): position ``A + s (B - A)``, rotation slerped by ``s``. Its peak speed is
``1.875 d / T`` and its peak acceleration ``5.77 d / T^2`` for a distance d, so
``T = max(1.875 d / v, sqrt(5.77 d / a), 1.875 theta / omega, T_min)`` keeps it under the speed v,
acceleration a and angular rate omega below (well under the gate's 0.25 m/s, 2.5 m/s^2 and
0.5 rad/s defaults, so a recording replays through ``umr robot`` at its own speed). Each
segment's duration is then stretched by a seeded factor in [1, 1.35], so the gripper's events
fall on different frames in every demonstration.

The plan (``finish="place"``): above the cube (10 cm), down to the grasp, close, up 15 cm, across
to above the place spot, down, open, up 10 cm. The hand keeps pointing down and turns about z to
the cube's nearest quarter-turn yaw. Lift and Stack place the cube on the table 12-20 cm from its
start (a direction drawn from the seed, kept within the workspace); Stack-on-target places cube A
on cube B. With ``finish="hold"`` (Lift only, whose check is the lift itself) the plan ends after
the lift: the hand holds the closed gripper 15 cm up for ``TOP_HOLD_S``, so no frame shows the
closed gripper on a resting cube with the release still to come.
"""

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from .scene import CONTROL_FREQ_HZ, pose_matrix

MAX_SPEED_M_S = 0.15
MAX_ACCEL_M_S2 = 1.0
MAX_ANGULAR_RATE_RAD_S = 0.3
MIN_SEGMENT_S = 0.4
GRIPPER_HOLD_S = 0.6
ABOVE_M = 0.10
LIFT_M = 0.15
PLACE_CLEARANCE_M = 0.004
WORKSPACE_HALF_XY_M = 0.25
TOP_HOLD_S = 1.0
FINISHES = ("place", "hold")


def min_jerk(tau):
    tau = np.clip(tau, 0.0, 1.0)
    return tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)


def segment_duration_s(a, b):
    """The shortest duration that keeps a minimum-jerk segment under the limits."""
    distance = float(np.linalg.norm(b[:3, 3] - a[:3, 3]))
    angle = float(Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude())
    return max(
        1.875 * distance / MAX_SPEED_M_S,
        np.sqrt(5.77 * distance / MAX_ACCEL_M_S2),
        1.875 * angle / MAX_ANGULAR_RATE_RAD_S,
        MIN_SEGMENT_S,
    )


def nearest_quarter_turn(hand, cube):
    """The hand's orientation turned about world z to the cube's yaw modulo 90 degrees, by the
    smallest turn."""
    hand_yaw = Rotation.from_matrix(hand[:3, :3]).as_euler("zyx")[0]
    cube_yaw = Rotation.from_matrix(cube[:3, :3]).as_euler("zyx")[0]
    turn = (cube_yaw - hand_yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4
    return Rotation.from_euler("z", turn) * Rotation.from_matrix(hand[:3, :3])


def place_spot(scene, rng, start_xy):
    """Where the carried cube goes (world x, y, and the z of its centre when placed)."""
    table_z = scene.env.model.mujoco_arena.table_offset[2]
    half = scene.object_half_size_m(0)
    if scene.task == "stackon":
        b = scene.object_pose(1)[:3, 3]
        return np.array([b[0], b[1], b[2] + scene.object_half_size_m(1) + half])
    others = [scene.object_pose(i)[:3, 3][:2] for i in range(1, len(scene.spec["objects"]))]
    for _ in range(1000):
        angle = rng.uniform(0, 2 * np.pi)
        distance = rng.uniform(0.12, 0.20)
        xy = start_xy + distance * np.array([np.cos(angle), np.sin(angle)])
        inside = np.all(np.abs(xy) <= WORKSPACE_HALF_XY_M)
        clear = all(np.linalg.norm(xy - o) >= 0.08 for o in others)
        if inside and clear:
            return np.array([xy[0], xy[1], table_z + half])
    raise ValueError("no place spot 12-20 cm from the cube lies in the workspace")


def check_finish(task, finish):
    """``ValueError`` unless ``finish`` is one of ``FINISHES`` and suits the task."""
    if finish not in FINISHES:
        raise ValueError(f"finish {finish!r} is not one of {', '.join(FINISHES)}")
    if finish == "hold" and task != "lift":
        raise ValueError(
            f"finish 'hold' applies to lift only: {task} succeeds only once the cube is placed"
        )


def plan(scene, rng, finish="place"):
    """The waypoints (poses 4 x 4 with the gripper command held from each on) and the
    stretched segment durations: a list of (pose, gripper, duration_s)."""
    check_finish(scene.task, finish)
    hand = scene.world_from_ee()
    cube = scene.object_pose(0)
    down = nearest_quarter_turn(hand, cube)
    cube_p = cube[:3, 3]
    grasp = pose_matrix(cube_p, down)
    above = pose_matrix(cube_p + [0, 0, ABOVE_M], down)
    lifted = pose_matrix(cube_p + [0, 0, LIFT_M], down)
    steps = [
        (above, 0.0, None),
        (grasp, 0.0, None),
        (grasp, 1.0, GRIPPER_HOLD_S),
        (lifted, 1.0, None),
    ]
    if finish == "hold":
        steps.append((lifted, 1.0, TOP_HOLD_S))
    else:
        spot = place_spot(scene, rng, cube_p[:2])
        over_spot = pose_matrix(spot + [0, 0, LIFT_M], down)
        placed = pose_matrix(spot + [0, 0, PLACE_CLEARANCE_M], down)
        retreat = pose_matrix(spot + [0, 0, ABOVE_M], down)
        steps += [
            (over_spot, 1.0, None),
            (placed, 1.0, None),
            (placed, 0.0, GRIPPER_HOLD_S),
            (retreat, 0.0, None),
        ]
    out = []
    previous = hand
    for pose, gripper, hold in steps:
        duration = hold if hold is not None else segment_duration_s(previous, pose)
        out.append((pose, gripper, duration * rng.uniform(1.0, 1.35)))
        previous = pose
    return out


def targets(start, waypoints):
    """The per-control-step target poses and gripper commands of a plan from ``start``."""
    dt = 1.0 / CONTROL_FREQ_HZ
    poses, grippers = [], []
    previous = start
    for pose, gripper, duration in waypoints:
        n = max(1, int(round(duration / dt)))
        rotations = Rotation.from_matrix(np.stack([previous[:3, :3], pose[:3, :3]]))
        slerp = Slerp([0.0, 1.0], rotations)
        for i in range(1, n + 1):
            s = float(min_jerk(i / n))
            position = previous[:3, 3] + s * (pose[:3, 3] - previous[:3, 3])
            poses.append(pose_matrix(position, slerp([s])[0]))
            grippers.append(gripper)
        previous = pose
    return poses, grippers
