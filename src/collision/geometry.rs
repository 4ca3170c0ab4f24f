//! f32 geometry for the collision checker's hot path: rigid transforms (3x3 + translation on SIMD lanes),
//! obstacles (oriented boxes, cylinders, balls) and exact sphere-versus-obstacle overlap tests.

pub use rapier3d::math::glamx::{Mat3A, Vec3A};

use crate::math::Iso;

/// A rigid transform in f32: `p' = r * p + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Xf {
    pub r: Mat3A,
    pub t: Vec3A,
}

impl Xf {
    pub const IDENTITY: Xf = Xf { r: Mat3A::IDENTITY, t: Vec3A::ZERO };

    pub fn from_iso(p: &Iso) -> Xf {
        let m = rapier3d::math::glamx::DMat3::from_quat(p.rotation);
        Xf { r: Mat3A::from(m.as_mat3()), t: Vec3A::from(p.translation.as_vec3()) }
    }

    #[inline]
    pub fn mul(&self, o: &Xf) -> Xf {
        Xf { r: self.r * o.r, t: self.r * o.t + self.t }
    }

    #[inline]
    pub fn apply(&self, p: Vec3A) -> Vec3A {
        self.r * p + self.t
    }

    pub fn inverse(&self) -> Xf {
        let rt = self.r.transpose();
        Xf { r: rt, t: -(rt * self.t) }
    }

    /// This transform with rotation entries within [`SNAP`] of 0 or of +-1 made exactly that (a URDF's
    /// quarter turns come out of the f64 quaternion as 6e-17 and 1 - 1e-16, which no f32 product can tell
    /// from 0 and 1), so that [`Form::of`] sees the quarter turns they are.
    pub fn snapped(&self) -> Xf {
        let s = |x: f32| {
            if x.abs() <= SNAP {
                0.0
            } else if (x.abs() - 1.0).abs() <= SNAP {
                x.signum()
            } else {
                x
            }
        };
        let snap = |v: Vec3A| Vec3A::new(s(v.x), s(v.y), s(v.z));
        Xf { r: Mat3A::from_cols(snap(self.r.x_axis), snap(self.r.y_axis), snap(self.r.z_axis)), t: self.t }
    }

    /// [`Xf::mul`] by `o`, whose rotation has the form `form` ([`Form::of`]): where it is a quarter turn about
    /// x (or none), each column of the product is one of this rotation's, perhaps negated, with no products by
    /// 0 or 1 (the same values as `mul`, but for a zero's sign).
    #[inline(always)]
    pub fn mul_form(&self, o: &Xf, form: Form) -> Xf {
        let [c0, c1, c2] = [self.r.x_axis, self.r.y_axis, self.r.z_axis];
        let r = match form {
            Form::Identity => self.r,
            Form::QuarterX => Mat3A::from_cols(c0, c2, c1 * -1.0),
            Form::MinusQuarterX => Mat3A::from_cols(c0, c2 * -1.0, c1),
            Form::General => return self.mul(o),
        };
        Xf { r, t: self.r * o.t + self.t }
    }
}

/// Rotation entries this close to 0 or +-1 are snapped to it ([`Xf::snapped`]): under an f32's resolution at 1.
pub const SNAP: f32 = 1e-7;

/// The rotations a joint origin's product can skip work for: none, and the quarter turns about x that most
/// arms' origins are (every Panda origin is one of these three).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Form {
    Identity,
    /// +90 degrees about x: (x, y, z) -> (x, z, -y) as columns.
    QuarterX,
    /// -90 degrees about x.
    MinusQuarterX,
    General,
}

impl Form {
    /// The form of `x`'s rotation, exactly (snap it first: [`Xf::snapped`]).
    pub fn of(x: &Xf) -> Form {
        let (e0, e1, e2) = (Vec3A::X, Vec3A::Y, Vec3A::Z);
        match [x.r.x_axis, x.r.y_axis, x.r.z_axis] {
            [a, b, c] if a == e0 && b == e1 && c == e2 => Form::Identity,
            [a, b, c] if a == e0 && b == e2 && c == -e1 => Form::QuarterX,
            [a, b, c] if a == e0 && b == -e2 && c == e1 => Form::MinusQuarterX,
            _ => Form::General,
        }
    }
}

/// An obstacle primitive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A box with these half extents along its local axes.
    Box {
        half: Vec3A,
    },
    /// A solid cylinder along its local z axis.
    Cylinder {
        radius: f32,
        half_length: f32,
    },
    Ball {
        radius: f32,
    },
}

/// A placed obstacle, stored with its inverse pose (world to local) for point queries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub shape: Shape,
    pub pose: Xf,
    /// The inverse pose (world to local).
    pub(crate) inv: Xf,
    /// Whether the pose only turns about the world's z axis, with exact zeros and one for the rest of the
    /// rotation (MotionBenchMaker's obstacles): the batched checks then skip the products by those
    /// ([`Obstacle::in_frame`]).
    pub(crate) upright: bool,
    /// Bounding sphere (world): centre and radius.
    pub center: Vec3A,
    pub bound: f32,
}

impl Obstacle {
    pub fn new(shape: Shape, pose: Xf) -> Obstacle {
        let bound = match shape {
            Shape::Box { half } => half.length(),
            Shape::Cylinder { radius, half_length } => (radius * radius + half_length * half_length).sqrt(),
            Shape::Ball { radius } => radius,
        };
        let inv = pose.inverse();
        let (x, y, z) = (inv.r.x_axis, inv.r.y_axis, inv.r.z_axis);
        let upright = x.z == 0.0 && y.z == 0.0 && z == Vec3A::Z;
        Obstacle { shape, pose, inv, center: pose.t, bound, upright }
    }

    /// World-frame axis-aligned bounds.
    pub fn aabb(&self) -> (Vec3A, Vec3A) {
        let ext = match self.shape {
            Shape::Box { half } => {
                let a = self.pose.r.abs();
                a * half
            }
            Shape::Cylinder { radius, half_length } => {
                let z = self.pose.r.z_axis.abs();

                Vec3A::new(
                    radius * (1.0 - z.x * z.x).max(0.0).sqrt() + half_length * z.x,
                    radius * (1.0 - z.y * z.y).max(0.0).sqrt() + half_length * z.y,
                    radius * (1.0 - z.z * z.z).max(0.0).sqrt() + half_length * z.z,
                )
            }
            Shape::Ball { radius } => Vec3A::splat(radius),
        };
        (self.center - ext, self.center + ext)
    }

    /// Whether a ball of radius `r` at world point `c` overlaps the obstacle (exact for every primitive).
    #[inline]
    pub fn overlaps_sphere(&self, c: Vec3A, r: f32) -> bool {
        match self.shape {
            Shape::Ball { radius } => (c - self.center).length_squared() <= (r + radius) * (r + radius),
            Shape::Box { half } => {
                let p = self.inv.apply(c);
                let d = (p.abs() - half).max(Vec3A::ZERO);
                d.length_squared() <= r * r
            }
            Shape::Cylinder { radius, half_length } => {
                let p = self.inv.apply(c);
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                let dr = (rho - radius).max(0.0);
                let dz = (p.z.abs() - half_length).max(0.0);
                dr * dr + dz * dz <= r * r
            }
        }
    }

    /// Distance from world point `c` to the obstacle (exact outside; a value <= 0 inside). Cheaper than
    /// [`Obstacle::signed_distance`]: no normal.
    #[inline]
    pub fn distance(&self, c: Vec3A) -> f32 {
        match self.shape {
            Shape::Ball { radius } => (c - self.center).length() - radius,
            Shape::Box { half } => {
                let q = self.inv.apply(c).abs() - half;
                let out = q.max(Vec3A::ZERO).length();
                if out > 0.0 { out } else { q.max_element() }
            }
            Shape::Cylinder { radius, half_length } => {
                let p = self.inv.apply(c);
                let dr = (p.x * p.x + p.y * p.y).sqrt() - radius;
                let dz = p.z.abs() - half_length;
                if dr > 0.0 || dz > 0.0 {
                    (dr.max(0.0) * dr.max(0.0) + dz.max(0.0) * dz.max(0.0)).sqrt()
                } else {
                    dr.max(dz)
                }
            }
        }
    }

    /// Signed distance from world point `c` to the obstacle surface (negative inside), with the outward normal
    /// at the closest point. Used by trajectory optimization's linearisation.
    pub fn signed_distance(&self, c: Vec3A) -> (f32, Vec3A) {
        match self.shape {
            Shape::Ball { radius } => {
                let d = c - self.center;
                let l = d.length();
                let n = if l > 1e-9 { d / l } else { Vec3A::Z };
                (l - radius, n)
            }
            Shape::Box { half } => {
                let p = self.inv.apply(c);
                let q = p.abs() - half;
                let outside = q.max(Vec3A::ZERO);
                let ol = outside.length();
                let local_n = if ol > 0.0 {
                    (outside * p.signum()) / ol
                } else {
                    // Inside: the nearest face.
                    let m = q.max_element();
                    if q.x == m {
                        Vec3A::new(p.x.signum(), 0.0, 0.0)
                    } else if q.y == m {
                        Vec3A::new(0.0, p.y.signum(), 0.0)
                    } else {
                        Vec3A::new(0.0, 0.0, p.z.signum())
                    }
                };
                let d = if ol > 0.0 { ol } else { q.max_element() };
                (d, self.pose.r * local_n)
            }
            Shape::Cylinder { radius, half_length } => {
                let p = self.inv.apply(c);
                let rho = (p.x * p.x + p.y * p.y).sqrt();
                let radial = if rho > 1e-9 { Vec3A::new(p.x / rho, p.y / rho, 0.0) } else { Vec3A::X };
                let dr = rho - radius;
                let dz = p.z.abs() - half_length;
                let (d, n) = if dr > 0.0 && dz > 0.0 {
                    let l = (dr * dr + dz * dz).sqrt();
                    (l, (radial * dr + Vec3A::new(0.0, 0.0, p.z.signum() * dz)) / l)
                } else if dr > dz {
                    (dr, radial)
                } else {
                    (dz, Vec3A::new(0.0, 0.0, p.z.signum()))
                };
                (d, self.pose.r * n)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_tests_are_exact_at_the_boundary() {
        let b = Obstacle::new(Shape::Box { half: Vec3A::new(0.5, 0.2, 0.1) }, Xf::IDENTITY);
        assert!(b.overlaps_sphere(Vec3A::new(0.6, 0.0, 0.0), 0.1001));
        assert!(!b.overlaps_sphere(Vec3A::new(0.6, 0.0, 0.0), 0.0999));
        let c = Obstacle::new(Shape::Cylinder { radius: 0.1, half_length: 0.3 }, Xf::IDENTITY);
        assert!(c.overlaps_sphere(Vec3A::new(0.0, 0.25, 0.0), 0.151));
        assert!(!c.overlaps_sphere(Vec3A::new(0.0, 0.25, 0.0), 0.149));
        assert!(!c.overlaps_sphere(Vec3A::new(0.0, 0.0, 0.45), 0.149));
        let (d, n) = b.signed_distance(Vec3A::new(0.0, 0.0, 0.3));
        assert!((d - 0.2).abs() < 1e-6 && (n - Vec3A::Z).length() < 1e-6);
        let (d, _) = b.signed_distance(Vec3A::new(0.0, 0.0, 0.05));
        assert!((d + 0.05).abs() < 1e-6);
    }
}
