//! Synthetic human hands made from a known parallel gripper: the 21 keypoints of a hand whose
//! thumb and index tips sit on the gripper's jaws (`width_m` apart along its y axis, about its
//! origin) and whose wrist lies back along its approach axis z, as the virtual-gripper rules
//! of `docs/episode-format.md` read them. Written here from the rules, independently of the
//! reader in `umr_core::episode::hand`.

use nalgebra::{Isometry3, Point3};

/// The keypoints, in the gripper's frame, of a hand pinching `width_m` wide (`OpenPose` order).
#[must_use]
pub fn hand_in_gripper(width_m: f64) -> [[f64; 3]; 21] {
    let w = width_m / 2.0;
    [
        // 0 wrist: back along −z, under the knuckles' centroid in x.
        [0.0175, 0.004, -0.15],
        // 1–4 thumb CMC, MCP, IP, tip.
        [0.01, -0.03, -0.11],
        [-0.01, -0.035, -0.07],
        [-0.012, -w - 0.006, -0.03],
        [0.0, -w, 0.0],
        // 5–8 index MCP, PIP, DIP, tip.
        [0.0, 0.02, -0.07],
        [-0.002, w + 0.008, -0.045],
        [-0.001, w + 0.004, -0.02],
        [0.0, w, 0.0],
        // 9–12 middle.
        [0.015, 0.005, -0.072],
        [0.02, 0.006, -0.045],
        [0.024, 0.006, -0.025],
        [0.027, 0.006, -0.008],
        // 13–16 ring.
        [0.025, -0.01, -0.07],
        [0.032, -0.011, -0.047],
        [0.036, -0.011, -0.03],
        [0.038, -0.011, -0.015],
        // 17–20 little.
        [0.03, -0.025, -0.065],
        [0.04, -0.027, -0.05],
        [0.044, -0.028, -0.038],
        [0.046, -0.028, -0.028],
    ]
}

/// [`hand_in_gripper`] placed in the world by `world_from_ee`.
#[must_use]
pub fn hand_in_world(world_from_ee: &Isometry3<f64>, width_m: f64) -> [[f64; 3]; 21] {
    hand_in_gripper(width_m).map(|p| {
        let q = world_from_ee * Point3::from(p);
        [q.x, q.y, q.z]
    })
}

/// Where each `OpenPose` keypoint goes in MANO's order (wrist; index, middle, little, ring and
/// thumb joints from the palm out; then the tips thumb, index, middle, ring, little).
pub const MANO_SLOT_OF_OPENPOSE: [usize; 21] = [
    0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20,
];

/// The same keypoints in MANO's order.
#[must_use]
pub fn to_mano_order(openpose: &[[f64; 3]; 21]) -> [[f64; 3]; 21] {
    let mut mano = [[0.0; 3]; 21];
    for (i, p) in openpose.iter().enumerate() {
        mano[MANO_SLOT_OF_OPENPOSE[i]] = *p;
    }
    mano
}
