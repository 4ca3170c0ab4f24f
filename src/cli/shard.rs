//! Shards: which slice of a regress or sweep run this process takes, from `--shard K/N` or from the
//! environment of a job array (so the same command line serves every member of the array).

/// `--shard K/N`, or from the environment of a job array when it is not given: `KITCHEN_SIM_SHARD=K/N`;
/// Kubernetes Indexed Jobs (`JOB_COMPLETION_INDEX`, 0-based, with `KITCHEN_SIM_SHARDS=N`); Slurm job arrays
/// (`SLURM_ARRAY_TASK_ID` from `SLURM_ARRAY_TASK_MIN`, `SLURM_ARRAY_TASK_COUNT`). Returns (K, N), K from 1.
pub fn from(arg: Option<&str>) -> anyhow::Result<Option<(usize, usize)>> {
    let parse = |text: &str, from: &str| -> anyhow::Result<(usize, usize)> {
        let bad = || anyhow::anyhow!("{from}: {text:?} is not a shard K/N with 1 <= K <= N <= 100000 (e.g. 2/7)");
        let (k, n) = text.trim().split_once('/').ok_or_else(bad)?;
        let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
        if k == 0 || k > n || n > 100_000 {
            return Err(bad());
        }
        Ok((k, n))
    };
    if let Some(a) = arg {
        return parse(a, "--shard").map(Some);
    }
    let var = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
    if let Some(v) = var("KITCHEN_SIM_SHARD") {
        return parse(&v, "KITCHEN_SIM_SHARD").map(Some);
    }
    if let (Some(i), Some(n)) = (var("JOB_COMPLETION_INDEX"), var("KITCHEN_SIM_SHARDS")) {
        let k = i.trim().parse::<usize>().map(|i| (i + 1).to_string()).unwrap_or(i.clone());
        return parse(&format!("{k}/{n}"), "JOB_COMPLETION_INDEX and KITCHEN_SIM_SHARDS").map(Some);
    }
    if let (Some(i), Some(n)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        let min = var("SLURM_ARRAY_TASK_MIN").and_then(|m| m.trim().parse::<usize>().ok()).unwrap_or(0);
        let k =
            i.trim().parse::<usize>().ok().and_then(|i| i.checked_sub(min)).map_or(i.clone(), |i| (i + 1).to_string());
        return parse(&format!("{k}/{n}"), "SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT").map(Some);
    }
    Ok(None)
}

/// What `regress merge` and `sweep merge` read and write.
#[derive(clap::Args, Debug)]
pub struct MergeFiles {
    /// The shards' `--jsonl` files.
    #[arg(required = true)]
    pub files: Vec<std::path::PathBuf>,
    /// Write the merged rows as JSON lines (the same bytes as the unsharded run's `--jsonl`).
    #[arg(long, value_name = "FILE")]
    pub jsonl: Option<std::path::PathBuf>,
}

/// Writes `rows` as JSON lines, atomically.
pub fn write_rows<T: serde::Serialize>(path: &std::path::Path, rows: &[T]) -> anyhow::Result<()> {
    use anyhow::Context;
    let mut text = String::new();
    for r in rows {
        text.push_str(&serde_json::to_string(r)?);
        text.push('\n');
    }
    kitchen_sim::output::atomic::write(path, text.as_bytes()).with_context(|| format!("writing {}", path.display()))
}

/// Reads the JSON lines of every file (blank lines skipped); `what` names the writer in errors
/// (e.g. "regress --jsonl"). At least one row is required.
pub fn read_rows<T: serde::de::DeserializeOwned>(files: &[std::path::PathBuf], what: &str) -> anyhow::Result<Vec<T>> {
    use anyhow::Context;
    let mut rows = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        for (n, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            rows.push(
                serde_json::from_str(line)
                    .with_context(|| format!("{}:{}: not a row written by `{what}`", f.display(), n + 1))?,
            );
        }
    }
    if rows.is_empty() {
        anyhow::bail!("no rows in the files given");
    }
    Ok(rows)
}

/// Sorts merged `rows` by their place in the unsharded run (`place`, from 0) and checks that each of the `of`
/// places is there exactly once; `name` says a place in messages ("scenario 3", "run 2").
pub fn complete<T>(
    rows: &mut [T],
    of: usize,
    place: impl Fn(&T) -> usize,
    name: impl Fn(usize) -> String,
) -> anyhow::Result<()> {
    rows.sort_by_key(|r| place(r));
    if let Some(w) = rows.windows(2).find(|w| place(&w[0]) == place(&w[1])) {
        anyhow::bail!("{} is in more than one file: give each shard once", name(place(&w[0])));
    }
    let have: std::collections::BTreeSet<usize> = rows.iter().map(&place).collect();
    let missing: Vec<String> = (0..of).filter(|i| !have.contains(i)).map(&name).collect();
    if !missing.is_empty() {
        anyhow::bail!("{} (of {of}) are in none of the files: merge every shard's output", missing.join(", "));
    }
    Ok(())
}

/// Whether item `i` (from 0) belongs to shard `k` of `n` (from 1).
pub fn holds(shard: Option<(usize, usize)>, i: usize) -> bool {
    shard.is_none_or(|(k, n)| i % n == k - 1)
}
