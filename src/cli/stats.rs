//! Summary statistics and row output shared by the benchmark and sweep commands.

/// The median (mean of the middle two for an even count); NaN for no values.
pub fn median(v: impl IntoIterator<Item = f64>) -> f64 {
    let mut v: Vec<f64> = v.into_iter().collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// The `p`-quantile by nearest rank; NaN for no values.
pub fn percentile(v: impl IntoIterator<Item = f64>, p: f64) -> f64 {
    let mut v: Vec<f64> = v.into_iter().collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The groups rows fall into, in order of first appearance, then "overall".
pub fn groups<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for n in names {
        if out.last().map(String::as_str) != Some(n) && !out.iter().any(|o| o == n) {
            out.push(n.to_string());
        }
    }
    out.push("overall".into());
    out
}

/// One JSON object per line.
pub fn print_json_lines<T: serde::Serialize>(rows: &[T]) -> anyhow::Result<()> {
    for r in rows {
        outln!("{}", serde_json::to_string(r)?);
    }
    Ok(())
}

/// The machine's 1-minute load average (from /proc/loadavg), printed beside benchmark figures; `?` where the
/// system does not say.
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next().map(str::to_string))
        .unwrap_or_else(|| "?".into())
}
