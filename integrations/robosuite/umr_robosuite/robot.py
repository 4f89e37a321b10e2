"""The robot's side of the robot link, played by robosuite (``docs/robot-link.md``).

    python -m umr_robosuite robot --url ws://127.0.0.1:9090 --task lift --seed 0
        [--half-range-m M] [--cameras] [--points-every K] [--token T] [--max-steps N]
        [--as-fast-as-possible] [--exit-after-episode]

Connects to ``umr robot --no-sim --use-sim-time`` as a rosbridge client (roslibpy), so the
server's safety gate stands between it and every command, as in front of a real arm.

Publishes, every control step (20 Hz of simulated time):
- ``/clock`` (``rosgraph_msgs/msg/Clock``): simulated time, which never goes back (a new episode
  continues it); ROS's ``use_sim_time`` convention. The simulation runs at most at real time and
  slower while it renders, and the server's watchdog, limits and trajectory timing follow it.
- ``/umr/ee_state`` (``PoseStamped``, ``frame_id`` "world": robosuite's world frame, the frame
  of the clouds) and ``/umr/gripper_state`` (finger closure, 0 open ... 1 closed);
- ``/umr/episode_status`` (``std_msgs/msg/String``, JSON: seed, step, reward, success now,
  succeeded at any step so far, done, the objects' start positions, the task's instruction,
  the episode's ``progress`` so far (``scene``: ``closest_m``, ``grasped``, ``lifted_m``,
  ``held_now``, ``rise_m``, ``closed_at_m``; ``over_target_m`` and ``released_at_m`` for Stack-on-target),
  and the ``start_id`` and ``error`` of the last ``/umr/episode_start``);
- with ``--cameras``, every K steps ``/umr/points`` (``PointCloud2``: x y z float32 + rgb packed
  in a float32, world frame, the shared episodes' crop and resampling).

Executes what the gate passes:
- ``/umr/ee_trajectory``: the target pose interpolated along the points (linear in position,
  slerp in rotation) at the current simulated time; ``header.stamp`` zero means "from receipt",
  otherwise the stamp (simulated time) is the start; past the end it holds the last point. An
  **empty** trajectory means stop: hold the pose the hand has now.
- ``/umr/gripper_trajectory``: the gripper command at the current time (the last point at or
  before it: the command is a set point, not a path).
- ``/umr/teleop_target``: the gate's rate-limited stream of poses; the latest is the target.
- ``/umr/estop_state`` true: hold, and ignore commands until it is false again.
- ``/umr/episode_seed`` (``std_msgs/msg/UInt32``): a new episode whose initial state that seed
  fixes.
- ``/umr/episode_start`` (``std_msgs/msg/String``, JSON ``{"id", "seed", "object_moves":
  [{"centroid_m", "world_from_world"}]}``): the same with objects moved as a DES variant moved
  them (``scene``); a move that names no object leaves the plain seeded episode and reports
  why in ``error``.

The end-effector is driven by OSC_POSE's absolute-input mode in the world frame (``scene``): the
interpolated target pose is the controller's goal, no delta conversion and no clipping to the
delta mode's 5 cm per step.
"""

import base64
import json
import sys
import threading
import time
from urllib.parse import urlparse

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from .scene import CONTROL_FREQ_HZ, Scene, SceneError, pose_matrix

FRAME_ID = "world"


class CommandError(Exception):
    """A command that cannot be executed (the gate should have refused it)."""


def stamp(seconds):
    """ROS 2 time: whole seconds and nanoseconds in 0 .. 1e9 (rounded as one integer, so
    5.9999999999 s is 6 s and not 5)."""
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def seconds_of(time_msg):
    if not isinstance(time_msg, dict):
        return 0.0
    sec = time_msg.get("sec", time_msg.get("secs", 0))
    nanosec = time_msg.get("nanosec", time_msg.get("nsecs", 0))
    return float(sec) + float(nanosec) * 1e-9


def pose_of(position, orientation):
    p = [position["x"], position["y"], position["z"]]
    q = [orientation["x"], orientation["y"], orientation["z"], orientation["w"]]
    return pose_matrix(p, Rotation.from_quat(q))


def pose_msg(pose):
    x, y, z, w = Rotation.from_matrix(pose[:3, :3]).as_quat()
    p = pose[:3, 3]
    return {
        "position": {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])},
        "orientation": {"x": float(x), "y": float(y), "z": float(z), "w": float(w)},
    }


class PosePlan:
    """A trajectory of poses at absolute simulated times."""

    def __init__(self, times_s, poses):
        self.times_s = np.asarray(times_s, dtype=float)
        self.poses = poses
        if len(poses) > 1:
            if np.any(np.diff(self.times_s) <= 0):
                raise CommandError("trajectory times do not increase")
            self.slerps = [
                Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))
                for a, b in zip(poses[:-1], poses[1:])
            ]

    @classmethod
    def from_msg(cls, msg, now_s):
        start = seconds_of(msg.get("header", {}).get("stamp")) or now_s
        times, poses = [], []
        for i, point in enumerate(msg.get("points", [])):
            transforms = point.get("transforms", [])
            if len(transforms) != 1:
                raise CommandError(f"points[{i}] has {len(transforms)} transforms, not 1")
            t = transforms[0]
            poses.append(pose_of(t["translation"], t["rotation"]))
            times.append(start + seconds_of(point.get("time_from_start")))
        return cls(times, poses)

    def end_s(self):
        return float(self.times_s[-1])

    def at(self, t_s):
        if t_s <= self.times_s[0] or len(self.poses) == 1:
            return self.poses[0]
        if t_s >= self.times_s[-1]:
            return self.poses[-1]
        i = int(np.searchsorted(self.times_s, t_s) - 1)
        t0, t1 = self.times_s[i], self.times_s[i + 1]
        s = (t_s - t0) / (t1 - t0)
        a, b = self.poses[i], self.poses[i + 1]
        position = a[:3, 3] + s * (b[:3, 3] - a[:3, 3])
        return pose_matrix(position, self.slerps[i]([s])[0])


class GripperPlan:
    """Gripper set points at absolute simulated times."""

    def __init__(self, times_s, positions):
        self.times_s = np.asarray(times_s, dtype=float)
        self.positions = np.asarray(positions, dtype=float)

    @classmethod
    def from_msg(cls, msg, now_s):
        start = seconds_of(msg.get("header", {}).get("stamp")) or now_s
        times, positions = [], []
        for point in msg.get("points", []):
            times.append(start + seconds_of(point.get("time_from_start")))
            positions.append(float(point["positions"][0]))
        return cls(times, positions)

    def at(self, t_s):
        i = int(np.searchsorted(self.times_s, t_s, side="right") - 1)
        return float(self.positions[max(i, 0)])


def point_cloud2(points, colors, t_s):
    """A ``sensor_msgs/msg/PointCloud2`` in the world frame: x y z float32 and rgb packed."""
    n = len(points)
    rgb = (
        (colors[:, 0].astype(np.uint32) << 16)
        | (colors[:, 1].astype(np.uint32) << 8)
        | colors[:, 2].astype(np.uint32)
    )
    data = np.zeros(n, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("rgb", "<u4")])
    data["x"], data["y"], data["z"] = points[:, 0], points[:, 1], points[:, 2]
    data["rgb"] = rgb
    field = lambda name, offset: {"name": name, "offset": offset, "datatype": 7, "count": 1}
    return {
        "header": {"stamp": stamp(t_s), "frame_id": FRAME_ID},
        "height": 1,
        "width": n,
        "fields": [field("x", 0), field("y", 4), field("z", 8), field("rgb", 12)],
        "is_bigendian": False,
        "point_step": 16,
        "row_step": 16 * n,
        "data": base64.b64encode(data.tobytes()).decode("ascii"),
        "is_dense": True,
    }


class RobotSide:
    """The simulated robot and what it was told (callbacks arrive on roslibpy's thread)."""

    def __init__(self, scene, seed, half_range_m, max_steps):
        self.scene = scene
        self.lock = threading.Lock()
        self.sim_time_s = 0.0
        self.half_range_m = half_range_m
        self.max_steps = max_steps
        self.pending_start = None
        self.start_id = None
        self.start_error = None
        self.estopped = False
        self.errors = []
        self.episodes = 0
        self._new_episode(seed)

    def _new_episode(self, seed, object_moves=(), start_id=None):
        self.start_id, self.start_error = start_id, None
        try:
            self.scene.reset(seed, self.half_range_m, object_moves)
        except SceneError as error:
            self.start_error = str(error)
            self.scene.reset(seed, self.half_range_m)
        self.target = self.scene.world_from_ee()
        self.gripper_command = 0.0
        self.ee_plan = None
        self.gripper_plan = None
        self.teleop = None
        self.succeeded = False
        self.episodes += 1

    # --- what arrives --------------------------------------------------------------------
    def on_ee_trajectory(self, msg):
        with self.lock:
            if not msg.get("points"):
                # Stop: hold the pose the hand has now.
                self.ee_plan = None
                self.gripper_plan = None
                self.teleop = None
                self.target = self.scene.world_from_ee()
                return
            if self.estopped:
                return
            try:
                self.ee_plan = PosePlan.from_msg(msg, self.sim_time_s)
                self.teleop = None
            except (CommandError, KeyError, TypeError, ValueError) as error:
                self.errors.append(f"/umr/ee_trajectory: {error}")

    def on_gripper_trajectory(self, msg):
        with self.lock:
            if self.estopped or not msg.get("points"):
                return
            try:
                self.gripper_plan = GripperPlan.from_msg(msg, self.sim_time_s)
            except (KeyError, TypeError, ValueError, IndexError) as error:
                self.errors.append(f"/umr/gripper_trajectory: {error}")

    def on_teleop(self, msg):
        with self.lock:
            if self.estopped:
                return
            try:
                self.teleop = pose_of(msg["pose"]["position"], msg["pose"]["orientation"])
                self.ee_plan = None
            except (KeyError, TypeError, ValueError) as error:
                self.errors.append(f"/umr/teleop_target: {error}")

    def on_estop(self, msg):
        with self.lock:
            self.estopped = bool(msg.get("data"))
            if self.estopped:
                self.ee_plan = self.gripper_plan = self.teleop = None
                self.target = self.scene.world_from_ee()

    def on_seed(self, msg):
        with self.lock:
            try:
                self.pending_start = (int(msg["data"]), (), None)
            except (KeyError, TypeError, ValueError) as error:
                self.errors.append(f"/umr/episode_seed: {error!r}")

    def on_start(self, msg):
        with self.lock:
            try:
                start = json.loads(msg["data"])
                moves = start.get("object_moves", [])
                if not isinstance(moves, list):
                    raise ValueError("object_moves is not a list")
                self.pending_start = (int(start["seed"]), moves, start.get("id"))
            except (KeyError, TypeError, ValueError, AttributeError) as error:
                self.errors.append(f"/umr/episode_start: {error!r}")

    # --- one control step ----------------------------------------------------------------
    def step(self):
        """Advance the simulation one control period; returns the messages to publish."""
        with self.lock:
            if self.pending_start is not None:
                start, self.pending_start = self.pending_start, None
                self._new_episode(*start)
            now = self.sim_time_s
            if self.ee_plan is not None:
                self.target = self.ee_plan.at(now)
                if now >= self.ee_plan.end_s():
                    self.ee_plan = None
            elif self.teleop is not None:
                self.target = self.teleop
            if self.gripper_plan is not None:
                self.gripper_command = self.gripper_plan.at(now)
            target, gripper = self.target, self.gripper_command
        self.scene.step(target, gripper)
        with self.lock:
            self.sim_time_s += 1.0 / CONTROL_FREQ_HZ
            success = self.scene.success()
            self.succeeded = self.succeeded or success
            return self.sim_time_s, success

    def idle(self):
        """No trajectory or teleoperation under way."""
        with self.lock:
            return self.ee_plan is None and self.teleop is None

    def status(self, success):
        scene = self.scene
        return {
            "seed": scene.seed,
            "step": scene.steps,
            "reward": scene.reward,
            "success": success,
            "succeeded": self.succeeded,
            "done": self.succeeded or scene.steps >= self.max_steps,
            "object_start_m": [float(v) for v in scene.start_positions[0]],
            "objects_start_m": [[float(v) for v in p] for p in scene.start_positions],
            "progress": dict(scene.progress or {}),
            "instruction": scene.instruction,
            "start_id": self.start_id,
            "error": self.start_error,
        }


def connect(url, token):
    parsed = urlparse(url)
    if parsed.scheme not in ("ws", "wss") or not parsed.hostname:
        raise ValueError(f"--url {url!r} is not a ws:// or wss:// address")
    import roslibpy

    ros = roslibpy.Ros(
        host=parsed.hostname,
        port=parsed.port or (443 if parsed.scheme == "wss" else 80),
        is_secure=parsed.scheme == "wss",
    )
    if token:
        ros.authenticate(token, "", "", "", 0, "", 0)

    def report_status(message):
        print(f"umr robot says ({message.get('level')}): {message.get('msg')}", file=sys.stderr)

    # roslibpy 2.1 has no handler for the `status` op (it raises); refusals are worth reading.
    def listen_to_status(proto):
        proto._message_handlers["status"] = report_status
        return proto

    ros.factory.on_ready(listen_to_status)
    ros.run(timeout=10)
    if not ros.is_connected:
        raise ConnectionError(f"cannot connect to {url}")
    return ros


def main(args):
    import roslibpy

    scene = Scene(args.task, cameras=args.cameras, image_size=args.image_size, points=args.points)
    robot = RobotSide(scene, args.seed, args.half_range_m, args.max_steps)
    ros = connect(args.url, args.token)
    topic = lambda name, kind: roslibpy.Topic(ros, name, kind, queue_length=10)
    clock = topic("/clock", "rosgraph_msgs/msg/Clock")
    ee_state = topic("/umr/ee_state", "geometry_msgs/msg/PoseStamped")
    gripper_state = topic("/umr/gripper_state", "std_msgs/msg/Float64")
    status = topic("/umr/episode_status", "std_msgs/msg/String")
    points = topic("/umr/points", "sensor_msgs/msg/PointCloud2")
    for t in (clock, ee_state, gripper_state, status) + ((points,) if args.cameras else ()):
        t.advertise()
    topic("/umr/ee_trajectory", "trajectory_msgs/msg/MultiDOFJointTrajectory").subscribe(
        robot.on_ee_trajectory
    )
    topic("/umr/gripper_trajectory", "trajectory_msgs/msg/JointTrajectory").subscribe(
        robot.on_gripper_trajectory
    )
    topic("/umr/teleop_target", "geometry_msgs/msg/PoseStamped").subscribe(robot.on_teleop)
    topic("/umr/estop_state", "std_msgs/msg/Bool").subscribe(robot.on_estop)
    topic("/umr/episode_seed", "std_msgs/msg/UInt32").subscribe(robot.on_seed)
    topic("/umr/episode_start", "std_msgs/msg/String").subscribe(robot.on_start)
    cloud_rng = np.random.default_rng([args.seed, 2])
    period_s = 1.0 / CONTROL_FREQ_HZ
    deadline = time.monotonic()
    steps = 0
    last_done = None
    print(json.dumps({"robot": "ready", "task": args.task, "seed": args.seed}), flush=True)
    try:
        while ros.is_connected:
            sim_time_s, success = robot.step()
            steps += 1
            state = robot.status(success)
            clock.publish(roslibpy.Message({"clock": stamp(sim_time_s)}))
            header = {"stamp": stamp(sim_time_s), "frame_id": FRAME_ID}
            ee_state.publish(
                roslibpy.Message({"header": header, "pose": pose_msg(scene.world_from_ee())})
            )
            gripper_state.publish(roslibpy.Message({"data": scene.gripper_state()}))
            status.publish(roslibpy.Message({"data": json.dumps(state)}))
            if args.cameras and steps % args.points_every == 0:
                p, c, _ = scene.cloud(cloud_rng)
                points.publish(roslibpy.Message(point_cloud2(p, c, sim_time_s)))
            episode_key = (state["seed"], robot.episodes)
            if state["done"] and last_done != episode_key:
                last_done = episode_key
                print(json.dumps({"episode": state, "errors": robot.errors[-5:]}), flush=True)
            if args.exit_after_episode and state["done"] and robot.idle():
                break
            if not args.as_fast_as_possible:
                # Never faster than real time, not even to catch up after a slow step: the
                # driver beats on the wall clock, and the watchdog counts simulated time.
                deadline += period_s
                ahead_s = deadline - time.monotonic()
                if ahead_s > 0:
                    time.sleep(ahead_s)
                else:
                    deadline = time.monotonic()
    finally:
        ros.close()
        scene.close()
    return 0


def add_arguments(parser):
    parser.add_argument("--url", default="ws://127.0.0.1:9090")
    parser.add_argument("--token", default=None)
    parser.add_argument("--task", default="lift", choices=["lift", "stack", "stackon"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--half-range-m", type=float, default=None)
    parser.add_argument("--cameras", action="store_true")
    parser.add_argument("--points-every", type=int, default=4)
    parser.add_argument("--points", type=int, default=8192)
    parser.add_argument("--image-size", type=int, default=160)
    parser.add_argument("--max-steps", type=int, default=600)
    parser.add_argument("--as-fast-as-possible", action="store_true")
    parser.add_argument("--exit-after-episode", action="store_true")
