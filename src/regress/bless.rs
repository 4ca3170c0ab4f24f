//! `regress --bless`: rewriting a scenario's expectations from an observed outcome, keeping the file's
//! comments and layout (`toml_edit`), and the diff between the old and the new file.
//!
//! Exact expectations (success, plan, final poses and places, drawer states, the determinism hash and its
//! build) take the observed values; bounds (plan length, replans, sim time, contacts, tracking error) stay as
//! they are where the observation meets them, and are widened to it (with some headroom) where not.

use toml_edit::{Array, DocumentMut, Item, Table, Value, value};

use super::{Observed, RegressError, Scenario};

fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

fn round_up(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).ceil() / s
}

fn float_array(v: &[f64]) -> Value {
    let mut a = Array::new();
    for x in v {
        a.push(*x);
    }
    Value::Array(a)
}

fn table<'a>(parent: &'a mut Table, key: &str) -> &'a mut Table {
    if !parent.contains_table(key) {
        let mut t = Table::new();
        t.set_implicit(true);
        parent.insert(key, Item::Table(t));
    }
    parent[key].as_table_mut().expect("a table")
}

/// The scenario file's text with its expectations rewritten from `o`.
pub fn bless(s: &Scenario, text: &str, o: &Observed) -> Result<String, RegressError> {
    let mut doc: DocumentMut = text
        .parse()
        .map_err(|e: toml_edit::TomlError| RegressError::Parse { path: s.path.clone(), message: e.to_string() })?;
    let e = &s.spec.expect;
    let root = doc.as_table_mut();
    let ex = table(root, "expect");
    ex.set_implicit(false);
    ex["success"] = value(o.success);
    if e.reason.as_ref().is_some_and(|r| !o.reason.contains(r.as_str())) || (!o.success && e.reason.is_none()) {
        ex["reason"] = value(o.reason.clone());
    }
    match e.plan_max_length {
        Some(n) if o.plan.len() <= n => {}
        Some(_) => ex["plan_max_length"] = value(o.plan.len() as i64),
        None => {
            let mut a = Array::new();
            for step in &o.plan {
                a.push_formatted(Value::from(step.as_str()).decorated("\n    ", ""));
            }
            a.set_trailing_comma(true);
            a.set_trailing("\n");
            ex["plan"] = value(a);
        }
    }
    let r = o.replans as i64;
    let replans = match e.replans {
        Some([lo, hi]) => [(lo as i64).min(r), (hi as i64).max(r)],
        None => [r, r],
    };
    let mut ra = Array::new();
    ra.push(replans[0]);
    ra.push(replans[1]);
    ex["replans"] = value(ra);
    if !e.sim_time_max.is_some_and(|m| o.sim_time <= m) {
        ex["sim_time_max"] = value(round_up(o.sim_time * 1.1, 1));
    }
    if e.contacts_max.is_none_or(|m| o.contacts > m) {
        ex["contacts_max"] = value(o.contacts as i64);
    }
    if !e.tracking_error_max.is_some_and(|m| o.max_tracking_error <= m) {
        ex["tracking_error_max"] = value(round_up(o.max_tracking_error * 1.5, 3));
    }
    let bodies = table(ex, "bodies");
    for (name, (p, place)) in &o.bodies {
        let b = table(bodies, name);
        b.set_implicit(false);
        b["position"] = value(float_array(&p.map(|v| round(v, 4))));
        if !b.contains_key("tolerance") {
            b["tolerance"] = value(0.02);
        }
        match place {
            Some(pl) => b["place"] = value(pl.clone()),
            None => {
                b.remove("place");
            }
        }
    }
    let drawers = table(ex, "drawers");
    for (name, (p, closed)) in &o.drawers {
        let d = table(drawers, name);
        d.set_implicit(false);
        d["closed"] = value(*closed);
        d["position"] = value(round(*p, 4));
        if !d.contains_key("tolerance") {
            d["tolerance"] = value(0.01);
        }
    }
    if e.determinism.is_some() {
        let det = table(ex, "determinism");
        det.set_implicit(false);
        det["state_hash"] = value(format!("{:016x}", o.state_hash));
        det["build"] = value(o.build.clone());
    }
    Ok(doc.to_string())
}

/// A unified diff of two versions of a file (empty when they are equal).
pub fn diff(path: &str, old: &str, new: &str) -> String {
    if old == new {
        return String::new();
    }
    similar::TextDiff::from_lines(old, new)
        .unified_diff()
        .context_radius(2)
        .header(path, &format!("{path} (blessed)"))
        .to_string()
}
