//! Reading recordings back: decodes a `.rrd` with the rerun crate's decoder and summarises what it holds
//! (application id, entities, timelines, chunks, the `sim_time` range, whether the footer was written).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error("cannot open {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not a readable Rerun recording: {message}")]
    Decode { path: PathBuf, message: String },
}

/// What a `.rrd` holds.
#[derive(Clone, Debug, Default)]
pub struct RrdSummary {
    pub application_id: Option<String>,
    pub recording_id: Option<String>,
    pub messages: usize,
    pub chunks: usize,
    pub static_chunks: usize,
    pub rows: usize,
    /// Entity path -> number of chunks.
    pub entities: BTreeMap<String, usize>,
    pub timelines: BTreeSet<String>,
    /// Range of the `sim_time` timeline (seconds).
    pub sim_time: Option<(f64, f64)>,
    /// Range of the `step` timeline.
    pub steps: Option<(i64, i64)>,
    /// Whether the file ends with a footer (a finished recording).
    pub has_footer: bool,
    pub blueprint_messages: usize,
}

impl RrdSummary {
    pub fn has_entity(&self, path: &str) -> bool {
        let p = path.trim_start_matches('/');
        self.entities.keys().any(|e| e.trim_start_matches('/') == p)
    }

    /// Entities whose path starts with `prefix`.
    pub fn entities_under(&self, prefix: &str) -> Vec<&str> {
        let p = prefix.trim_start_matches('/');
        self.entities.keys().filter(|e| e.trim_start_matches('/').starts_with(p)).map(|s| s.as_str()).collect()
    }
}

/// Decodes every message of a `.rrd` file.
pub fn read_rrd(path: impl AsRef<Path>) -> Result<RrdSummary, InspectError> {
    let path = path.as_ref().to_path_buf();
    let file = std::fs::File::open(&path).map_err(|source| InspectError::Io { path: path.clone(), source })?;
    let bad = |m: String| InspectError::Decode { path: path.clone(), message: m };
    let mut it = DecoderApp::decode_eager(std::io::BufReader::new(file)).map_err(|e| bad(e.to_string()))?;
    let mut s = RrdSummary::default();
    for msg in it.by_ref() {
        let msg = msg.map_err(|e| bad(e.to_string()))?;
        s.messages += 1;
        match &msg {
            LogMsg::SetStoreInfo(info) => {
                if info.info.store_id.is_recording() {
                    s.application_id = Some(info.info.store_id.application_id().to_string());
                    s.recording_id = Some(info.info.store_id.recording_id().to_string());
                }
            }
            LogMsg::ArrowMsg(store, arrow) => {
                if !store.is_recording() {
                    s.blueprint_messages += 1;
                    continue;
                }
                let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| bad(e.to_string()))?;
                s.chunks += 1;
                s.rows += chunk.num_rows();
                if chunk.is_static() {
                    s.static_chunks += 1;
                }
                *s.entities.entry(chunk.entity_path().to_string()).or_default() += 1;
                for (name, col) in chunk.timelines() {
                    s.timelines.insert(name.to_string());
                    let r = col.time_range();
                    if name.as_str() == "sim_time" {
                        let (a, b) = (r.min().as_i64() as f64 * 1e-9, r.max().as_i64() as f64 * 1e-9);
                        s.sim_time = Some(s.sim_time.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
                    } else if name.as_str() == "step" {
                        let (a, b) = (r.min().as_i64(), r.max().as_i64());
                        s.steps = Some(s.steps.map_or((a, b), |(x, y)| (x.min(a), y.max(b))));
                    }
                }
            }
            LogMsg::BlueprintActivationCommand(_) => s.blueprint_messages += 1,
        }
    }
    s.has_footer = it.rrd_manifests().map(|m| !m.is_empty()).unwrap_or(false);
    Ok(s)
}
