//! Standard output that never panics: a reader that closes the pipe early (`kitchen-sim | head -1`) ends our
//! output quietly while the run goes on and finishes its files; any other write error (`> /dev/full`) is kept
//! and reported once, at the end, as an error exit.
//!
//! The first error is kept in a process-wide cell: standard output is itself process-wide, and threading a
//! handle through every command would not make it less so.

use std::io::Write;
use std::sync::OnceLock;

static STDOUT_ERROR: OnceLock<String> = OnceLock::new();

/// Writes formatted text to standard output, ignoring a closed pipe and keeping any other error.
pub fn write(args: std::fmt::Arguments<'_>) {
    if STDOUT_ERROR.get().is_some() {
        return;
    }
    let mut out = std::io::stdout().lock();
    if let Err(e) = out.write_fmt(args).and_then(|_| out.flush()) {
        let _ =
            STDOUT_ERROR.set(if e.kind() == std::io::ErrorKind::BrokenPipe { String::new() } else { e.to_string() });
    }
}

/// The first write error other than a closed pipe.
pub fn error() -> Option<&'static str> {
    STDOUT_ERROR.get().map(String::as_str).filter(|e| !e.is_empty())
}
