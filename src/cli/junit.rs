//! JUnit XML for `regress --junit FILE`: one `<testcase>` per scenario, in the layout GitHub Actions, GitLab
//! and Jenkins read (a `<failure>` for a difference, an `<error>` for a run that could not run, `<skipped>` for
//! one cut short). No time stamp or host name, so the same results give the same file.

use std::fmt::Write as _;

/// What one scenario came to.
pub enum Verdict {
    Passed,
    /// The first difference, and every difference (one per line).
    Failed {
        message: String,
        details: String,
    },
    /// The run could not run, or panicked.
    Error {
        message: String,
    },
    /// Cut short (Ctrl-C): not compared.
    Skipped {
        message: String,
    },
}

pub struct Case {
    pub name: String,
    /// The scenario file.
    pub file: String,
    /// Wall-clock seconds.
    pub time: f64,
    pub verdict: Verdict,
}

/// Text escaped for XML attributes and character data; characters XML 1.0 cannot hold are replaced.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            '\t' | '\r' => out.push(' '),
            c if (c as u32) < 0x20 || c == '\u{fffe}' || c == '\u{ffff}' => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

fn secs(t: f64) -> String {
    format!("{:.3}", if t.is_finite() { t.max(0.0) } else { 0.0 })
}

/// The report of one regress run over `cases`, with the build id as a property.
pub fn report(cases: &[Case], build: &str) -> String {
    let count = |f: fn(&Verdict) -> bool| cases.iter().filter(|c| f(&c.verdict)).count();
    let failures = count(|v| matches!(v, Verdict::Failed { .. }));
    let errors = count(|v| matches!(v, Verdict::Error { .. }));
    let skipped = count(|v| matches!(v, Verdict::Skipped { .. }));
    let time = secs(cases.iter().map(|c| if c.time.is_finite() { c.time } else { 0.0 }).sum());
    let n = cases.len();
    let mut x = String::from("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<testsuites name=\"kitchen-sim regress\" tests=\"{n}\" failures=\"{failures}\" errors=\"{errors}\" \
         skipped=\"{skipped}\" time=\"{time}\">"
    );
    let _ = writeln!(
        x,
        "  <testsuite name=\"regress\" tests=\"{n}\" failures=\"{failures}\" errors=\"{errors}\" \
         skipped=\"{skipped}\" time=\"{time}\">"
    );
    let _ =
        writeln!(x, "    <properties>\n      <property name=\"build\" value=\"{}\"/>\n    </properties>", esc(build));
    for c in cases {
        let head = format!(
            "    <testcase name=\"{}\" classname=\"regress\" file=\"{}\" time=\"{}\"",
            esc(&c.name),
            esc(&c.file),
            secs(c.time)
        );
        match &c.verdict {
            Verdict::Passed => {
                let _ = writeln!(x, "{head}/>");
            }
            Verdict::Failed { message, details } => {
                let _ = writeln!(
                    x,
                    "{head}>\n      <failure message=\"{}\" type=\"regression\">{}</failure>\n    </testcase>",
                    esc(message),
                    esc(details)
                );
            }
            Verdict::Error { message } => {
                let _ =
                    writeln!(x, "{head}>\n      <error message=\"{}\" type=\"error\"/>\n    </testcase>", esc(message));
            }
            Verdict::Skipped { message } => {
                let _ = writeln!(x, "{head}>\n      <skipped message=\"{}\"/>\n    </testcase>", esc(message));
            }
        }
    }
    x.push_str("  </testsuite>\n</testsuites>\n");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_escapes() {
        let cases = vec![
            Case { name: "a".into(), file: "t/a.toml".into(), time: 1.0, verdict: Verdict::Passed },
            Case {
                name: "b<&>".into(),
                file: "t/b.toml".into(),
                time: f64::NAN,
                verdict: Verdict::Failed { message: "x: expected \"1\", got 2".into(), details: "l1\nl2\u{1}".into() },
            },
            Case {
                name: "c".into(),
                file: "t/c.toml".into(),
                time: 0.5,
                verdict: Verdict::Error { message: "no".into() },
            },
        ];
        let x = report(&cases, "v1");
        assert!(x.contains("tests=\"3\" failures=\"1\" errors=\"1\" skipped=\"0\" time=\"1.500\""), "{x}");
        assert!(x.contains("name=\"b&lt;&amp;&gt;\""));
        assert!(x.contains("expected &quot;1&quot;"));
        assert!(x.contains("l1&#10;l2\u{fffd}"));
        assert_eq!(x.matches("<testcase").count(), 3);
    }
}
