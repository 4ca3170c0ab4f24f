//! Output files: what a run may write, checked before it writes anything, and written atomically.
//!
//! [`Claims`] collects a run's inputs (scene, URDF, PDDL, plans) and its outputs, and refuses an output that
//! is a directory or not a regular file, that names an input or another output (compared as canonical paths,
//! so `s.rrd` and `./s.rrd` are one file), that would replace a file of another kind, or whose filesystem has
//! implausibly little free space. [`atomic`] writes them under a temporary name and renames on completion.

pub mod atomic;

use std::path::{Component, Path, PathBuf};

pub use atomic::AtomicFile;

/// Free space below which an output is refused before the run starts (a kitchen run writes a few MB per
/// recording; this leaves room for long runs without refusing a nearly full disk that would still do).
pub const MIN_FREE_BYTES: u64 = 16 << 20;

/// What an output holds, for recognising the file it would replace.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// A Rerun recording (`RRF` magic).
    Rerun,
    /// An MCAP recording.
    Mcap,
    /// A text file we write (a plan, a report): replaced only if it is not an input.
    Text,
    /// A JUnit XML report (`regress --junit`).
    JUnit,
    /// JSON lines of regress or sweep rows (`--jsonl`).
    Rows,
}

impl OutputKind {
    fn describe(self) -> &'static str {
        match self {
            OutputKind::Rerun => "a Rerun recording",
            OutputKind::Mcap => "an MCAP recording",
            OutputKind::Text => "a text file",
            OutputKind::JUnit => "a JUnit report",
            OutputKind::Rows => "a file of rows written by kitchen-sim",
        }
    }

    /// Whether `head` (the start of an existing file) is a file of this kind, so replacing it loses nothing
    /// the user did not ask to replace.
    fn recognises(self, head: &[u8]) -> bool {
        match self {
            OutputKind::Rerun => head.starts_with(b"RRF"),
            OutputKind::Mcap => head.starts_with(b"\x89MCAP"),
            OutputKind::Text => true,
            OutputKind::JUnit => {
                let text = String::from_utf8_lossy(head);
                text.starts_with("<?xml") && text.contains("<testsuites")
            }
            OutputKind::Rows => String::from_utf8_lossy(head).lines().next().is_some_and(|l| {
                serde_json::from_str::<serde_json::Value>(l)
                    .is_ok_and(|v| v.get("of").is_some() && v.get("build").is_some())
            }),
        }
    }
}

/// Why an output was refused.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("output {path}: is a directory; name a file in it (e.g. {example})", example = path.join("run.rrd").display())]
    Directory { path: PathBuf },
    #[error("output {path}: is not a regular file; name a regular file")]
    NotRegular { path: PathBuf },
    #[error("output {path}: is also this run's {role} ({input}); writing it would destroy it: choose another name")]
    IsInput { path: PathBuf, role: String, input: PathBuf },
    #[error("outputs {path} and {other} are the same file; give each output its own name")]
    Twice { path: PathBuf, other: PathBuf },
    #[error("output {path}: exists and is not {kind}; it is kept: remove it yourself or choose another name")]
    Foreign { path: PathBuf, kind: &'static str },
    #[error(
        "output {path}: only {free_mb} MB free on its filesystem (at least {need_mb} MB needed): free space or write elsewhere"
    )]
    NoSpace { path: PathBuf, free_mb: u64, need_mb: u64 },
    #[error("output {path}: {message}")]
    Unusable { path: PathBuf, message: String },
}

/// A run's inputs and outputs, checked against each other before anything is written.
#[derive(Debug, Default)]
pub struct Claims {
    inputs: Vec<(String, PathBuf, PathBuf)>,
    outputs: Vec<(PathBuf, PathBuf)>,
}

impl Claims {
    pub fn new() -> Claims {
        Claims::default()
    }

    /// Records an input (`role` names it in messages: "scene", "URDF", "PDDL domain").
    pub fn input(&mut self, role: &str, path: &Path) -> &mut Self {
        self.inputs.push((role.to_string(), canonical(path), path.to_path_buf()));
        self
    }

    /// Checks and records an output. Nothing is created.
    pub fn output(&mut self, path: &Path, kind: OutputKind) -> Result<(), OutputError> {
        let shown = path.to_path_buf();
        if path.as_os_str().is_empty()
            || path.file_name().is_none()
            || path.as_os_str().to_string_lossy().ends_with('/')
        {
            return Err(OutputError::Directory { path: shown });
        }
        let real = canonical(path);
        for (role, input, input_shown) in &self.inputs {
            if *input == real {
                return Err(OutputError::IsInput { path: shown, role: role.clone(), input: input_shown.clone() });
            }
        }
        if let Some((_, other)) = self.outputs.iter().find(|(p, _)| *p == real) {
            return Err(OutputError::Twice { path: shown, other: other.clone() });
        }
        match std::fs::metadata(path) {
            Ok(m) if m.is_dir() => return Err(OutputError::Directory { path: shown }),
            Ok(m) if !m.is_file() => return Err(OutputError::NotRegular { path: shown }),
            Ok(m) if m.len() > 0 => {
                let mut head = Vec::new();
                std::fs::File::open(path)
                    .and_then(|f| std::io::Read::read_to_end(&mut std::io::Read::take(f, 65536), &mut head))
                    .map_err(|e| OutputError::Unusable { path: shown.clone(), message: e.to_string() })?;
                if !kind.recognises(&head) {
                    return Err(OutputError::Foreign { path: shown, kind: kind.describe() });
                }
            }
            _ => {}
        }
        let dir = existing_ancestor(&real);
        if let Ok(st) = rustix::fs::statvfs(&dir) {
            let free = st.f_bavail.saturating_mul(st.f_frsize);
            if free < MIN_FREE_BYTES {
                return Err(OutputError::NoSpace { path: shown, free_mb: free >> 20, need_mb: MIN_FREE_BYTES >> 20 });
            }
        }
        self.outputs.push((real, shown));
        Ok(())
    }
}

/// The nearest existing folder at or above `p`.
fn existing_ancestor(p: &Path) -> PathBuf {
    let mut dir = p.parent().map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from("."));
    while !dir.exists() {
        match dir.parent() {
            Some(d) if !d.as_os_str().is_empty() => dir = d.to_path_buf(),
            _ => return PathBuf::from("."),
        }
    }
    dir
}

/// `p` as an absolute path with symlinks resolved as far as it exists, and `.`/`..` removed from the rest.
pub fn canonical(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let abs = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_else(|_| PathBuf::from("/")).join(p)
    };
    // Resolve the longest existing prefix, then append the rest lexically.
    let comps: Vec<Component<'_>> = abs.components().collect();
    for split in (1..comps.len()).rev() {
        let head: PathBuf = comps[..split].iter().collect();
        if let Ok(mut c) = head.canonicalize() {
            for comp in &comps[split..] {
                match comp {
                    Component::CurDir => {}
                    Component::ParentDir => {
                        c.pop();
                    }
                    other => c.push(other.as_os_str()),
                }
            }
            return c;
        }
    }
    abs
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_file_by_two_names_is_refused() {
        let dir = std::env::temp_dir().join(format!("ks-claims-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let a = dir.join("s.rrd");
        let b = dir.join(".").join("sub").join("..").join("s.rrd");
        let mut c = Claims::new();
        c.output(&a, OutputKind::Rerun).unwrap();
        assert!(matches!(c.output(&b, OutputKind::Mcap), Err(OutputError::Twice { .. })));
        let scene = dir.join("scene.toml");
        std::fs::write(&scene, "x").unwrap();
        let mut c = Claims::new();
        c.input("scene", &scene);
        assert!(matches!(c.output(&scene, OutputKind::Rerun), Err(OutputError::IsInput { .. })));
        let notes = dir.join("notes.rrd");
        std::fs::write(&notes, "my notes").unwrap();
        assert!(matches!(c.output(&notes, OutputKind::Rerun), Err(OutputError::Foreign { .. })));
        assert!(matches!(c.output(&dir, OutputKind::Rerun), Err(OutputError::Directory { .. })));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
