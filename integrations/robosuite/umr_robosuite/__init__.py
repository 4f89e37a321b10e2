"""robosuite behind UMR Studio's robot link.

- ``scene``: a robosuite task (Lift, Stack, Stack-on-target) with object placements drawn from a
  seed, the end-effector commanded by absolute target poses (OSC_POSE in its absolute-input mode,
  world frame), and the agentview RGB-D cloud cropped and resampled as the shared episodes are.
- ``cloud``: depth image to world points, crop, resampling.
- ``scripted``: pick-and-place waypoints timed by minimum-jerk segments within the robot link's
  default safety limits.
- ``episode_file``: the UMR episode NPZ and its ``.truth.npz``, written atomically.
- ``record``: scripted demonstrations recorded with one command.
- ``robot``: the robot-side rosbridge client (roslibpy) for ``umr robot --no-sim --use-sim-time``.
"""

import os

# Software OpenGL for the offscreen cameras; EGL gave blank images on machines without a GPU.
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
