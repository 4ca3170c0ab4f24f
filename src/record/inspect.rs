//! Reading recordings back: decodes a `.rrd` with the rerun crate's decoder and an `.mcap` with the mcap crate's
//! reader, and summarises what each holds (entities or channels, timelines or log times, the plan and the
//! outcome, whether the file was finished), checking the MCAP's message counts against its summary section.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// Why a recording could not be read.
#[derive(Debug, thiserror::Error)]
pub enum InspectError {
    #[error("cannot open {path}: {error}")]
    Io {
        path: PathBuf,
        /// The reason (in the message itself, so an error chain does not repeat it).
        error: std::io::Error,
    },
    #[error("{path} is not a readable Rerun recording: {message}")]
    Decode { path: PathBuf, message: String },
    #[error("{path} is not a readable MCAP file: {message}")]
    Mcap { path: PathBuf, message: String },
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
    /// The last text logged to each `task/*` document (the plan, the summary, ...).
    pub task_text: BTreeMap<String, String>,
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
    let file = std::fs::File::open(&path).map_err(|error| InspectError::Io { path: path.clone(), error })?;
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
                let entity = chunk.entity_path().to_string();
                if entity.trim_start_matches('/').starts_with("task/") {
                    for desc in chunk.component_descriptors() {
                        if desc.component.as_str() == "TextDocument:text" {
                            if let Some(text) = chunk
                                .iter_slices::<String>(desc.component)
                                .last()
                                .and_then(|v| v.last().map(|t| t.to_string()))
                            {
                                s.task_text.insert(entity.trim_start_matches('/').to_string(), text);
                            }
                        }
                    }
                }
                *s.entities.entry(entity).or_default() += 1;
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

/// One MCAP channel.
#[derive(Clone, Debug, Default)]
pub struct McapChannel {
    pub topic: String,
    pub message_encoding: String,
    /// `None` when the channel has no schema.
    pub schema: Option<(String, String)>,
    /// Messages read from the file.
    pub messages: u64,
    /// Messages the summary section's statistics claim.
    pub summary_messages: Option<u64>,
}

/// What an `.mcap` holds.
#[derive(Clone, Debug, Default)]
pub struct McapSummary {
    pub library: String,
    pub profile: String,
    /// Whether the file has a summary section with statistics (a finished file).
    pub has_summary: bool,
    pub chunks: u32,
    pub messages: u64,
    /// First and last log time (ns).
    pub log_time: Option<(u64, u64)>,
    /// Whether log times never decrease in file order.
    pub monotonic: bool,
    pub channels: Vec<McapChannel>,
    /// Metadata records: name -> key -> value.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The last `foxglove.Log` text on each `/task/*` channel.
    pub task_text: BTreeMap<String, String>,
    /// Where reading stopped short, if it did.
    pub read_error: Option<String>,
}

/// Reads every message of an `.mcap` file (with the mcap crate) and compares the counts with its summary.
pub fn read_mcap(path: impl AsRef<Path>) -> Result<McapSummary, InspectError> {
    use foxglove::Decode;
    let path = path.as_ref().to_path_buf();
    let bytes = std::fs::read(&path).map_err(|error| InspectError::Io { path: path.clone(), error })?;
    let bad = |m: String| InspectError::Mcap { path: path.clone(), message: m };
    let mut s = McapSummary { monotonic: true, ..Default::default() };
    if bytes.len() < 8 || &bytes[..8] != mcap::MAGIC {
        return Err(bad("it does not start with the MCAP magic".into()));
    }
    // A file that was not finished has no summary (or no end magic): read what is there and say so.
    let summary = match mcap::Summary::read(&bytes) {
        Ok(x) => x,
        Err(e) => {
            s.read_error = Some(format!("no readable summary section ({e})"));
            None
        }
    };
    if let Some(sum) = &summary {
        s.has_summary = sum.stats.is_some();
        if let Some(st) = &sum.stats {
            s.chunks = st.chunk_count;
        }
        for idx in &sum.metadata_indexes {
            let m = mcap::read::metadata(&bytes, idx).map_err(|e| bad(e.to_string()))?;
            s.metadata.insert(m.name, m.metadata);
        }
    }
    // The header is the first record.
    if let Ok(mut reader) =
        mcap::read::LinearReader::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
        && let Some(Ok(mcap::records::Record::Header(h))) = reader.next()
    {
        s.library = h.library;
        s.profile = h.profile;
    }
    let mut counts: BTreeMap<u16, (Arc<mcap::Channel<'_>>, u64)> = BTreeMap::new();
    let mut last = 0u64;
    for m in mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
        .map_err(|e| bad(e.to_string()))?
    {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                s.read_error.get_or_insert(format!("reading stopped after {} messages: {e}", s.messages));
                break;
            }
        };
        s.messages += 1;
        if m.log_time < last {
            s.monotonic = false;
        }
        last = m.log_time;
        s.log_time = Some(s.log_time.map_or((m.log_time, m.log_time), |(a, b)| (a.min(m.log_time), b.max(m.log_time))));
        counts.entry(m.channel.id).or_insert_with(|| (m.channel.clone(), 0)).1 += 1;
        if m.channel.topic.starts_with("/task/")
            && m.channel.schema.as_ref().is_some_and(|sc| sc.name == "foxglove.Log")
        {
            if let Ok(log) = foxglove::messages::Log::decode(&m.data[..]) {
                s.task_text.insert(m.channel.topic.clone(), log.message);
            }
        }
    }
    let stats = summary.as_ref().and_then(|x| x.stats.as_ref());
    let mut ids: Vec<u16> = counts.keys().copied().collect();
    if let Some(sum) = &summary {
        for id in sum.channels.keys() {
            if !ids.contains(id) {
                ids.push(*id);
            }
        }
    }
    ids.sort();
    for id in ids {
        let ch = counts
            .get(&id)
            .map(|c| c.0.clone())
            .or_else(|| summary.as_ref().and_then(|x| x.channels.get(&id).cloned()));
        let Some(ch) = ch else { continue };
        s.channels.push(McapChannel {
            topic: ch.topic.clone(),
            message_encoding: ch.message_encoding.clone(),
            schema: ch.schema.as_ref().map(|sc| (sc.name.clone(), sc.encoding.clone())),
            messages: counts.get(&id).map_or(0, |c| c.1),
            summary_messages: stats.and_then(|st| st.channel_message_counts.get(&id).copied()),
        });
    }
    Ok(s)
}

impl McapSummary {
    /// Problems a reader would trip over (empty when the file is complete and consistent).
    pub fn problems(&self) -> Vec<String> {
        let mut v = Vec::new();
        if let Some(e) = &self.read_error {
            v.push(e.clone());
        }
        if !self.has_summary {
            v.push("no summary section with statistics (the file was not finished)".into());
        }
        if !self.monotonic {
            v.push("log times go backwards".into());
        }
        for c in &self.channels {
            if c.schema.is_none() {
                v.push(format!("{} has no schema", c.topic));
            }
            if c.summary_messages.is_some_and(|n| n != c.messages) {
                v.push(format!(
                    "{}: {} messages, the summary says {}",
                    c.topic,
                    c.messages,
                    c.summary_messages.unwrap_or(0)
                ));
            }
        }
        v
    }
}
