//! The one loop in which joint motors follow a timed trajectory: the arm's (planned moves, straight moves,
//! pulling a drawer) and the base's (driving a path). Each step sets the motors' targets from the
//! trajectory one step ahead, steps the simulation, measures the tracking error and records where the tool
//! point (or the base) went.

use crate::math::DVec3;
use crate::sim::Sim;

use super::super::ExecError;
use super::super::Executor;
use super::super::trajectory::Trajectory;

/// Which joints follow the trajectory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Joints {
    /// The arm's 7 joints; the TCP is recorded every 12 steps.
    Arm,
    /// The base's x, y and yaw; its position is recorded every 24 steps.
    Base,
}

/// How a tracked motion went.
pub(super) struct Tracked {
    /// `stop` ended it early.
    pub stopped: bool,
    /// Where the TCP or the base went.
    pub executed: Vec<DVec3>,
    /// The largest joint error against the trajectory, the joint and the time into the motion it was at.
    pub max_error: f64,
    pub worst: (usize, f64),
}

/// When a tracked motion ends, besides at the trajectory's end.
#[derive(Default)]
pub(super) struct Until<'a> {
    /// Seconds to keep commanding the end point after the trajectory is over.
    pub overrun: f64,
    /// Ends the motion early (checked every step).
    pub stop: Option<&'a dyn Fn(&Sim) -> bool>,
    /// Ends the overrun once it holds.
    pub arrived: Option<&'a dyn Fn(&Sim) -> bool>,
}

impl Executor<'_> {
    pub(super) fn track(&mut self, traj: &Trajectory, joints: Joints, until: Until<'_>) -> Result<Tracked, ExecError> {
        let n = traj.q.first().map_or(0, |q| q.len());
        let (mut q, mut qd) = (vec![0.0; n], vec![0.0; n]);
        let t0 = self.sim.time();
        let (mut stopped, mut k) = (false, 0usize);
        let mut out = Tracked { stopped: false, executed: Vec::new(), max_error: 0.0, worst: (0, 0.0) };
        while self.sim.time() - t0 <= traj.duration() + until.overrun {
            traj.sample(self.sim.time() - t0 + self.sim.dt(), &mut q, &mut qd);
            match joints {
                Joints::Arm => self.sim.set_arm_trajectory_point(&q, &qd),
                Joints::Base => self.sim.set_base_target([q[0], q[1], q[2]], [qd[0], qd[1], qd[2]]),
            }
            self.step()?;
            match joints {
                Joints::Arm => {
                    let now = self.sim.arm_positions();
                    for (i, (a, b)) in now.iter().zip(&q).enumerate() {
                        let e = (a - b).abs();
                        if e > out.max_error {
                            out.max_error = e;
                            out.worst = (i, self.sim.time() - t0);
                        }
                    }
                    if k.is_multiple_of(12) {
                        out.executed.push(self.sim.tcp_pose().translation);
                    }
                }
                Joints::Base => {
                    if k.is_multiple_of(24) {
                        let p = self.sim.base_pose();
                        out.executed.push(DVec3::new(p[0], p[1], 0.02));
                    }
                }
            }
            k += 1;
            if let Some(s) = until.stop
                && s(&self.sim)
            {
                stopped = true;
                break;
            }
            if self.sim.time() - t0 > traj.duration()
                && let Some(a) = until.arrived
                && a(&self.sim)
            {
                break;
            }
        }
        out.stopped = stopped;
        Ok(out)
    }
}
