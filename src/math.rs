//! Small geometry helpers shared by every stage: f64 poses (glam `DVec3`/`DQuat`), URDF roll-pitch-yaw
//! conversions, and the bridge to rapier's f32 `Pose`.
//!
//! Planning and kinematics run in f64; rapier simulates in f32. Conversions live here and nowhere else.

pub use rapier3d::math::glamx::{DMat3, DQuat, DVec3};
use rapier3d::math::{Pose, Rotation, Vector};

/// A rigid transform in f64: `p_world = rotation * p_local + translation`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iso {
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl Default for Iso {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Iso {
    pub const IDENTITY: Iso = Iso { rotation: DQuat::IDENTITY, translation: DVec3::ZERO };

    pub fn new(translation: DVec3, rotation: DQuat) -> Self {
        Self { rotation, translation }
    }

    pub fn from_translation(t: DVec3) -> Self {
        Self { rotation: DQuat::IDENTITY, translation: t }
    }

    pub fn from_rotation(r: DQuat) -> Self {
        Self { rotation: r, translation: DVec3::ZERO }
    }

    /// URDF `<origin xyz rpy>`: fixed-axis roll, pitch, yaw, i.e. `R = Rz(yaw) * Ry(pitch) * Rx(roll)`.
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self { rotation: rpy_to_quat(rpy), translation: DVec3::from_array(xyz) }
    }

    pub fn mul(&self, other: &Iso) -> Iso {
        Iso {
            rotation: (self.rotation * other.rotation).normalize(),
            translation: self.rotation * other.translation + self.translation,
        }
    }

    pub fn inverse(&self) -> Iso {
        let r = self.rotation.conjugate();
        Iso { rotation: r, translation: -(r * self.translation) }
    }

    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    /// Converts to rapier's f32 pose.
    pub fn to_pose(&self) -> Pose {
        let t = self.translation.as_vec3();
        let q = self.rotation;
        Pose::from_parts(
            Vector::new(t.x, t.y, t.z),
            Rotation::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
        )
    }

    /// Converts from rapier's f32 pose.
    pub fn from_pose(p: &Pose) -> Iso {
        let r = p.rotation;
        Iso {
            rotation: DQuat::from_xyzw(r.x as f64, r.y as f64, r.z as f64, r.w as f64).normalize(),
            translation: DVec3::new(p.translation.x as f64, p.translation.y as f64, p.translation.z as f64),
        }
    }
}

impl std::ops::Mul for Iso {
    type Output = Iso;
    fn mul(self, rhs: Iso) -> Iso {
        Iso::mul(&self, &rhs)
    }
}

/// URDF fixed-axis roll-pitch-yaw to a quaternion: `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn rpy_to_quat(rpy: [f64; 3]) -> DQuat {
    let [r, p, y] = rpy;
    (DQuat::from_rotation_z(y) * DQuat::from_rotation_y(p) * DQuat::from_rotation_x(r)).normalize()
}

/// The yaw (rotation about +z) of a rotation, in (-pi, pi].
pub fn yaw_of(q: DQuat) -> f64 {
    let x = q * DVec3::X;
    x.y.atan2(x.x)
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = a % std::f64::consts::TAU;
    if a <= -std::f64::consts::PI {
        a += std::f64::consts::TAU;
    } else if a > std::f64::consts::PI {
        a -= std::f64::consts::TAU;
    }
    a
}

/// The rotation angle between two orientations (radians, in [0, pi]).
pub fn angle_between(a: DQuat, b: DQuat) -> f64 {
    let d = (a.conjugate() * b).normalize();
    2.0 * d.w.abs().min(1.0).acos()
}

/// Rotation vector (axis * angle) of `q`, with the shortest angle.
pub fn rotation_vector(q: DQuat) -> DVec3 {
    let q = if q.w < 0.0 { -q } else { q };
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s < 1e-12 {
        return v * 2.0;
    }
    let angle = 2.0 * s.atan2(q.w);
    v * (angle / s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rpy_matches_fixed_axis_convention() {
        // A pure yaw maps x to y.
        let q = rpy_to_quat([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        assert!((q * DVec3::X - DVec3::Y).length() < 1e-12);
        // roll then pitch (fixed axes): Ry(pi/2) * Rx(pi/2) applied to y gives x... check composition order.
        let q = rpy_to_quat([std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, 0.0]);
        let expect =
            DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2) * DQuat::from_rotation_x(std::f64::consts::FRAC_PI_2);
        assert!(angle_between(q, expect) < 1e-12);
    }

    #[test]
    fn inverse_round_trips() {
        let a = Iso::from_xyz_rpy([0.1, -0.2, 0.3], [0.3, -0.7, 1.1]);
        let p = DVec3::new(0.5, 0.25, -1.0);
        let back = a.inverse().transform_point(a.transform_point(p));
        assert!((back - p).length() < 1e-12);
        assert!((rotation_vector(a.rotation) - rotation_vector((a * a.inverse() * a).rotation)).length() < 1e-9);
    }

    #[test]
    fn wrap_is_in_range() {
        for k in -20..20 {
            let a = wrap_angle(k as f64 * 0.7);
            assert!(a > -std::f64::consts::PI - 1e-12 && a <= std::f64::consts::PI + 1e-12);
        }
    }
}
