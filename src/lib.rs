//! kitchen-sim: a headless, physics-simulated kitchen in which a Franka Panda on a mobile base moves boxes.
//!
//! The pipeline, one module per stage:
//! - [`scene`]: the scene file (fixtures, drawers, boxes, robot, named places) -> [`sim`]: the rapier world;
//! - [`pddl`]: PDDL -> grounded task -> plan (the activity planner);
//! - [`robot`]: the robot model from its URDF (kinematic chain, limits, the mobile base);
//! - [`collision`] and [`motion`]: the robot as spheres, obstacles, IK and sampling-based planners;
//! - [`trajopt`]: trajectory optimization (the seed's QP and collision-aware SCP) with clarabel;
//! - [`record`]: recordings (Rerun, MCAP) that listen to everything above;
//! - [`exec`]: execution, which ties the plan to motion to simulation: skills, base, monitor, replanning;
//! - [`regress`]: regression scenarios run through all of it and compared with stored expectations.

// Numeric kernels (trajectory limits, SCP, collision tables, search) index several arrays in step with one
// loop variable; zipping iterators would hide which rows line up, so this lint is off crate-wide.
#![allow(clippy::needless_range_loop)]
// The one exception: the AVX lanes of the batched collision checks (`collision::avx` and the two functions
// that enter them after detecting AVX), which say why each use is sound.
#![deny(unsafe_code)]

pub mod collision;
pub mod exec;
pub mod hash;
pub mod math;
pub mod motion;
pub mod output;
pub mod pddl;
pub mod record;
pub mod regress;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod trajopt;
