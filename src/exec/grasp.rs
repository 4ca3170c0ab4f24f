//! Where the hand goes: grasps of a box (top-down and from each side, fingers across a side narrow enough for
//! the gripper), the handle grasp of a drawer, and placements of a carried box in a place. Everything is a TCP
//! pose in the world; the hand frame's z axis is the approach direction and its y axis the fingers' axis.

use crate::math::{DMat3, DQuat, DVec3, Iso};

/// Widest side the Franka Hand closes on, with room to spare (m): the fingers open to 2 x 0.04.
pub const MAX_GRASP_WIDTH: f64 = 0.072;
/// How far the pre-grasp stands back along the approach (m).
pub const PREGRASP: f64 = 0.10;

/// A grasp: the TCP pose, the approach direction (the hand's z), the finger opening per finger that clears
/// the box, and the box width between the fingers.
#[derive(Clone, Debug)]
pub struct Grasp {
    pub tcp: Iso,
    pub approach: DVec3,
    pub width: f64,
    pub kind: &'static str,
}

impl Grasp {
    /// The pre-grasp: backed out along the approach.
    pub fn pregrasp(&self, distance: f64) -> Iso {
        Iso::new(self.tcp.translation - self.approach * distance, self.tcp.rotation)
    }
}

/// The hand orientation with approach `z` and fingers along `y` (orthonormalised).
pub fn hand_rotation(approach: DVec3, fingers: DVec3) -> DQuat {
    let z = approach.normalize();
    let y = (fingers - z * fingers.dot(z)).normalize();
    let x = y.cross(z);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// Grasps of a box of `size` at `pose` resting on a surface at height `support`.
///
/// Top grasps take the box 1.5 cm below its top; side grasps come in horizontally through a face, 1.2 cm deep,
/// high enough that the hand clears the support and low enough that the finger pads are on the box.
pub fn box_grasps(pose: &Iso, size: [f64; 3], support: f64) -> Vec<Grasp> {
    let axes = [pose.rotation * DVec3::X, pose.rotation * DVec3::Y, pose.rotation * DVec3::Z];
    // The box axis closest to vertical is "up".
    let (ui, _) =
        axes.iter().enumerate().map(|(i, a)| (i, a.z.abs())).fold((0, -1.0), |b, x| if x.1 > b.1 { x } else { b });
    let up = if axes[ui].z >= 0.0 { axes[ui] } else { -axes[ui] };
    let half: Vec<f64> = size.iter().map(|s| s / 2.0).collect();
    let horiz: Vec<usize> = (0..3).filter(|i| *i != ui).collect();
    let c = pose.translation;
    let top = c + up * half[ui];
    let mut out = Vec::new();
    // Top-down, fingers across each narrow horizontal side, both finger directions.
    for &f in &horiz {
        if size[f] <= MAX_GRASP_WIDTH {
            for s in [1.0, -1.0] {
                out.push(Grasp {
                    tcp: Iso::new(top - up * 0.015, hand_rotation(-up, axes[f] * s)),
                    approach: -up,
                    width: size[f],
                    kind: "top",
                });
            }
        }
    }
    // From the side: through the face of axis `a`, fingers across axis `f`.
    let height = size[ui];
    let lift = (height - 0.02).min(height.max(0.1) * 0.75).max(0.055).min(height - 0.012);
    let grip = (c - up * half[ui]).z.max(support) + lift;
    for &a in &horiz {
        let f = *horiz.iter().find(|x| **x != a).expect("two horizontal axes");
        if size[f] > MAX_GRASP_WIDTH {
            continue;
        }
        for s in [1.0, -1.0] {
            let outward = axes[a] * s;
            let approach = -outward;
            let face = c + outward * half[a];
            let p = DVec3::new(face.x, face.y, grip) + approach * 0.012;
            for fs in [1.0, -1.0] {
                out.push(Grasp {
                    tcp: Iso::new(p, hand_rotation(approach, axes[f] * fs)),
                    approach,
                    width: size[f],
                    kind: "side",
                });
            }
        }
    }
    out
}

/// Grasps of a drawer handle: the hand comes in against the slide axis (`axis` points out of the drawer), or
/// turned up to 40 degrees from it about the vertical, fingers vertical, closing on the horizontal bar.
pub fn handle_grasps(handle_center: DVec3, axis: DVec3, bar_height: f64) -> Vec<Grasp> {
    let mut out = Vec::new();
    for yaw in [0.0f64, 0.35, -0.35, 0.7, -0.7] {
        let approach = DQuat::from_rotation_z(yaw) * -axis.normalize();
        for f in [DVec3::Z, -DVec3::Z] {
            out.push(Grasp {
                tcp: Iso::new(handle_center, hand_rotation(approach, f)),
                approach,
                width: bar_height,
                kind: "handle",
            });
        }
    }
    out
}

/// Candidate resting poses of a box of `size`, currently oriented `current` (upright), on a rectangle at height
/// `top`: on a grid, turned about the vertical by 0, +-90 or 180 degrees from its current orientation, away
/// from the footprints of other objects (centre and half extents in the world xy). Central positions first.
pub fn placements(
    top: f64,
    min: [f64; 2],
    max: [f64; 2],
    size: [f64; 3],
    current: DQuat,
    others: &[([f64; 2], [f64; 2])],
) -> Vec<Iso> {
    let mut out = Vec::new();
    let n = 5;
    for dyaw in [0.0, std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2, std::f64::consts::PI] {
        let rot = (DQuat::from_rotation_z(dyaw) * current).normalize();
        let (lo, hi) = super::world::world_aabb(&crate::scene::ShapeSpec::Box(size), &Iso::from_rotation(rot));
        let (ex, ey, hz) = ((hi.x - lo.x) / 2.0, (hi.y - lo.y) / 2.0, -lo.z);
        let (x0, x1) = (min[0] + ex + 0.01, max[0] - ex - 0.01);
        let (y0, y1) = (min[1] + ey + 0.01, max[1] - ey - 0.01);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        for i in 0..n {
            for j in 0..n {
                let x = x0 + (x1 - x0) * (i as f64 + 0.5) / n as f64;
                let y = y0 + (y1 - y0) * (j as f64 + 0.5) / n as f64;
                let clear = others
                    .iter()
                    .all(|(c, e)| (x - c[0]).abs() > ex + e[0] + 0.03 || (y - c[1]).abs() > ey + e[1] + 0.03);
                if clear {
                    out.push(Iso::new(DVec3::new(x, y, top + hz + 0.003), rot));
                }
            }
        }
    }
    let cx = 0.5 * (min[0] + max[0]);
    let cy = 0.5 * (min[1] + max[1]);
    out.sort_by(|a, b| {
        let da = (a.translation.x - cx).powi(2) + (a.translation.y - cy).powi(2);
        let db = (b.translation.x - cx).powi(2) + (b.translation.y - cy).powi(2);
        da.total_cmp(&db)
    });
    out
}
