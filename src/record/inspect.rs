//! Reading recordings back: decodes a `.rrd` with the rerun crate's decoder and an `.mcap` with the mcap crate's
//! reader, and summarises what each holds (entities or channels, timelines or log times, the plan and the
//! outcome, whether the file was finished), checking the MCAP's message counts against its summary section.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::record::rr::re_log_encoding::DecoderApp;
use crate::record::rr::{Chunk, LogMsg};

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
    /// Entity paths in the embedded blueprint (e.g. `view/<id>/EyeControls3D`).
    pub blueprint_entities: BTreeSet<String>,
    /// The last text logged to each `task/*` document (the plan, the summary, ...).
    pub task_text: BTreeMap<String, String>,
    /// The recording's name (its `RecordingInfo`).
    pub recording_name: Option<String>,
    /// Recording properties: `entity/field` -> text (e.g. `run/seed`).
    pub properties: BTreeMap<String, String>,
}

impl RrdSummary {
    pub fn has_entity(&self, path: &str) -> bool {
        let p = path.trim_start_matches('/');
        self.entities.keys().any(|e| e.trim_start_matches('/') == p)
    }

    /// Whether a robot link of that name is drawn (its entity sits in the link tree under `world/robot`).
    pub fn has_link(&self, link: &str) -> bool {
        self.entities
            .keys()
            .any(|e| e.trim_start_matches('/').starts_with("world/robot/") && e.ends_with(&format!("/{link}")))
    }

    /// Entities whose path starts with `prefix`.
    pub fn entities_under(&self, prefix: &str) -> Vec<&str> {
        let p = prefix.trim_start_matches('/');
        self.entities.keys().filter(|e| e.trim_start_matches('/').starts_with(p)).map(|s| s.as_str()).collect()
    }
}

/// Decodes every message of a `.rrd` file.
///
/// The decoder (rerun's, over arrow's IPC reader) trusts what it reads; a damaged file that makes it panic is
/// reported as damaged, not as a crash.
pub fn read_rrd(path: impl AsRef<Path>) -> Result<RrdSummary, InspectError> {
    let path = path.as_ref().to_path_buf();
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read_rrd_unguarded(&path))) {
        Ok(r) => r,
        Err(p) => {
            let why = p
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| p.downcast_ref::<String>().cloned())
                .unwrap_or_default();
            Err(InspectError::Decode { path, message: format!("its data is damaged (the decoder gave up: {why})") })
        }
    }
}

/// Walks an `.rrd`'s framing (stream headers, message headers with their lengths, stream footers) and returns
/// where the first message that does not fit in the file starts, if one does not. Rerun's decoder allocates a
/// message's length before reading it, so a damaged length (one flipped high bit: terabytes) would abort the
/// process: the file is decoded only up to that message, as a file cut short there (which it is, or it is
/// damaged there). Anything else odd is left to the decoder, which reads only fixed-size headers until it
/// finds its footing again.
fn check_framing(file: &std::fs::File) -> Result<Option<u64>, String> {
    use std::io::{Read, Seek, SeekFrom};
    const STREAM_HEADER: u64 = 12;
    const MESSAGE_HEADER: u64 = 16;
    let len = file.metadata().map_err(|e| e.to_string())?.len();
    let mut f = std::io::BufReader::new(file);
    f.seek(SeekFrom::Start(0)).map_err(|e| e.to_string())?;
    let mut pos = 0u64;
    let mut buf = [0u8; 16];
    while len - pos >= 8 {
        f.seek(SeekFrom::Start(pos)).map_err(|e| e.to_string())?;
        let n = (len - pos).min(16) as usize;
        f.read_exact(&mut buf[..n]).map_err(|e| e.to_string())?;
        if &buf[..4] == b"RRF2" {
            if &buf[4..8] == b"FOOT" {
                // A stream footer: 12 bytes and 20 per entry.
                if n < 12 {
                    return Ok(None);
                }
                let entries = u32::from_le_bytes([buf[8], buf[9], buf[10], buf[11]]) as u64;
                if entries > 1024 {
                    return Err(format!("its data is damaged (a stream footer at byte {pos} lists {entries} entries)"));
                }
                pos += 12 + 20 * entries;
            } else {
                pos += STREAM_HEADER;
            }
            continue;
        }
        if n < 16 {
            return Ok(None);
        }
        let kind = u64::from_le_bytes(buf[..8].try_into().unwrap_or_default());
        let size = u64::from_le_bytes(buf[8..16].try_into().unwrap_or_default());
        if kind > 3 {
            return Ok(None);
        }
        let left = len - pos - MESSAGE_HEADER;
        if size > left {
            return Ok(Some(pos));
        }
        pos += MESSAGE_HEADER + size;
    }
    Ok(None)
}

fn read_rrd_unguarded(path: &Path) -> Result<RrdSummary, InspectError> {
    let path = path.to_path_buf();
    let file = std::fs::File::open(&path).map_err(|error| InspectError::Io { path: path.clone(), error })?;
    let bad = |m: String| InspectError::Decode { path: path.clone(), message: m };
    let cut = check_framing(&file).map_err(bad)?;
    let mut file = file;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::Start(0)).map_err(|e| bad(e.to_string()))?;
    let mut it = DecoderApp::decode_eager(std::io::BufReader::new(std::io::Read::take(file, cut.unwrap_or(u64::MAX))))
        .map_err(|e| bad(e.to_string()))?;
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
                    if let Ok(chunk) = Chunk::from_arrow_msg(arrow) {
                        s.blueprint_entities
                            .insert(chunk.entity_path().to_string().trim_start_matches('/').to_string());
                    }
                    continue;
                }
                let chunk = Chunk::from_arrow_msg(arrow).map_err(|e| bad(e.to_string()))?;
                s.chunks += 1;
                s.rows += chunk.num_rows();
                if chunk.is_static() {
                    s.static_chunks += 1;
                }
                let entity = chunk.entity_path().to_string();
                if let Some(rest) = entity.trim_start_matches('/').strip_prefix("__properties") {
                    for desc in chunk.component_descriptors() {
                        let Some(text) = chunk
                            .iter_slices::<String>(desc.component)
                            .last()
                            .and_then(|v| v.last().map(|t| t.to_string()))
                        else {
                            continue;
                        };
                        let field = desc.component.as_str();
                        if rest.is_empty() && field.ends_with(":name") {
                            s.recording_name = Some(text);
                        } else if !rest.is_empty() {
                            s.properties.insert(format!("{}/{field}", rest.trim_start_matches('/')), text);
                        }
                    }
                }
                if entity.trim_start_matches('/').starts_with("task/") {
                    for desc in chunk.component_descriptors() {
                        if desc.component.as_str() == "TextDocument:text"
                            && let Some(text) = chunk
                                .iter_slices::<String>(desc.component)
                                .last()
                                .and_then(|v| v.last().map(|t| t.to_string()))
                        {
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
    s.has_footer = it.rrd_manifests().map(|m| !m.is_empty()).unwrap_or(false)
        && footer_is_exact(&path).map_err(|error| InspectError::Io { path: path.clone(), error })?;
    Ok(s)
}

/// Whether the file ends exactly with a stream footer (`RRF2` `FOOT`, one entry) that points at the RRD
/// footer right before it, with a matching checksum: a file cut short by even one byte fails this.
fn footer_is_exact(path: &Path) -> std::io::Result<bool> {
    use crate::record::rr::re_log_encoding::StreamFooter;
    use std::io::{Read, Seek, SeekFrom};
    let mut f = std::fs::File::open(path)?;
    let len = f.metadata()?.len();
    let tail_len = StreamFooter::ENCODED_SIZE_BYTES as u64;
    if len < tail_len + 4 {
        return Ok(false);
    }
    f.seek(SeekFrom::Start(len - tail_len))?;
    let mut tail = vec![0u8; tail_len as usize];
    f.read_exact(&mut tail)?;
    let word = |i: usize| u64::from_le_bytes(tail[i..i + 8].try_into().unwrap_or([0; 8]));
    let (start, span, crc) = (word(0), word(8), u32::from_le_bytes(tail[16..20].try_into().unwrap_or([0; 4])));
    if &tail[20..24] != b"RRF2" || &tail[24..28] != b"FOOT" || tail[28..32] != 1u32.to_le_bytes() {
        return Ok(false);
    }
    if start.checked_add(span) != Some(len - tail_len) || span > 256 << 20 {
        return Ok(false);
    }
    f.seek(SeekFrom::Start(start))?;
    let mut footer = vec![0u8; span as usize];
    f.read_exact(&mut footer)?;
    Ok(StreamFooter::compute_crc(&footer) == crc)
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

/// Largest record (or uncompressed chunk) a file may claim: a corrupt length must not become an allocation.
const MAX_RECORD_BYTES: usize = 256 << 20;

/// Reads every record of an `.mcap` file as a stream (the mcap crate's sans-io reader: constant memory but
/// for one chunk at a time), and compares the message counts with its summary. Record lengths are held to
/// `MAX_RECORD_BYTES` and chunk checksums are checked before a chunk's records are read, so a damaged file
/// is reported where it goes wrong instead of being trusted.
pub fn read_mcap(path: impl AsRef<Path>) -> Result<McapSummary, InspectError> {
    use foxglove::Decode;
    use mcap::records::Record;
    use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
    use std::io::Read;
    let path = path.as_ref().to_path_buf();
    let io = |error| InspectError::Io { path: path.clone(), error };
    let bad = |m: String| InspectError::Mcap { path: path.clone(), message: m };
    let meta = std::fs::metadata(&path).map_err(io)?;
    if !meta.is_file() {
        return Err(bad("it is not a regular file".into()));
    }
    let mut file = std::io::BufReader::new(std::fs::File::open(&path).map_err(io)?);
    let mut magic = [0u8; 8];
    if file.read_exact(&mut magic).is_err() || magic != *mcap::MAGIC {
        return Err(bad("it does not start with the MCAP magic".into()));
    }
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(MAX_RECORD_BYTES),
    );
    let mut s = McapSummary { monotonic: true, ..Default::default() };
    let mut schemas: BTreeMap<u16, (String, String)> = BTreeMap::new();
    // Channel id -> (topic, message encoding, schema id).
    let mut channels: BTreeMap<u16, (String, String, u16)> = BTreeMap::new();
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let mut stated: Option<BTreeMap<u16, u64>> = None;
    let mut last = 0u64;
    let mut footer = false;
    while let Some(event) = reader.next_event() {
        let record = match event {
            Err(e) => {
                s.read_error = Some(format!("reading stopped after {} messages: {e}", s.messages));
                break;
            }
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let got = file.read(reader.insert(n)).map_err(io)?;
                reader.notify_read(got);
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => {
                    s.read_error = Some(format!("reading stopped after {} messages: {e}", s.messages));
                    break;
                }
            },
        };
        match record {
            Record::Header(h) => {
                s.library = h.library;
                s.profile = h.profile;
            }
            Record::Schema { header, .. } => {
                schemas.insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => {
                channels.entry(c.id).or_insert((c.topic, c.message_encoding, c.schema_id));
            }
            Record::Message { header, data } => {
                s.messages += 1;
                let t = header.log_time;
                if t < last {
                    s.monotonic = false;
                }
                last = t;
                s.log_time = Some(s.log_time.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
                *counts.entry(header.channel_id).or_default() += 1;
                if let Some((topic, _, sid)) = channels.get(&header.channel_id)
                    && topic.starts_with("/task/")
                    && schemas.get(sid).is_some_and(|sc| sc.0 == "foxglove.Log")
                    && let Ok(log) = foxglove::messages::Log::decode(&data[..])
                {
                    s.task_text.insert(topic.clone(), log.message);
                }
            }
            Record::Statistics(st) => {
                s.has_summary = true;
                s.chunks = st.chunk_count;
                stated = Some(st.channel_message_counts);
            }
            Record::Metadata(m) => {
                s.metadata.insert(m.name, m.metadata);
            }
            Record::Footer(_) => footer = true,
            Record::Unknown { opcode: 0, .. } => {
                // Opcode 0 is reserved: zeros where records should be (a preallocated or damaged file).
                s.read_error =
                    Some(format!("reading stopped after {} messages: a record with opcode 0x00", s.messages));
                break;
            }
            _ => {}
        }
    }
    if !footer {
        s.has_summary = false;
        s.read_error.get_or_insert_with(|| "the file ends before its footer".into());
    }
    for (id, (topic, encoding, sid)) in &channels {
        s.channels.push(McapChannel {
            topic: topic.clone(),
            message_encoding: encoding.clone(),
            schema: schemas.get(sid).cloned(),
            messages: counts.get(id).copied().unwrap_or(0),
            summary_messages: stated.as_ref().and_then(|m| m.get(id).copied()),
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
