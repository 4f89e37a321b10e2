"""A robosuite task as the robot link and the recorder use it.

- Tasks: ``lift`` (robosuite ``Lift``: the cube), ``stack`` (``Stack``: red cube A carried to a
  table spot, green cube B an untouched distractor) and ``stackon`` (``Stack``: A placed on B).
- Placement from a seed: after robosuite's reset, each cube is put at a position drawn uniformly
  in a square of half-width ``half_range_m`` around the table centre (default: robosuite's own
  ranges, 3 cm for Lift and 8 cm for Stack) and a yaw in [0, pi/2)
  (a cube is symmetric under quarter turns), the cubes at least 8 cm apart, by setting their free
  joints. The robot starts at its nominal joint configuration (no initialisation noise) and the
  cubes' sizes are drawn once from a fixed seed, so a seed fixes the whole initial state.
- Control: OSC_POSE in its **absolute-input mode in the world frame**: each control step takes the
  target pose of the grip site (``gripper0_right_grip_site``) as position and rotation vector, and
  the gripper as -1 open ... +1 closed. ``world_from_ee`` is the same site's pose, so a recorded
  pose replayed is the same command.
- Cameras (optional): the agentview RGB-D image (160 x 160 by default) back-projected to world
  points and cropped and resampled as the shared episodes (``cloud``), with per-point instance
  labels from the render's geom ids: 0 table and background, 1.. the task's objects in order,
  then the arm, the mount and the gripper.
- Object moves (``reset(..., object_moves)``): after the seeded placement, a rigid motion
  ``world_from_world`` (4 x 4) applied to the object nearest to a point, as a DES variant moves
  an object it found at that centroid (``H'_obj H_obj^-1``, paper eq. 13). The simulator keeps
  the object on the table: the motion's yaw about the vertical and its horizontal translation are
  applied, its height kept.
- Progress (``progress``): how far an episode got toward the task with the object it carries
  (the task's first), kept over the control steps since the reset: the closest the grip site came
  to the object's centre, whether the fingers ever grasped it (robosuite's own check: both finger
  pads touching it) and the most it rose above its start, with the same two at the latest step
  (``held_now``, ``rise_m``: where a grasp that rose a little and fell back reads apart from one
  that never rose); and where the gripper first closed
  (``closed_at_m``: the grip site minus the object's centre, world frame, at the first control
  step whose command closes it; ``None`` until then). For a task with a target (``stackon``:
  A onto B) also ``over_target_m``: the least horizontal distance of the carried object's centre
  from the target's over the steps in which its bottom was above the target's top (``None``
  until it first was) and ``released_at_m``: the carried object's centre minus the target's
  centre (world frame) at the latest let-go, a control step whose command opens the gripper
  after a step whose command closed it while the fingers held the object (``None`` until the
  first), so where a policy last let go, after any re-grasps, can be set against where the
  target is. A failed episode's progress tells a policy that never reached the object from one
  that closed beside it, dropped it, or carried it but not over the target.
"""

import numpy as np
from scipy.spatial.transform import Rotation

from . import cloud

CONTROL_FREQ_HZ = 20
CAMERA = "agentview"
MIN_CUBE_SEPARATION_M = 0.08
# A move names its object by a point within this horizontal distance of the object's centre (a
# centroid of the visible points lies within a cube's half-diagonal of it).
MOVE_MATCH_RADIUS_M = 0.05

TASKS = {
    "lift": {
        "env": "Lift",
        "objects": ["cube"],
        "instruction": "pick up the cube and place it on the table",
        # robosuite's own Lift placement range.
        "half_range_m": 0.03,
    },
    "stack": {
        "env": "Stack",
        "objects": ["cubeA", "cubeB"],
        "instruction": "pick up the red cube and place it on the table",
        "half_range_m": 0.08,
    },
    "stackon": {
        "env": "Stack",
        "objects": ["cubeA", "cubeB"],
        "instruction": "pick up the red cube and place it on the green cube",
        "half_range_m": 0.08,
        # The carried object goes onto this one (an index into "objects").
        "target": 1,
    },
}


class SceneError(Exception):
    """A scene that cannot be made or set as asked."""


def pose_matrix(position, rotation):
    """A 4 x 4 homogeneous pose from a position and a scipy Rotation."""
    pose = np.eye(4)
    pose[:3, :3] = rotation.as_matrix()
    pose[:3, 3] = position
    return pose


class Scene:
    """One robosuite environment (see the module docs)."""

    def __init__(self, task, cameras=True, image_size=160, points=8192):
        if task not in TASKS:
            raise SceneError(f"unknown task {task!r}: one of {', '.join(TASKS)}")
        import robosuite
        from robosuite import macros
        from robosuite.controllers import load_composite_controller_config

        macros.IMAGE_CONVENTION = "opencv"
        self.task = task
        self.spec = TASKS[task]
        self.cameras = cameras
        self.image_size = image_size
        self.points = points
        config = load_composite_controller_config(robot="Panda")
        arm = config["body_parts"]["right"]
        arm["input_type"] = "absolute"
        arm["input_ref_frame"] = "world"
        self.env = robosuite.make(
            self.spec["env"],
            robots="Panda",
            controller_configs=config,
            has_renderer=False,
            has_offscreen_renderer=cameras,
            # The camera is rendered only when a cloud is asked for (`cloud`), not at every
            # control step as robosuite's camera observations would be.
            use_camera_obs=False,
            control_freq=CONTROL_FREQ_HZ,
            initialization_noise=None,
            hard_reset=False,
            horizon=100_000,
            ignore_done=True,
            # robosuite draws the cubes' sizes from its generator when it builds the model
            # (once: no hard resets); seeded, every scene of a task has the same cubes.
            seed=0,
        )
        self.obs = None
        self.seed = None
        self.steps = 0
        self.reward = 0.0
        self.progress = None
        # Whether the last step commanded the gripper closed with the object held.
        self._holding = False
        self._geom_labels = None

    # --- state -------------------------------------------------------------------------
    @property
    def instruction(self):
        return self.spec["instruction"]

    def world_from_ee(self):
        """The grip site's pose, 4 x 4."""
        position = self.obs["robot0_eef_pos"]
        rotation = Rotation.from_quat(self.obs["robot0_eef_quat_site"])
        return pose_matrix(position, rotation)

    def gripper_state(self):
        """The fingers' closure: 0 open ... 1 closed (Panda fingers open 4 cm each)."""
        q = self.obs["robot0_gripper_qpos"]
        opening_m = float(abs(q[0]) + abs(q[1]))
        return float(np.clip(1.0 - opening_m / 0.08, 0.0, 1.0))

    def object_pose(self, index=0):
        """``world_from_object`` of the task's object ``index`` (its main body)."""
        sim = self.env.sim
        body = sim.model.body_name2id(f"{self.spec['objects'][index]}_main")
        position = np.array(sim.data.body_xpos[body])
        w, x, y, z = sim.data.body_xquat[body]
        return pose_matrix(position, Rotation.from_quat([x, y, z, w]))

    def object_half_size_m(self, index=0):
        obj = getattr(self.env, self.spec["objects"][index])
        return float(obj.size[2])

    def success(self):
        """The task's own check now: Lift's cube 4 cm above the table; Stack's A resting on B
        (``stackon``); for ``stack``, A back on the table at least 10 cm from where it started,
        not held, B untouched."""
        if self.task == "stack":
            a = self.object_pose(0)[:3, 3]
            b = self.object_pose(1)[:3, 3]
            table_z = self.env.model.mujoco_arena.table_offset[2]
            resting = abs(a[2] - table_z - self.object_half_size_m(0)) < 0.01
            moved = np.linalg.norm(a[:2] - self.start_positions[0][:2]) > 0.10
            b_still = np.linalg.norm(b - self.start_positions[1]) < 0.01
            return bool(resting and moved and b_still and self.gripper_state() < 0.5)
        return bool(self.env._check_success())

    # --- episodes ----------------------------------------------------------------------
    def reset(self, seed, half_range_m=None, object_moves=()):
        """A new episode whose initial state the seed fixes (and the placement range: the
        task's default, robosuite's own, when ``None``), then ``object_moves`` applied (see the
        module docs). A move that names no object raises ``SceneError`` before anything moves."""
        if half_range_m is None:
            half_range_m = self.spec["half_range_m"]
        if half_range_m < 0 or half_range_m > 0.25:
            raise SceneError(f"half_range_m {half_range_m} is outside 0 ... 0.25 m")
        self.progress = None
        self._holding = False
        np.random.seed(seed % 2**32)
        self.env.reset()
        rng = np.random.default_rng(seed)
        sim = self.env.sim
        table_z = self.env.model.mujoco_arena.table_offset[2]
        placed = []
        for index, name in enumerate(self.spec["objects"]):
            for _ in range(1000):
                xy = rng.uniform(-half_range_m, half_range_m, size=2)
                if all(np.linalg.norm(xy - p) >= MIN_CUBE_SEPARATION_M for p in placed):
                    break
            else:
                raise SceneError(
                    f"cannot place {len(self.spec['objects'])} cubes "
                    f"{MIN_CUBE_SEPARATION_M} m apart within +-{half_range_m} m"
                )
            placed.append(xy)
            yaw = rng.uniform(0.0, np.pi / 2)
            x, y, z, w = Rotation.from_euler("z", yaw).as_quat()
            z_m = table_z + self.object_half_size_m(index) + 0.001
            obj = getattr(self.env, name)
            sim.data.set_joint_qpos(obj.joints[0], np.array([xy[0], xy[1], z_m, w, x, y, z]))
        sim.forward()
        self._move_objects(object_moves)
        self.start_positions = [self.object_pose(i)[:3, 3] for i in range(len(placed))]
        self.seed = seed
        self.steps = 0
        self.reward = 0.0
        # Let the cubes settle with the arm holding still, then observe.
        self.obs = self.env._get_observations(force_update=True)
        hold = self.world_from_ee()
        for _ in range(3):
            self.step(hold, 0.0)
        self.steps = 0
        self.start_positions = [self.object_pose(i)[:3, 3] for i in range(len(placed))]
        self.progress = {
            "closest_m": float("inf"),
            "grasped": False,
            "lifted_m": 0.0,
            "held_now": False,
            "rise_m": 0.0,
            "closed_at_m": None,
        }
        if "target" in self.spec:
            self.progress["over_target_m"] = None
            self.progress["released_at_m"] = None
        self._track_progress()
        return self.obs

    def _track_progress(self):
        """Fold this step into ``progress`` (see the module docs); whether the fingers hold
        the carried object now."""
        if self.progress is None:
            return False
        carried = self.object_pose(0)[:3, 3]
        grip = np.asarray(self.obs["robot0_eef_pos"], dtype=float)
        env = self.env
        obj = getattr(env, self.spec["objects"][0])
        progress = self.progress
        progress["closest_m"] = min(progress["closest_m"], float(np.linalg.norm(grip - carried)))
        held = bool(env._check_grasp(gripper=env.robots[0].gripper, object_geoms=obj))
        progress["grasped"] = progress["grasped"] or held
        rise_m = float(carried[2] - self.start_positions[0][2])
        progress["lifted_m"] = max(progress["lifted_m"], rise_m)
        progress["held_now"] = held
        progress["rise_m"] = rise_m
        target = self.spec.get("target")
        if target is not None:
            on = self.object_pose(target)[:3, 3]
            carried_bottom_z = carried[2] - self.object_half_size_m(0)
            if carried_bottom_z > on[2] + self.object_half_size_m(target):
                apart_m = float(np.linalg.norm(carried[:2] - on[:2]))
                best = progress["over_target_m"]
                progress["over_target_m"] = apart_m if best is None else min(best, apart_m)
        return held

    def _move_objects(self, object_moves):
        sim = self.env.sim
        names = self.spec["objects"]
        planned = {}
        for i, move in enumerate(object_moves):
            try:
                centroid = np.asarray(move["centroid_m"], dtype=float)
                motion = np.asarray(move["world_from_world"], dtype=float)
            except (KeyError, TypeError, ValueError) as error:
                raise SceneError(f"object_moves[{i}]: {error!r}") from error
            if centroid.shape != (3,) or not np.all(np.isfinite(centroid)):
                raise SceneError(f"object_moves[{i}].centroid_m is not 3 finite numbers")
            if motion.shape != (4, 4) or not np.all(np.isfinite(motion)):
                raise SceneError(f"object_moves[{i}].world_from_world is not a finite 4 x 4")
            rotation = motion[:3, :3]
            if np.abs(rotation @ rotation.T - np.eye(3)).max() > 1e-3:
                raise SceneError(f"object_moves[{i}].world_from_world is not a rigid motion")
            poses = [self.object_pose(j) for j in range(len(names))]
            gaps = [float(np.linalg.norm(p[:2, 3] - centroid[:2])) for p in poses]
            j = int(np.argmin(gaps))
            if gaps[j] > MOVE_MATCH_RADIUS_M:
                where = ", ".join(
                    f"{name} at {np.round(p[:3, 3], 3).tolist()}" for name, p in zip(names, poses)
                )
                raise SceneError(
                    f"object_moves[{i}]: no object within {MOVE_MATCH_RADIUS_M} m of "
                    f"{np.round(centroid, 3).tolist()} ({where}): another seed or task?"
                )
            if j in planned:
                raise SceneError(f"object_moves[{i}] moves {names[j]} a second time")
            yaw = np.arctan2(rotation[1, 0], rotation[0, 0])
            moved = motion @ poses[j]
            position = np.array([moved[0, 3], moved[1, 3], poses[j][2, 3]])
            turned = Rotation.from_euler("z", yaw) * Rotation.from_matrix(poses[j][:3, :3])
            planned[j] = (position, turned)
        for j, (position, turned) in planned.items():
            x, y, z, w = turned.as_quat()
            obj = getattr(self.env, names[j])
            sim.data.set_joint_qpos(obj.joints[0], np.concatenate([position, [w, x, y, z]]))
        sim.forward()

    def step(self, world_from_ee_target, gripper_command):
        """One control step toward a target pose (4 x 4) with the gripper command 0 ... 1."""
        target = np.asarray(world_from_ee_target, dtype=float)
        if target.shape != (4, 4) or not np.all(np.isfinite(target)):
            raise SceneError("the target pose is not a finite 4 x 4 matrix")
        rotvec = Rotation.from_matrix(target[:3, :3]).as_rotvec()
        grip = 2.0 * float(np.clip(gripper_command, 0.0, 1.0)) - 1.0
        if grip > 0.0 and self.progress is not None and self.progress["closed_at_m"] is None:
            grip_m = np.asarray(self.obs["robot0_eef_pos"], dtype=float)
            offset_m = grip_m - self.object_pose(0)[:3, 3]
            self.progress["closed_at_m"] = [float(v) for v in offset_m]
        target_index = self.spec.get("target")
        if grip <= 0.0 and target_index is not None and self._holding:
            offset_m = self.object_pose(0)[:3, 3] - self.object_pose(target_index)[:3, 3]
            self.progress["released_at_m"] = [float(v) for v in offset_m]
        action = np.concatenate([target[:3, 3], rotvec, [grip]])
        self.obs, reward, _, _ = self.env.step(action)
        self.reward = float(reward)
        self.steps += 1
        held = self._track_progress()
        # Whether this step commanded the gripper closed with the fingers holding the object:
        # the next opening command is a let-go.
        self._holding = grip > 0.0 and held
        return self.obs

    # --- the camera --------------------------------------------------------------------
    def _labels_of_geoms(self):
        if self._geom_labels is None:
            model = self.env.sim.model
            objects = [f"{name}_" for name in self.spec["objects"]]
            parts = ["robot0_", "mount0_", "gripper0_"]
            labels = np.zeros(model.ngeom + 1, dtype=np.int32)
            for geom in range(model.ngeom):
                body = model.body_id2name(model.geom_bodyid[geom]) or ""
                for i, prefix in enumerate(objects + parts):
                    if body.startswith(prefix):
                        labels[geom] = i + 1
                        break
            self._geom_labels = labels
        return self._geom_labels

    def camera(self):
        """K (3 x 3) and ``world_from_camera`` (4 x 4, OpenCV axes) of the agentview camera."""
        from robosuite.utils import camera_utils

        sim = self.env.sim
        size = self.image_size
        intrinsics = camera_utils.get_camera_intrinsic_matrix(sim, CAMERA, size, size)
        world_from_camera = camera_utils.get_camera_extrinsic_matrix(sim, CAMERA)
        return intrinsics, world_from_camera

    def cloud(self, rng):
        """This frame's cloud: points (N, 3) float32, colours (N, 3) uint8, labels (N,) int32."""
        if not self.cameras:
            raise SceneError("the scene was made without cameras")
        from robosuite.utils import camera_utils

        sim, size = self.env.sim, self.image_size
        # MuJoCo renders bottom row first; flipped to OpenCV's top-down rows, as robosuite's
        # camera observations are with IMAGE_CONVENTION "opencv".
        rgb, depth = sim.render(camera_name=CAMERA, width=size, height=size, depth=True)
        segmentation = sim.render(
            camera_name=CAMERA, width=size, height=size, depth=False, segmentation=True
        )
        rgb, depth = rgb[::-1], depth[::-1]
        geoms = segmentation[::-1, :, 1].astype(np.int64)
        depth = camera_utils.get_real_depth_map(sim, depth)
        table = self._labels_of_geoms()
        labels = np.where(geoms >= 0, table[np.clip(geoms, 0, len(table) - 1)], 0)
        intrinsics, world_from_camera = self.camera()
        return cloud.frame_cloud(depth, rgb, labels, intrinsics, world_from_camera, self.points, rng)

    def close(self):
        self.env.close()
