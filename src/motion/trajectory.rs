//! Time parameterization of joint-space paths within velocity and acceleration limits.
//!
//! A path is split into runs at sharp corners (where the direction turns by more than `corner` radians);
//! each run is timed by a trapezoidal profile on its joint-space arc length, with the speed and acceleration
//! caps that keep every joint within its limits everywhere along the run, and comes to rest at its end. Dense,
//! nearly straight paths (Cartesian moves) are one run; sparse planner paths stop briefly at their corners.

use super::JointSpace;

/// A timed trajectory: position and velocity as functions of time.
#[derive(Clone, Debug, Default)]
pub struct Trajectory {
    /// Sample times (s), from 0.
    pub t: Vec<f64>,
    pub q: Vec<Vec<f64>>,
    pub qd: Vec<Vec<f64>>,
}

impl Trajectory {
    pub fn duration(&self) -> f64 {
        self.t.last().copied().unwrap_or(0.0)
    }

    /// Position and velocity at time `t` (linear interpolation between samples; clamped to the ends).
    pub fn sample(&self, t: f64, q: &mut [f64], qd: &mut [f64]) {
        if self.t.is_empty() {
            return;
        }
        if t <= 0.0 {
            q.copy_from_slice(&self.q[0]);
            qd.copy_from_slice(&self.qd[0]);
            return;
        }
        if t >= self.duration() {
            q.copy_from_slice(self.q.last().expect("non-empty"));
            qd.iter_mut().for_each(|v| *v = 0.0);
            return;
        }
        let k = self.t.partition_point(|x| *x <= t).clamp(1, self.t.len() - 1);
        let (t0, t1) = (self.t[k - 1], self.t[k]);
        let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
        for i in 0..q.len() {
            q[i] = self.q[k - 1][i] + (self.q[k][i] - self.q[k - 1][i]) * u;
            qd[i] = self.qd[k - 1][i] + (self.qd[k][i] - self.qd[k - 1][i]) * u;
        }
    }

    /// Largest |velocity| / limit and |acceleration| / limit over the samples (finite differences for the
    /// acceleration): both at most 1 when the trajectory respects the limits.
    pub fn limit_ratios(&self, vmax: &[f64], amax: &[f64]) -> (f64, f64) {
        let mut rv = 0.0f64;
        let mut ra = 0.0f64;
        for k in 0..self.t.len() {
            for i in 0..vmax.len() {
                rv = rv.max(self.qd[k][i].abs() / vmax[i]);
            }
            if k > 0 {
                let dt = self.t[k] - self.t[k - 1];
                if dt > 1e-9 {
                    for i in 0..amax.len() {
                        ra = ra.max(((self.qd[k][i] - self.qd[k - 1][i]) / dt).abs() / amax[i]);
                    }
                }
            }
        }
        (rv, ra)
    }
}

/// Limits used for timing (already scaled by the caller if it wants headroom).
#[derive(Clone, Debug)]
pub struct Limits {
    pub velocity: Vec<f64>,
    pub acceleration: Vec<f64>,
    /// Time beyond which no samples are made (s from the trajectory's start): the run's remaining sim time,
    /// so a trajectory too slow to finish is cut there instead of being sampled to its end.
    pub horizon: f64,
}

fn unit(a: &[f64], b: &[f64]) -> Option<Vec<f64>> {
    let d = JointSpace::distance(a, b);
    (d > 1e-12).then(|| a.iter().zip(b).map(|(x, y)| (y - x) / d).collect())
}

/// Times a run (a polyline) with a trapezoidal profile on its arc length; appends samples to `out` starting
/// at time `t0`.
fn time_run(run: &[Vec<f64>], lim: &Limits, t0: f64, dt: f64, out: &mut Trajectory) {
    let n = run[0].len();
    // Arc length at each waypoint and the worst direction components.
    let mut s = vec![0.0];
    let mut worst = vec![0.0f64; n];
    for w in run.windows(2) {
        s.push(s.last().expect("non-empty") + JointSpace::distance(&w[0], &w[1]));
        if let Some(u) = unit(&w[0], &w[1]) {
            for i in 0..n {
                worst[i] = worst[i].max(u[i].abs());
            }
        }
    }
    let len = *s.last().expect("non-empty");
    let vs = (0..n)
        .map(|i| if worst[i] > 1e-12 { lim.velocity[i] / worst[i] } else { f64::INFINITY })
        .fold(f64::INFINITY, f64::min);
    let a_s = (0..n)
        .map(|i| if worst[i] > 1e-12 { lim.acceleration[i] / worst[i] } else { f64::INFINITY })
        .fold(f64::INFINITY, f64::min);
    if len <= 1e-12 || !vs.is_finite() || !a_s.is_finite() {
        return;
    }
    // Trapezoid (or triangle) in s.
    let v = vs.min((len * a_s).sqrt());
    let ta = v / a_s;
    let la = 0.5 * a_s * ta * ta;
    let tc = (len - 2.0 * la).max(0.0) / v;
    let total = 2.0 * ta + tc;
    let profile = |t: f64| -> (f64, f64) {
        if t < ta {
            (0.5 * a_s * t * t, a_s * t)
        } else if t < ta + tc {
            (la + v * (t - ta), v)
        } else {
            let r = (total - t).max(0.0);
            (len - 0.5 * a_s * r * r, a_s * r)
        }
    };
    let steps = ((total.min((lim.horizon - t0).max(0.0))) / dt).ceil().max(1.0) as usize;
    let skip_first = !out.t.is_empty();
    for k in 0..=steps {
        if k == 0 && skip_first {
            continue;
        }
        let t = (k as f64 * dt).min(total);
        let (sv, sd) = profile(t);
        let seg = s.partition_point(|x| *x <= sv).clamp(1, run.len() - 1);
        let (s0, s1) = (s[seg - 1], s[seg]);
        let u = if s1 > s0 { ((sv - s0) / (s1 - s0)).clamp(0.0, 1.0) } else { 1.0 };
        let mut q = vec![0.0; n];
        JointSpace::interpolate(&run[seg - 1], &run[seg], u, &mut q);
        let dir = unit(&run[seg - 1], &run[seg]).unwrap_or_else(|| vec![0.0; n]);
        out.t.push(t0 + t);
        out.q.push(q);
        out.qd.push(dir.iter().map(|d| d * sd).collect());
    }
}

/// Times a path, stopping at corners sharper than `corner` radians. `dt` is the sample spacing.
pub fn time_parameterize(path: &[Vec<f64>], lim: &Limits, corner: f64, dt: f64) -> Trajectory {
    let mut out = Trajectory::default();
    if path.is_empty() {
        return out;
    }
    // Drop repeated points.
    let mut pts: Vec<Vec<f64>> = Vec::with_capacity(path.len());
    for p in path {
        if pts.last().is_none_or(|l| JointSpace::distance(l, p) > 1e-9) {
            pts.push(p.clone());
        }
    }
    if pts.len() == 1 {
        out.t.push(0.0);
        out.q.push(pts[0].clone());
        out.qd.push(vec![0.0; pts[0].len()]);
        return out;
    }
    let mut start = 0;
    for k in 1..pts.len() {
        let split = if k + 1 < pts.len() {
            match (unit(&pts[k - 1], &pts[k]), unit(&pts[k], &pts[k + 1])) {
                (Some(a), Some(b)) => {
                    a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>().clamp(-1.0, 1.0).acos() > corner
                }
                _ => false,
            }
        } else {
            true
        };
        if split {
            let t0 = out.duration();
            time_run(&pts[start..=k], lim, t0, dt, &mut out);
            start = k;
        }
    }
    out
}

/// One joint's clamped cubic spline (zero velocity at both ends) through `y` at knot times `t`.
struct Spline {
    t: Vec<f64>,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl Spline {
    fn new(t: &[f64], y: &[f64]) -> Spline {
        let n = t.len() - 1;
        let h: Vec<f64> = (0..n).map(|i| t[i + 1] - t[i]).collect();
        // The tridiagonal system for the second derivatives, clamped ends (y' = 0), by the Thomas algorithm.
        let (mut a, mut b, mut c, mut r) = (vec![0.0; n + 1], vec![0.0; n + 1], vec![0.0; n + 1], vec![0.0; n + 1]);
        b[0] = 2.0 * h[0];
        c[0] = h[0];
        r[0] = 6.0 * ((y[1] - y[0]) / h[0]);
        for i in 1..n {
            a[i] = h[i - 1];
            b[i] = 2.0 * (h[i - 1] + h[i]);
            c[i] = h[i];
            r[i] = 6.0 * ((y[i + 1] - y[i]) / h[i] - (y[i] - y[i - 1]) / h[i - 1]);
        }
        a[n] = h[n - 1];
        b[n] = 2.0 * h[n - 1];
        r[n] = -6.0 * ((y[n] - y[n - 1]) / h[n - 1]);
        for i in 1..=n {
            let w = a[i] / b[i - 1];
            b[i] -= w * c[i - 1];
            r[i] -= w * r[i - 1];
        }
        let mut m = vec![0.0; n + 1];
        m[n] = r[n] / b[n];
        for i in (0..n).rev() {
            m[i] = (r[i] - c[i] * m[i + 1]) / b[i];
        }
        Spline { t: t.to_vec(), y: y.to_vec(), m }
    }

    /// Value, first and second derivative at `x` (clamped to the knot range).
    fn eval(&self, x: f64) -> (f64, f64, f64) {
        let n = self.t.len() - 1;
        let x = x.clamp(self.t[0], self.t[n]);
        let i = self.t.partition_point(|v| *v <= x).clamp(1, n) - 1;
        let (t0, t1) = (self.t[i], self.t[i + 1]);
        let h = t1 - t0;
        let (a, b) = (t1 - x, x - t0);
        let (m0, m1) = (self.m[i], self.m[i + 1]);
        let (c0, c1) = (self.y[i] / h - m0 * h / 6.0, self.y[i + 1] / h - m1 * h / 6.0);
        let v = m0 * a * a * a / (6.0 * h) + m1 * b * b * b / (6.0 * h) + c0 * a + c1 * b;
        let d = -m0 * a * a / (2.0 * h) + m1 * b * b / (2.0 * h) - c0 + c1;
        let dd = m0 * a / h + m1 * b / h;
        (v, d, dd)
    }

    /// The largest |first derivative| and |second derivative| over the whole spline (exact: the second
    /// derivative is linear on each piece, the first has its extremum where the second vanishes).
    fn extremes(&self) -> (f64, f64) {
        let (mut v, mut a) = (0.0f64, 0.0f64);
        for i in 0..self.t.len() - 1 {
            let (t0, t1) = (self.t[i], self.t[i + 1]);
            a = a.max(self.m[i].abs()).max(self.m[i + 1].abs());
            let mut xs = vec![t0, t1];
            let (m0, m1) = (self.m[i], self.m[i + 1]);
            if (m0 > 0.0) != (m1 > 0.0) && (m0 - m1).abs() > 1e-300 {
                xs.push(t0 + (t1 - t0) * m0 / (m0 - m1));
            }
            for x in xs {
                v = v.max(self.eval(x).1.abs());
            }
        }
        (v, a)
    }
}

/// Times a dense, smooth path (an optimizer's) as one motion: a clamped cubic spline per joint through every
/// waypoint (knots spaced by the time each segment takes at full speed), starting and ending at rest, scaled
/// uniformly in time until every joint's velocity and acceleration stay within `lim` everywhere on the
/// spline (the extremes are computed exactly, not sampled). Sampled every `dt`.
pub fn time_parameterize_smooth(path: &[Vec<f64>], lim: &Limits, dt: f64) -> Trajectory {
    let mut pts: Vec<Vec<f64>> = Vec::with_capacity(path.len());
    for p in path {
        if pts.last().is_none_or(|l| JointSpace::distance(l, p) > 1e-9) {
            pts.push(p.clone());
        }
    }
    if pts.len() < 2 {
        return time_parameterize(&pts, lim, 0.0, dt);
    }
    let dof = pts[0].len();
    let mut knots = vec![0.0];
    for w in pts.windows(2) {
        let step = (0..dof).map(|j| (w[1][j] - w[0][j]).abs() / lim.velocity[j]).fold(0.0, f64::max).max(1e-6);
        knots.push(knots.last().expect("non-empty") + step);
    }
    let splines: Vec<Spline> =
        (0..dof).map(|j| Spline::new(&knots, &pts.iter().map(|p| p[j]).collect::<Vec<_>>())).collect();
    let mut k = 1.0f64;
    for (j, s) in splines.iter().enumerate() {
        let (v, a) = s.extremes();
        k = k.max(v / lim.velocity[j]).max((a / lim.acceleration[j]).sqrt());
    }
    let total = knots.last().expect("non-empty") * k;
    let cut = total > lim.horizon;
    let steps = (total.min(lim.horizon) / dt).ceil().max(1.0) as usize;
    let mut out = Trajectory::default();
    for i in 0..=steps {
        let t = (i as f64 * dt).min(total);
        let mut q = Vec::with_capacity(dof);
        let mut qd = Vec::with_capacity(dof);
        for s in &splines {
            let (v, d, _) = s.eval(t / k);
            q.push(v);
            qd.push(d / k);
        }
        if i == steps && !cut {
            q = pts.last().expect("non-empty").clone();
            qd = vec![0.0; dof];
        }
        out.t.push(t);
        out.q.push(q);
        out.qd.push(qd);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_smooth_timing_passes_every_waypoint_within_the_limits() {
        let path: Vec<Vec<f64>> = (0..30)
            .map(|i| {
                let s = i as f64 / 29.0;
                vec![s, (s * 6.0).sin() * 0.5, s * s]
            })
            .collect();
        let lim = Limits { velocity: vec![1.0, 0.8, 0.5], acceleration: vec![2.0, 1.5, 1.0], horizon: f64::INFINITY };
        let tr = time_parameterize_smooth(&path, &lim, 0.001);
        let (rv, ra) = tr.limit_ratios(&lim.velocity, &lim.acceleration);
        assert!(rv <= 1.0 + 1e-6 && ra <= 1.0 + 0.01, "{rv} {ra}");
        assert_eq!(tr.q.last().unwrap(), path.last().unwrap());
        assert!(tr.qd[0].iter().chain(tr.qd.last().unwrap()).all(|v| v.abs() < 1e-9), "at rest at both ends");
        // Every waypoint is on the trajectory (the spline interpolates them).
        for w in &path {
            let best = tr.q.iter().map(|q| JointSpace::distance(q, w)).fold(f64::INFINITY, f64::min);
            assert!(best < 2e-3, "waypoint {w:?} is {best} away");
        }
    }

    #[test]
    fn respects_limits_and_ends_at_rest() {
        let path = vec![vec![0.0, 0.0], vec![1.0, 0.2], vec![1.0, 1.5], vec![-0.5, 1.0]];
        let lim = Limits { velocity: vec![1.0, 0.5], acceleration: vec![2.0, 1.0], horizon: f64::INFINITY };
        let tr = time_parameterize(&path, &lim, 0.2, 0.001);
        let (rv, ra) = tr.limit_ratios(&lim.velocity, &lim.acceleration);
        assert!(rv <= 1.0 + 1e-9 && ra <= 1.0 + 0.02, "{rv} {ra}");
        assert_eq!(tr.q.last().unwrap(), &vec![-0.5, 1.0]);
        assert!(tr.qd.last().unwrap().iter().all(|v| v.abs() < 1e-9));
        // The corners are passed at rest.
        for w in &path[1..3] {
            let k = tr.q.iter().position(|q| JointSpace::distance(q, w) < 1e-9).unwrap();
            assert!(tr.qd[k].iter().all(|v| v.abs() < 1e-6));
        }
    }
}
