//! Comparing an observed outcome with a scenario's expectations: one [`Finding`] per expectation, saying
//! what was expected, what was measured and by how much they differ.

use super::{Observed, Scenario};

/// One compared expectation.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Finding {
    /// The expectation's field in the scenario file, e.g. `expect.bodies.sugar_box.position`.
    pub field: String,
    pub expected: String,
    pub actual: String,
    pub ok: bool,
    /// How far off, or a remark (e.g. a hash recorded for another build).
    pub note: String,
    /// False when the expectation could not be compared on this build (then `ok`, and `note` says why).
    pub compared: bool,
}

/// The check of a scenario that expects to be refused up front: `run` is what running it gave.
pub fn check_refusal(expected: &str, run: &Result<super::Observed, super::RegressError>) -> Finding {
    match run {
        Err(e) => {
            let e = e.to_string();
            let ok = e.contains(expected);
            finding("expect.error", format!("{expected:?}"), format!("{e:?}"), ok, String::new())
        }
        Ok(o) => finding(
            "expect.error",
            format!("{expected:?}"),
            format!("the run started ({})", if o.success { "success" } else { "failure" }),
            false,
            String::new(),
        ),
    }
}

fn finding(field: impl Into<String>, expected: String, actual: String, ok: bool, note: String) -> Finding {
    Finding { field: field.into(), expected, actual, ok, note, compared: true }
}

fn xyz(p: &[f64; 3]) -> String {
    format!("({:.4}, {:.4}, {:.4})", p[0], p[1], p[2])
}

/// Every expectation of `s` against `o`.
pub fn check(s: &Scenario, o: &Observed) -> Vec<Finding> {
    let e = &s.spec.expect;
    let mut out = Vec::new();
    let mut success_note = String::new();
    if e.success != o.success {
        success_note = format!("the run says: {}", o.reason);
    }
    out.push(finding(
        "expect.success",
        e.success.to_string(),
        o.success.to_string(),
        e.success == o.success,
        success_note,
    ));
    if let Some(r) = &e.reason {
        out.push(finding(
            "expect.reason",
            format!("contains {r:?}"),
            format!("{:?}", o.reason),
            o.reason.contains(r.as_str()),
            String::new(),
        ));
    }
    if let Some(plan) = &e.plan {
        let ok = plan == &o.plan;
        let note = if ok {
            String::new()
        } else {
            match plan.iter().zip(&o.plan).position(|(a, b)| a != b) {
                Some(i) => format!("first difference at action {}: expected {} got {}", i + 1, plan[i], o.plan[i]),
                None => format!("expected {} actions, got {}", plan.len(), o.plan.len()),
            }
        };
        out.push(finding(
            "expect.plan",
            format!("{} actions", plan.len()),
            format!("{} actions", o.plan.len()),
            ok,
            note,
        ));
    }
    if let Some(n) = e.plan_max_length {
        let valid = o.plan_valid.unwrap_or(true);
        let ok = o.plan.len() <= n && valid;
        let note = match o.plan_valid {
            Some(false) => "the plan fails the PDDL validator".to_string(),
            None => "validity not checked (the run replanned)".to_string(),
            Some(true) if !ok => format!("{} actions over the bound", o.plan.len() - n),
            _ => String::new(),
        };
        out.push(finding(
            "expect.plan_max_length",
            format!("a valid plan of <= {n} actions"),
            format!("{} actions", o.plan.len()),
            ok,
            note,
        ));
    }
    if let Some([lo, hi]) = e.replans {
        let ok = (lo..=hi).contains(&o.replans);
        out.push(finding("expect.replans", format!("{lo}..={hi}"), o.replans.to_string(), ok, String::new()));
    }
    if let Some(m) = e.sim_time_max {
        let ok = o.sim_time <= m;
        let note = if ok { String::new() } else { format!("{:.2} s over", o.sim_time - m) };
        out.push(finding("expect.sim_time_max", format!("<= {m:.2} s"), format!("{:.2} s", o.sim_time), ok, note));
    }
    if let Some(m) = e.contacts_max {
        out.push(finding(
            "expect.contacts_max",
            format!("<= {m}"),
            o.contacts.to_string(),
            o.contacts <= m,
            String::new(),
        ));
    }
    if let Some(m) = e.tracking_error_max {
        let ok = o.max_tracking_error <= m;
        let note = if ok { String::new() } else { format!("{:.1}x the bound", o.max_tracking_error / m) };
        out.push(finding(
            "expect.tracking_error_max",
            format!("<= {:.2} mrad", m * 1e3),
            format!("{:.2} mrad", o.max_tracking_error * 1e3),
            ok,
            note,
        ));
    }
    for (name, b) in &e.bodies {
        let field = format!("expect.bodies.{name}");
        let Some((p, place)) = o.bodies.get(name) else {
            out.push(finding(field, "a box of that name".into(), "none in the scene".into(), false, String::new()));
            continue;
        };
        if let Some(want) = &b.position {
            let d = ((p[0] - want[0]).powi(2) + (p[1] - want[1]).powi(2) + (p[2] - want[2]).powi(2)).sqrt();
            let ok = d <= b.tolerance;
            let note = format!(
                "off by {:.1} mm (dx {:+.1}, dy {:+.1}, dz {:+.1} mm)",
                d * 1e3,
                (p[0] - want[0]) * 1e3,
                (p[1] - want[1]) * 1e3,
                (p[2] - want[2]) * 1e3
            );
            out.push(finding(
                format!("{field}.position"),
                format!("{} +- {:.1} mm", xyz(want), b.tolerance * 1e3),
                xyz(p),
                ok,
                note,
            ));
        }
        if let Some(want) = &b.place {
            let got = place.clone().unwrap_or_else(|| "no place".into());
            out.push(finding(format!("{field}.place"), want.clone(), got.clone(), &got == want, String::new()));
        }
    }
    for (name, d) in &e.drawers {
        let field = format!("expect.drawers.{name}");
        let Some((p, closed)) = o.drawers.get(name) else {
            out.push(finding(field, "a drawer of that name".into(), "none in the scene".into(), false, String::new()));
            continue;
        };
        if let Some(want) = d.closed {
            let s = |c: bool| if c { "closed" } else { "open" }.to_string();
            out.push(finding(
                format!("{field}.closed"),
                s(want),
                format!("{} (at {:.4} m)", s(*closed), p),
                want == *closed,
                String::new(),
            ));
        }
        if let Some(want) = d.position {
            let off = (p - want).abs();
            out.push(finding(
                format!("{field}.position"),
                format!("{want:.4} +- {:.4} m", d.tolerance),
                format!("{p:.4} m"),
                off <= d.tolerance,
                format!("off by {:.1} mm", off * 1e3),
            ));
        }
    }
    if let Some(det) = &e.determinism {
        let actual = format!("{:016x}", o.state_hash);
        if det.build != o.build {
            out.push(Finding {
                compared: false,
                ..finding(
                "expect.determinism",
                det.state_hash.clone(),
                actual,
                true,
                format!(
                    "not compared: the hash was recorded for build `{}`, this is build `{}` (a feature change, not a regression; `--bless` records it for this build)",
                    det.build, o.build
                ),
                )
            });
        } else {
            let ok = det.state_hash.eq_ignore_ascii_case(&actual);
            let note = if ok {
                String::new()
            } else {
                "the final state is not bit-identical for the same build and inputs".into()
            };
            out.push(finding("expect.determinism.state_hash", det.state_hash.clone(), actual, ok, note));
        }
    }
    out
}
