"""A depth image to world-frame points, cropped and resampled as the shared episodes are.

A pixel (u column, v row) with metric depth d back-projects to ``camera_p = d K^-1 (u, v, 1)``
(OpenCV axes: x right, y down, z forward) and to ``world_p = world_from_camera camera_p``.
Points with z > 0.75 m and |x|, |y| < 0.6 m (the table workspace) are kept and resampled to a
fixed count with a seeded generator: without replacement when there are enough, with
replacement otherwise, so every frame has the same size.
"""

import numpy as np

CROP_MIN_Z_M = 0.75
CROP_HALF_XY_M = 0.6


def back_project(depth_m, intrinsics, world_from_camera):
    """(H, W) metric depth -> (H*W, 3) world points, row-major like the image."""
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w]
    pixels = np.stack([u.ravel(), v.ravel(), np.ones(h * w)], axis=0)
    rays = np.linalg.solve(intrinsics, pixels)
    camera_p = rays * depth_m.ravel()[None, :]
    world_p = world_from_camera[:3, :3] @ camera_p + world_from_camera[:3, 3:4]
    return world_p.T


def crop_mask(points):
    """Which points lie in the table workspace."""
    return (
        (points[:, 2] > CROP_MIN_Z_M)
        & (np.abs(points[:, 0]) < CROP_HALF_XY_M)
        & (np.abs(points[:, 1]) < CROP_HALF_XY_M)
        & np.all(np.isfinite(points), axis=1)
    )


def resample(count, n, rng):
    """Indices of ``n`` of ``count`` items: without replacement when count >= n."""
    if count == 0:
        raise ValueError("no point of the frame lies in the workspace crop")
    if count >= n:
        return np.sort(rng.choice(count, size=n, replace=False))
    return np.sort(rng.choice(count, size=n, replace=True))


def frame_cloud(depth_m, rgb, labels, intrinsics, world_from_camera, n, rng):
    """One frame's (points float32 (n,3), colors uint8 (n,3), labels int32 (n,))."""
    points = back_project(depth_m, intrinsics, world_from_camera)
    keep = crop_mask(points)
    points = points[keep]
    colors = rgb.reshape(-1, 3)[keep]
    labels = labels.reshape(-1)[keep]
    pick = resample(len(points), n, rng)
    return (
        points[pick].astype(np.float32),
        colors[pick].astype(np.uint8),
        labels[pick].astype(np.int32),
    )
