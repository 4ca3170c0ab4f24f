//! Collision checking for motion planning: the robot as spheres covering its URDF collision primitives
//! ([`robot`]), obstacles as exact primitives ([`geometry`]), the configuration checker ([`checker`]), and the
//! same check and its clearances for eight or sixteen configurations at once on SIMD lanes ([`batch`],
//! [`batch_clearances`], [`lanes`]; on x86-64, lanes chosen at run time: eight of 256-bit AVX, `avx`, and
//! sixteen of AVX-512, `avx512`), and
//! the bounds a swept check inflates the robot by ([`sweep`]), and which obstacles each link can reach at all
//! (`reach`).
//! Everything here works in the arm's root frame (`panda_link0`) and in f32, for speed; exactness against the
//! primitives is checked in the tests with parry3d's queries.

#[cfg(target_arch = "x86_64")]
mod avx;
#[cfg(target_arch = "x86_64")]
mod avx512;
pub mod batch;
pub mod batch_clearances;
pub mod checker;
pub mod geometry;
pub mod lanes;
pub mod pair_table;
mod reach;
pub mod robot;
pub mod sweep;

pub use checker::{CheckCounts, CollisionChecker, Contact, Environment, Simd};
pub use geometry::{Obstacle, Shape, Vec3A, Xf};
pub use robot::RobotGeometry;

use crate::math::Iso;
use crate::scene::ShapeSpec;

/// An obstacle from a scene primitive at `pose` (in the planning frame).
pub fn obstacle_from_spec(shape: &ShapeSpec, pose: &Iso) -> Obstacle {
    let xf = Xf::from_iso(pose);
    let s = match *shape {
        ShapeSpec::Box([x, y, z]) => Shape::Box { half: Vec3A::new(x as f32, y as f32, z as f32) * 0.5 },
        ShapeSpec::Cylinder { radius, length } => {
            Shape::Cylinder { radius: radius as f32, half_length: length as f32 / 2.0 }
        }
        ShapeSpec::Capsule { radius, length } => {
            // A cylinder as long as the whole capsule contains it.
            Shape::Cylinder { radius: radius as f32, half_length: length as f32 / 2.0 + radius as f32 }
        }
        ShapeSpec::Sphere(r) => Shape::Ball { radius: r as f32 },
    };
    Obstacle::new(s, xf)
}

/// An environment from world-frame primitives, expressed in the planning frame whose world pose is `root`.
pub fn environment_from(primitives: &[(String, ShapeSpec, Iso)], root: &Iso) -> Environment {
    let to_root = root.inverse();
    let mut env = Environment::default();
    for (name, shape, pose) in primitives {
        env.push(name.clone(), obstacle_from_spec(shape, &(to_root * *pose)));
    }
    env
}
