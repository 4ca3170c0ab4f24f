//! Where a physics step's time goes: rapier's own stage counters (broad and narrow phase, islands, the
//! constraint solver, CCD, user changes) summed over the steps taken while profiling is on, plus this crate's
//! own work around each step (motor targets, external forces). Profiling is off unless asked for; it reads
//! clocks, never changes the physics.

use rapier3d::counters::Counters;

/// Seconds per stage, summed over `steps` steps.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct StepProfile {
    pub steps: u64,
    /// The whole of rapier's step.
    pub rapier: f64,
    pub user_changes: f64,
    pub broad_phase: f64,
    pub narrow_phase: f64,
    /// Collision detection besides the broad and narrow phases.
    pub collision_other: f64,
    pub islands: f64,
    /// Constraint assembly (contacts, joints and the multibody) and the velocity iterations.
    pub solver_assembly: f64,
    pub solver_resolution: f64,
    /// The solver besides assembly and resolution (integration, write-back).
    pub solver_other: f64,
    pub ccd: f64,
    /// The rest of rapier's step (position updates, bookkeeping).
    pub rapier_other: f64,
    /// This crate's work around the step: the arm's rate limiter, motor targets, external forces.
    pub ours: f64,
    /// Contact pairs and solver constraints, summed over the steps.
    pub contact_pairs: u64,
    pub constraints: u64,
}

impl StepProfile {
    /// Adds one step's counters and our own time around it.
    pub fn add(&mut self, c: &Counters, ours: f64) {
        let s = |ms: f64| ms * 1e-3;
        let total = s(c.step_time.time_ms());
        let bp = s(c.cd.broad_phase_time.time_ms() + c.cd.final_broad_phase_time.time_ms());
        let np = s(c.cd.narrow_phase_time.time_ms());
        let cd = s(c.stages.collision_detection_time.time_ms());
        let asm = s(c.solver.velocity_assembly_time.time_ms());
        let res = s(c.solver.velocity_resolution_time.time_ms());
        let solver = s(c.stages.solver_time.time_ms());
        let islands =
            s(c.stages.island_construction_time.time_ms() + c.stages.island_constraints_collection_time.time_ms());
        let user = s(c.stages.user_changes.time_ms());
        let ccd = s(c.stages.ccd_time.time_ms());
        self.steps += 1;
        self.rapier += total;
        self.user_changes += user;
        self.broad_phase += bp;
        self.narrow_phase += np;
        self.collision_other += (cd - bp - np).max(0.0);
        self.islands += islands;
        self.solver_assembly += asm;
        self.solver_resolution += res;
        self.solver_other += (solver - asm - res).max(0.0);
        self.ccd += ccd;
        self.rapier_other += (total - user - cd - islands - solver - ccd).max(0.0);
        self.ours += ours;
        self.contact_pairs += c.cd.ncontact_pairs as u64;
        self.constraints += c.solver.nconstraints as u64;
    }

    /// The stages with their mean time per step (µs), in pipeline order.
    pub fn per_step_us(&self) -> Vec<(&'static str, f64)> {
        let n = self.steps.max(1) as f64;
        [
            ("ours (motors, forces)", self.ours),
            ("user changes", self.user_changes),
            ("broad phase", self.broad_phase),
            ("narrow phase", self.narrow_phase),
            ("other collision detection", self.collision_other),
            ("islands", self.islands),
            ("solver: assembly", self.solver_assembly),
            ("solver: velocity iterations", self.solver_resolution),
            ("solver: other", self.solver_other),
            ("CCD", self.ccd),
            ("rapier: other", self.rapier_other),
        ]
        .into_iter()
        .map(|(k, v)| (k, v / n * 1e6))
        .collect()
    }
}
