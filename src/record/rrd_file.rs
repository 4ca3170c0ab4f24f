//! The `.rrd` file writer behind the Rerun sink: a rerun [`LogSink`] that encodes the stream with rerun's own
//! encoder into an [`AtomicFile`], keeping the first write error (with its cause, e.g. "No space left on
//! device") so the run can stop at it, and renaming the file into place only once the footer is written.
//! Written here rather than using rerun's `FileSink`, which logs write errors instead of returning them and
//! writes straight to the final name.

use crate::record::rr;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::record::rr::LogMsg;
use crate::record::rr::re_log_encoding::{Encoder, EncodingOptions};
use crate::record::rr::sink::{LogSink, SinkFlushError};

use crate::output::AtomicFile;

struct State {
    encoder: Option<Encoder<BufWriter<File>>>,
    file: Option<AtomicFile>,
    error: Option<String>,
    /// A second handle on the temporary file, to make it durable as it grows (on the recording stream's
    /// thread), so that finishing only syncs the tail.
    sync: Option<File>,
    unsynced: u64,
}

/// Bytes written between syncs of the temporary file.
const SYNC_BYTES: u64 = 1 << 20;

/// The shared end of the writer: the sink half goes to the recording stream, this half finishes the file.
#[derive(Clone)]
pub struct RrdFile {
    state: Arc<Mutex<State>>,
    dest: PathBuf,
}

/// The half given to the recording stream.
pub struct RrdFileSink {
    state: Arc<Mutex<State>>,
}

impl RrdFile {
    /// Creates the temporary file beside `dest` and writes the stream header.
    pub fn create(dest: &Path) -> std::io::Result<(RrdFile, RrdFileSink)> {
        let (pending, file) = AtomicFile::create(dest)?;
        let encoder =
            Encoder::new_eager(rr::build_info().version, EncodingOptions::PROTOBUF_COMPRESSED, BufWriter::new(file))
                .map_err(std::io::Error::other)?;
        let sync = File::open(pending.tmp_path()).ok();
        let state =
            Arc::new(Mutex::new(State { encoder: Some(encoder), file: Some(pending), error: None, sync, unsynced: 0 }));
        Ok((RrdFile { state: state.clone(), dest: dest.to_path_buf() }, RrdFileSink { state }))
    }

    /// The first write error, if any.
    pub fn error(&self) -> Option<String> {
        self.state.lock().ok().and_then(|s| s.error.clone())
    }

    /// Writes the footer and renames the file into place; on an earlier write error the temporary file is
    /// removed and the destination left as it was.
    pub fn finish(&self) -> Result<(), String> {
        let mut s = self.state.lock().map_err(|_| "the recording writer panicked".to_string())?;
        let encoder = s.encoder.take();
        let file = s.file.take();
        if let Some(e) = s.error.clone() {
            if let Some(f) = file {
                f.discard();
            }
            return Err(format!(
                "{e}; {} was not written (any previous file of that name is unchanged)",
                self.dest.display()
            ));
        }
        let (Some(mut encoder), Some(file)) = (encoder, file) else {
            return Err("the recording was already finished".into());
        };
        let done = encoder
            .finish()
            .map_err(|e| e.to_string())
            .and_then(|_| encoder.into_inner().map_err(|e| e.to_string()))
            .and_then(|w| w.into_inner().map_err(|e| e.error().to_string()))
            .map(drop)
            .and_then(|_| file.commit().map_err(|e| format!("renaming into place: {e}")));
        if let Err(e) = &done {
            s.error = Some(e.clone());
        }
        done
    }
}

impl State {
    fn fail(&mut self, e: impl std::fmt::Display) {
        if self.error.is_none() {
            self.error = Some(e.to_string());
        }
    }
}

impl LogSink for RrdFileSink {
    fn send(&self, msg: LogMsg) {
        let Ok(mut s) = self.state.lock() else { return };
        if s.error.is_some() {
            return;
        }
        // Each message goes through to the file (a chunk: one entity's columns of a batch), so what a kill
        // leaves is what was sent.
        let written = match s.encoder.as_mut().map(|enc| enc.append(&msg).and_then(|n| enc.flush_blocking().map(|_| n)))
        {
            Some(Ok(n)) => n,
            Some(Err(e)) => return s.fail(e),
            None => return,
        };
        s.unsynced += written;
        if s.unsynced >= SYNC_BYTES {
            s.unsynced = 0;
            if let Some(Err(e)) = s.sync.as_ref().map(File::sync_data) {
                s.fail(e);
            }
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        let Ok(mut s) = self.state.lock() else { return Err(SinkFlushError::failed("the recording writer panicked")) };
        if let Some(e) = &s.error {
            return Err(SinkFlushError::failed(e.clone()));
        }
        if let Some(enc) = s.encoder.as_mut()
            && let Err(e) = enc.flush_blocking()
        {
            s.fail(&e);
            return Err(SinkFlushError::failed(e.to_string()));
        }
        Ok(())
    }
}
