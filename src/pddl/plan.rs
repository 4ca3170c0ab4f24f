//! Plans as text: IPC format, one `(action arg ...)` per line, `;` comments allowed; bare `action arg ...` lines
//! (as the seed printed them) are accepted too.

use super::PddlError;

/// One step of a plan.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlanStep {
    pub name: String,
    pub args: Vec<String>,
    /// Line in the plan file (1-based; 0 when built in memory).
    pub line: usize,
}

impl std::fmt::Display for PlanStep {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({}", self.name)?;
        for a in &self.args {
            write!(f, " {a}")?;
        }
        write!(f, ")")
    }
}

impl PlanStep {
    /// From a ground operator name `name arg ...`.
    pub fn from_operator_name(s: &str) -> PlanStep {
        let mut it = s.split_whitespace().map(|w| w.to_string());
        PlanStep { name: it.next().unwrap_or_default(), args: it.collect(), line: 0 }
    }

    /// The ground operator name `name arg ...`.
    pub fn operator_name(&self) -> String {
        std::iter::once(self.name.as_str()).chain(self.args.iter().map(|a| a.as_str())).collect::<Vec<_>>().join(" ")
    }
}

/// Parses a plan file's text.
pub fn parse_plan(text: &str, file: &str) -> Result<Vec<PlanStep>, PddlError> {
    let mut steps = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split(';').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let pos = super::Pos { line: i as u32 + 1, col: 1 };
        let inner = if let Some(rest) = line.strip_prefix('(') {
            rest.strip_suffix(')').ok_or_else(|| {
                PddlError::at(file, pos, "a plan step opened with `(` must close with `)` on the same line")
            })?
        } else {
            line
        };
        if inner.contains('(') || inner.contains(')') {
            return Err(PddlError::at(file, pos, "expected one `(action arg ...)` per line"));
        }
        let mut words = inner.split_whitespace().map(|w| w.to_lowercase());
        let Some(name) = words.next() else {
            return Err(PddlError::at(file, pos, "empty plan step `()`"));
        };
        steps.push(PlanStep { name, args: words.collect(), line: i + 1 });
    }
    Ok(steps)
}

/// Formats a plan in IPC format.
pub fn format_plan(steps: &[PlanStep]) -> String {
    let mut s = String::new();
    for st in steps {
        s.push_str(&st.to_string());
        s.push('\n');
    }
    s
}
