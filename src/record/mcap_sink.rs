//! The MCAP sink: Foxglove's well-known schemas, protobuf-encoded with the schemas embedded (the `foxglove`
//! crate's message types and descriptors, written with the `mcap` crate), zstd-compressed chunks, and a summary
//! section with statistics. Channels:
//!
//! - `/tf` (`foxglove.FrameTransforms`): `world` -> each drawer and box, `world` -> the robot's root link, and
//!   every URDF joint's parent link -> child link, fixed joints included, per logged frame;
//! - `/scene` (`foxglove.SceneUpdate`): the fixtures in `world`, and the drawers, boxes and robot links as
//!   frame-locked entities in their own frames, once at the start;
//! - `/joint_states` (`foxglove.JointStates`): arm, fingers, base and drawers;
//! - `/log`, `/task/plan`, `/task/action`, `/task/state`, `/task/summary` (`foxglove.Log`);
//! - `/motion/paths` (`foxglove.SceneUpdate`): planned and executed TCP paths, search trees;
//! - `/points/<frame>` (`foxglove.PointCloud`): the same bodies as surface points with their colours, one topic
//!   per frame (`world` for the fixtures, each drawer, box and robot link in its own), once at the start. Rerun's
//!   MCAP importer draws point clouds in the frames `/tf` moves, but not SceneUpdate or a URDF, so this is what it
//!   shows of the kitchen and the robot; the Foxglove layout in `assets/foxglove/` hides them;
//! - `/robot_description` (`std_msgs/msg/String`, ros2msg schema, CDR message): the robot's URDF for viewers
//!   that draw it (Rerun's MCAP importer, Foxglove's URDF layer), with capsules drawn as a cylinder and two
//!   spheres (URDF viewers do not all know capsules).
//!
//! The writer (chunking, zstd, indexes) runs on its own thread once the scene is written, fed batches of 64
//! messages over a bounded queue that blocks when full, so no message is lost; it also encodes each frame's
//! `/tf` and `/joint_states` from the frame's poses and scalars, so the simulation neither encodes nor
//! compresses. Message headers (sequence, time) are still assigned in order on the simulation's thread.
//!
//! Log and publish times, and every message stamp, are simulated time in nanoseconds from the epoch t = 0 at the
//! run's first step (not wall-clock time, so a run records the same times on any machine). `/joint_states` carries
//! position, velocity and effort (the motor's force law at the step) for the arm joints. The outcome is written as
//! a final log line and as metadata.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use foxglove::Encode;
use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, FrameTransform, FrameTransforms, JointState, JointStates, LinePrimitive,
    Log, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, Timestamp, Vector3, line_primitive,
    log::Level as FgLevel,
};

use super::geometry::{Geometry, SceneGeometry, Source};
use super::{Event, Frame, Level, Outcome, PathKind, RecordError, Sink};
use crate::math::{DVec3, Iso};
use crate::output::AtomicFile;
use crate::scene::ShapeSpec;

/// One message for the writer thread: encoded, or a frame it encodes itself (the transforms and joint states
/// of a frame are most of the encoding work, and the simulation need not wait for it).
enum Item {
    Message(mcap::records::MessageHeader, Vec<u8>),
    /// The headers of the frame's `/tf` and `/joint_states` messages, and the frame.
    Frame(mcap::records::MessageHeader, mcap::records::MessageHeader, Box<Frame>),
}

/// What the writer thread is asked to do.
enum Cmd {
    Messages(Vec<Item>),
    Flush,
    Finish(mcap::records::Metadata),
}

/// Batches of messages the simulation may be ahead of the writer thread by; past that, sending blocks
/// (back-pressure: no message is dropped).
const QUEUE: usize = 64;

/// Messages sent to the writer thread at a time (one hand-over per batch, not per message: waking the writer
/// for each message cost the simulation more than encoding it).
const BATCH: usize = 64;

/// The writer thread: writes, chunks and compresses; keeps the first error (with its cause).
struct Worker {
    tx: std::sync::mpsc::SyncSender<Cmd>,
    pending: Vec<Item>,
    handle: std::thread::JoinHandle<Result<(), String>>,
    failed: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

fn chain(e: &dyn std::error::Error) -> String {
    let mut message = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        message.push_str(&format!(": {c}"));
        cause = c.source();
    }
    message
}

impl Worker {
    /// Starts the writer thread; `sync` is a second handle on the file, synced at each write-through so that
    /// finishing the file only syncs its tail.
    fn start(mut w: mcap::Writer<BufWriter<File>>, sync: Option<File>, enc: FrameEncoder) -> std::io::Result<Worker> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Cmd>(QUEUE);
        let failed = std::sync::Arc::new(std::sync::Mutex::new(None::<String>));
        let seen = failed.clone();
        let fail = move |e: String| {
            if let Ok(mut f) = seen.lock()
                && f.is_none()
            {
                *f = Some(e);
            }
        };
        let handle = std::thread::Builder::new().name("mcap-writer".into()).spawn(move || {
            let mut ok = true;
            for cmd in rx {
                match cmd {
                    Cmd::Messages(batch) if ok => {
                        for item in batch {
                            let r = match item {
                                Item::Message(h, data) => w.write_to_known_channel(&h, &data),
                                Item::Frame(tf, joints, frame) => {
                                    let (a, b) = enc.encode(&frame);
                                    w.write_to_known_channel(&tf, &a)
                                        .and_then(|_| w.write_to_known_channel(&joints, &b))
                                }
                            };
                            if let Err(e) = r {
                                ok = false;
                                fail(chain(&e));
                                break;
                            }
                        }
                    }
                    Cmd::Flush if ok => {
                        if let Err(e) = w.flush() {
                            ok = false;
                            fail(chain(&e));
                        } else if let Some(Err(e)) = sync.as_ref().map(File::sync_data) {
                            ok = false;
                            fail(e.to_string());
                        }
                    }
                    Cmd::Finish(meta) => {
                        // Finish the file even after a failed message: the summary is what readers need.
                        let r = w
                            .write_metadata(&meta)
                            .and_then(|_| w.finish().map(drop))
                            .map_err(|e| chain(&e))
                            .and_then(|_| w.into_inner().into_inner().map(drop).map_err(|e| e.error().to_string()));
                        if let Err(e) = &r {
                            fail(e.clone());
                        }
                        return if ok { r } else { Err("an earlier write failed".into()) };
                    }
                    _ => {}
                }
            }
            Err("the recording was dropped unfinished".into())
        })?;
        Ok(Worker { tx, pending: Vec::with_capacity(BATCH), handle, failed })
    }

    fn error(&self) -> Option<String> {
        self.failed.lock().ok().and_then(|f| f.clone())
    }

    /// Queues a message; every [`BATCH`] messages go to the writer (blocking while it is [`QUEUE`] batches
    /// behind). Returns the writer's first error.
    fn message(&mut self, item: Item) -> Result<(), String> {
        self.pending.push(item);
        if self.pending.len() >= BATCH { self.command(None) } else { Ok(()) }
    }

    /// Sends the queued messages, then `cmd`.
    fn command(&mut self, cmd: Option<Cmd>) -> Result<(), String> {
        if let Some(e) = self.error() {
            return Err(e);
        }
        let stopped = |_| "the writer thread stopped".to_string();
        if !self.pending.is_empty() {
            let batch = std::mem::replace(&mut self.pending, Vec::with_capacity(BATCH));
            self.tx.send(Cmd::Messages(batch)).map_err(stopped)?;
        }
        match cmd {
            Some(c) => self.tx.send(c).map_err(stopped),
            None => Ok(()),
        }
    }
}

/// Sim time between write-throughs of the current chunk (s).
const FLUSH_SECONDS: f64 = 2.0;

/// The channels, by role.
#[derive(Clone, Copy, Debug, Default)]
struct Channels {
    tf: u16,
    scene: u16,
    joints: u16,
    log: u16,
    plan: u16,
    action: u16,
    state: u16,
    summary: u16,
    paths: u16,
    robot: u16,
}

/// How to pose one URDF joint's child from its parent.
#[derive(Clone, Debug)]
struct TfJoint {
    parent: String,
    child: String,
    /// The child's index in the frame's poses, if the simulation has a body for it.
    child_body: Option<usize>,
    /// The joint origin, for fixed joints whose child has no body of its own.
    origin: Iso,
    fixed: bool,
}

/// Encodes a frame's `/tf` (FrameTransforms) and `/joint_states` (JointStates) messages; lives on the writer
/// thread once the scene is written.
#[derive(Clone, Default)]
struct FrameEncoder {
    /// Frame pose index -> (parent frame, child frame) for `world`-rooted bodies (drawers, boxes).
    world_bodies: Vec<(usize, String)>,
    tf_joints: Vec<TfJoint>,
    /// The robot's root link and its pose index.
    root: Option<(String, usize)>,
    /// (joint name, indices into the frame's scalars of its position, velocity and effort) for `/joint_states`.
    joint_scalars: Vec<(String, usize, Option<usize>, Option<usize>)>,
}

/// A message's protobuf bytes (into a growing buffer, which cannot run out of room).
fn encoded<T: Encode>(msg: &T) -> Vec<u8> {
    let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
    let _ = msg.encode(&mut buf);
    buf
}

impl FrameEncoder {
    /// The frame's `/tf` and `/joint_states` messages, encoded.
    fn encode(&self, frame: &Frame) -> (Vec<u8>, Vec<u8>) {
        let ns = nanos(frame.time);
        let tf = |parent: &str, child: &str, p: &Iso| FrameTransform {
            timestamp: stamp(ns),
            parent_frame_id: parent.to_string(),
            child_frame_id: child.to_string(),
            translation: Some(Vector3 { x: p.translation.x, y: p.translation.y, z: p.translation.z }),
            rotation: Some(Quaternion { x: p.rotation.x, y: p.rotation.y, z: p.rotation.z, w: p.rotation.w }),
        };
        let mut msg = FrameTransforms::default();
        for (k, name) in &self.world_bodies {
            if let Some(p) = frame.poses.get(*k) {
                msg.transforms.push(tf("world", name, p));
            }
        }
        let mut world: BTreeMap<&str, Iso> = BTreeMap::new();
        if let Some((root, k)) = &self.root
            && let Some(p) = frame.poses.get(*k)
        {
            world.insert(root.as_str(), *p);
            if root != "world" {
                msg.transforms.push(tf("world", root, p));
            }
        }
        for j in &self.tf_joints {
            let Some(parent) = world.get(j.parent.as_str()).copied() else { continue };
            let child = match j.child_body.and_then(|k| frame.poses.get(k)) {
                Some(p) => *p,
                None if j.fixed => parent * j.origin,
                None => continue,
            };
            world.insert(j.child.as_str(), child);
            msg.transforms.push(tf(&j.parent, &j.child, &(parent.inverse() * child)));
        }
        let tf_bytes = encoded(&msg);
        let joints = JointStates {
            timestamp: stamp(ns),
            joints: self
                .joint_scalars
                .iter()
                .map(|(name, i, v, e)| JointState {
                    name: name.clone(),
                    position: frame.scalars.get(*i).copied(),
                    velocity: v.and_then(|k| frame.scalars.get(k).copied()),
                    effort: e.and_then(|k| frame.scalars.get(k).copied()),
                    ..Default::default()
                })
                .collect(),
        };
        (tf_bytes, encoded(&joints))
    }
}

/// Writes an `.mcap` file.
pub struct McapSink {
    path: PathBuf,
    /// The temporary file the writer fills; renamed to `path` when the recording is finished.
    pending: Option<AtomicFile>,
    /// The first write error: the file is then not renamed into place.
    failed: Option<String>,
    /// After `begin`, the writer lives on this thread (compression and chunking off the simulation's thread).
    worker: Option<Worker>,
    /// Sim time of the last write-through (s).
    flushed_at: f64,
    writer: Option<mcap::Writer<BufWriter<File>>>,
    ch: Channels,
    sequence: u32,
    enc: FrameEncoder,
    last_time: u64,
}

fn err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Write { path: path.to_path_buf(), message: e.to_string() }
}

/// An error with its causes (the mcap crate's I/O errors name the cause only in their source: "No space left").
fn merr(path: &Path, e: impl std::error::Error) -> RecordError {
    err(path, chain(&e))
}

fn nanos(time: f64) -> u64 {
    (time.max(0.0) * 1e9).round() as u64
}

fn stamp(ns: u64) -> Option<Timestamp> {
    Some(Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32))
}

fn pose(p: &Iso) -> Option<Pose> {
    let q = p.rotation;
    Some(Pose {
        position: Some(Vector3 { x: p.translation.x, y: p.translation.y, z: p.translation.z }),
        orientation: Some(Quaternion { x: q.x, y: q.y, z: q.z, w: q.w }),
    })
}

fn color(c: [f64; 3]) -> Option<Color> {
    Some(Color { r: c[0], g: c[1], b: c[2], a: 1.0 })
}

/// Adds one primitive to a scene entity (capsules as a cylinder and two spheres).
fn add_primitive(e: &mut SceneEntity, g: &Geometry, at: &Iso) {
    let p = *at * g.local;
    match g.shape {
        ShapeSpec::Box(s) => e.cubes.push(CubePrimitive {
            pose: pose(&p),
            size: Some(Vector3 { x: s[0], y: s[1], z: s[2] }),
            color: color(g.color),
        }),
        ShapeSpec::Cylinder { radius, length } => e.cylinders.push(CylinderPrimitive {
            pose: pose(&p),
            size: Some(Vector3 { x: 2.0 * radius, y: 2.0 * radius, z: length }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: color(g.color),
        }),
        ShapeSpec::Sphere(r) => e.spheres.push(SpherePrimitive {
            pose: pose(&p),
            size: Some(Vector3 { x: 2.0 * r, y: 2.0 * r, z: 2.0 * r }),
            color: color(g.color),
        }),
        ShapeSpec::Capsule { radius, length } => {
            e.cylinders.push(CylinderPrimitive {
                pose: pose(&p),
                size: Some(Vector3 { x: 2.0 * radius, y: 2.0 * radius, z: length }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: color(g.color),
            });
            for s in [-0.5, 0.5] {
                let c = p * Iso::from_translation(DVec3::new(0.0, 0.0, s * length));
                e.spheres.push(SpherePrimitive {
                    pose: pose(&c),
                    size: Some(Vector3 { x: 2.0 * radius, y: 2.0 * radius, z: 2.0 * radius }),
                    color: color(g.color),
                });
            }
        }
    }
}

/// The robot's URDF as viewers draw it: capsule visuals replaced by a cylinder and two spheres, collision
/// geometry left out.
pub fn viewer_urdf(urdf_xml: &str) -> Option<String> {
    use urdf_rs::{Geometry as G, Pose as P, Vec3, Visual};
    let mut robot = urdf_rs::read_from_string(urdf_xml).ok()?;
    for link in &mut robot.links {
        link.collision.clear();
        let mut visuals = Vec::new();
        for v in link.visual.drain(..) {
            match v.geometry {
                G::Capsule { radius, length } => {
                    let o = Iso::from_xyz_rpy(v.origin.xyz.0, v.origin.rpy.0);
                    visuals.push(Visual { geometry: G::Cylinder { radius, length }, ..v.clone() });
                    for s in [-0.5, 0.5] {
                        let c = o * Iso::from_translation(DVec3::new(0.0, 0.0, s * length));
                        visuals.push(Visual {
                            geometry: G::Sphere { radius },
                            origin: P { xyz: Vec3(c.translation.to_array()), rpy: v.origin.rpy },
                            ..v.clone()
                        });
                    }
                }
                _ => visuals.push(v),
            }
        }
        link.visual = visuals;
    }
    urdf_rs::write_to_string(&robot).ok()
}

/// A `std_msgs/msg/String` in CDR (little endian): the encapsulation header, then the length with the
/// terminating NUL, the bytes and the NUL.
fn cdr_string(s: &str) -> Vec<u8> {
    let mut out = vec![0x00, 0x01, 0x00, 0x00];
    out.extend(((s.len() + 1) as u32).to_le_bytes());
    out.extend(s.as_bytes());
    out.push(0);
    out
}

impl McapSink {
    /// Creates the file under a temporary name beside `path` (the header is written now, so a bad path fails
    /// before the run starts); it takes its name when the recording is finished.
    pub fn create(path: impl AsRef<Path>) -> Result<McapSink, RecordError> {
        let path = path.as_ref().to_path_buf();
        let (pending, file) = AtomicFile::create(&path).map_err(|e| merr(&path, e))?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(1)
            // Compress on the writer's own thread: zstd's worker pool (one thread per core by default) would
            // compete with the simulation for the cores.
            .compression_threads(0)
            .library(format!("kitchen-sim {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|e| merr(&path, e))?;
        Ok(McapSink {
            path,
            pending: Some(pending),
            failed: None,
            worker: None,
            flushed_at: 0.0,
            writer: Some(writer),
            ch: Channels::default(),
            sequence: 0,
            enc: FrameEncoder::default(),
            last_time: 0,
        })
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, RecordError> {
        let path = self.path.clone();
        self.writer.as_mut().ok_or_else(|| err(&path, "the recording is already finished"))
    }

    fn channel<T: Encode>(&mut self, topic: &str) -> Result<u16, RecordError> {
        let schema = T::get_schema().ok_or_else(|| err(&self.path, format!("no schema for {topic}")))?;
        let encoding = T::get_message_encoding();
        let path = self.path.clone();
        let w = self.writer()?;
        let sid = w.add_schema(&schema.name, &schema.encoding, &schema.data).map_err(|e| merr(&path, e))?;
        w.add_channel(sid, topic, &encoding, &BTreeMap::new()).map_err(|e| merr(&path, e))
    }

    /// The next message's header: its sequence number, and its time (log times never go back: events can be
    /// stamped at the last frame's time).
    fn header(&mut self, channel: u16, ns: u64) -> mcap::records::MessageHeader {
        let t = ns.max(self.last_time);
        self.last_time = t;
        self.sequence += 1;
        mcap::records::MessageHeader { channel_id: channel, sequence: self.sequence, log_time: t, publish_time: t }
    }

    fn write_raw(&mut self, channel: u16, ns: u64, data: &[u8]) -> Result<(), RecordError> {
        let header = self.header(channel, ns);
        let path = self.path.clone();
        if let Some(wk) = &mut self.worker {
            let r = wk.message(Item::Message(header, data.to_vec())).map_err(|e| err(&path, e));
            return self.note(r);
        }
        let r = self.writer()?.write_to_known_channel(&header, data).map_err(|e| merr(&path, e));
        self.note(r)
    }

    /// Keeps the first write error (the file will not be renamed into place) and passes the result on.
    fn note<T>(&mut self, r: Result<T, RecordError>) -> Result<T, RecordError> {
        if let Err(RecordError::Write { message, .. }) = &r
            && self.failed.is_none()
        {
            self.failed = Some(message.clone());
        }
        r
    }

    fn write<T: Encode>(&mut self, channel: u16, ns: u64, msg: &T) -> Result<(), RecordError> {
        let mut buf = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut buf).map_err(|e| err(&self.path, e))?;
        self.write_raw(channel, ns, &buf)
    }

    fn log(&mut self, channel: u16, ns: u64, level: FgLevel, name: &str, text: &str) -> Result<(), RecordError> {
        let msg = Log {
            timestamp: stamp(ns),
            level: level as i32,
            message: text.to_string(),
            name: name.to_string(),
            file: String::new(),
            line: 0,
        };
        self.write(channel, ns, &msg)
    }

    /// The bodies as surface points, one `foxglove.PointCloud` per frame (see the module doc).
    fn write_points(&mut self, scene: &SceneGeometry) -> Result<(), RecordError> {
        use foxglove::messages::packed_element_field::NumericType;
        let mut frames: Vec<(String, Vec<Geometry>, f64)> = Vec::new();
        for b in &scene.bodies {
            let (frame, at, spacing) = match b.source {
                Source::Static => ("world".to_string(), b.pose, 0.04),
                _ => (b.name.clone(), Iso::IDENTITY, 0.012),
            };
            let geometry = b.geometry.iter().map(|g| Geometry { local: at * g.local, ..g.clone() });
            match frames.iter_mut().find(|f| f.0 == frame) {
                Some(f) => f.1.extend(geometry),
                None => frames.push((frame, geometry.collect(), spacing)),
            }
        }
        let field = |name: &str, offset: u32, t: NumericType| foxglove::messages::PackedElementField {
            name: name.to_string(),
            offset,
            r#type: t as i32,
        };
        let fields = vec![
            field("x", 0, NumericType::Float32),
            field("y", 4, NumericType::Float32),
            field("z", 8, NumericType::Float32),
            field("red", 12, NumericType::Uint8),
            field("green", 13, NumericType::Uint8),
            field("blue", 14, NumericType::Uint8),
            field("alpha", 15, NumericType::Uint8),
        ];
        for (frame, geometry, spacing) in frames {
            let points = super::points::surface_points(&geometry, spacing);
            if points.is_empty() {
                continue;
            }
            let mut data = Vec::with_capacity(points.len() * 16);
            for (p, c) in &points {
                for v in [p.x, p.y, p.z] {
                    data.extend_from_slice(&(v as f32).to_le_bytes());
                }
                data.extend(c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8));
                data.push(255);
            }
            let cloud = foxglove::messages::PointCloud {
                timestamp: stamp(0),
                frame_id: frame.clone(),
                pose: pose(&Iso::IDENTITY),
                point_stride: 16,
                fields: fields.clone(),
                data: data.into(),
            };
            let ch = self.channel::<foxglove::messages::PointCloud>(&format!("/points/{frame}"))?;
            self.write(ch, 0, &cloud)?;
        }
        Ok(())
    }

    fn line_entity(id: String, ns: u64, points: &[DVec3], kind: line_primitive::Type, rgb: [f64; 3]) -> SceneEntity {
        SceneEntity {
            timestamp: stamp(ns),
            frame_id: "world".into(),
            id,
            frame_locked: false,
            lines: vec![LinePrimitive {
                r#type: kind as i32,
                pose: pose(&Iso::IDENTITY),
                thickness: 0.004,
                scale_invariant: false,
                points: points.iter().map(|p| Point3 { x: p.x, y: p.y, z: p.z }).collect(),
                color: color(rgb),
                ..Default::default()
            }],
            ..Default::default()
        }
    }
}

impl Sink for McapSink {
    fn name(&self) -> &'static str {
        "mcap"
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn begin(&mut self, scene: &SceneGeometry) -> Result<(), RecordError> {
        self.ch = Channels {
            tf: self.channel::<FrameTransforms>("/tf")?,
            scene: self.channel::<SceneUpdate>("/scene")?,
            joints: self.channel::<JointStates>("/joint_states")?,
            log: self.channel::<Log>("/log")?,
            plan: self.channel::<Log>("/task/plan")?,
            action: self.channel::<Log>("/task/action")?,
            state: self.channel::<Log>("/task/state")?,
            summary: self.channel::<Log>("/task/summary")?,
            paths: self.channel::<SceneUpdate>("/motion/paths")?,
            robot: 0,
        };
        // The frames: which pose index is which body.
        let index_of = |name: &str| {
            scene
                .moving
                .iter()
                .position(|&i| scene.bodies[i].name == name && matches!(scene.bodies[i].source, Source::RobotLink(_)))
        };
        for (k, &i) in scene.moving.iter().enumerate() {
            if matches!(scene.bodies[i].source, Source::Drawer(_) | Source::Object(_)) {
                self.enc.world_bodies.push((k, scene.bodies[i].name.clone()));
            }
        }
        if let Ok(robot) = urdf_rs::read_from_string(&scene.robot_urdf) {
            let children: Vec<&str> = robot.joints.iter().map(|j| j.child.link.as_str()).collect();
            if let Some(root) = robot.links.iter().find(|l| !children.contains(&l.name.as_str()))
                && let Some(k) = index_of(&root.name)
            {
                self.enc.root = Some((root.name.clone(), k));
            }
            for j in &robot.joints {
                self.enc.tf_joints.push(TfJoint {
                    parent: j.parent.link.clone(),
                    child: j.child.link.clone(),
                    child_body: index_of(&j.child.link),
                    origin: Iso::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0),
                    fixed: matches!(j.joint_type, urdf_rs::JointType::Fixed),
                });
            }
            // Parents before children, so fixed-joint children without bodies can be posed from their parent.
            let mut ordered = Vec::new();
            let mut known: Vec<String> = self.enc.root.iter().map(|r| r.0.clone()).collect();
            let mut rest = std::mem::take(&mut self.enc.tf_joints);
            while !rest.is_empty() {
                let before = rest.len();
                let (ready, later): (Vec<_>, Vec<_>) = rest.into_iter().partition(|j| known.contains(&j.parent));
                for j in ready {
                    known.push(j.child.clone());
                    ordered.push(j);
                }
                rest = later;
                if rest.len() == before {
                    break;
                }
            }
            self.enc.tf_joints = ordered;
            if let Some(text) = viewer_urdf(&scene.robot_urdf) {
                let path = self.path.clone();
                let w = self.writer()?;
                let sid = w.add_schema("std_msgs/msg/String", "ros2msg", b"string data").map_err(|e| merr(&path, e))?;
                self.ch.robot =
                    w.add_channel(sid, "/robot_description", "cdr", &BTreeMap::new()).map_err(|e| merr(&path, e))?;
                let robot_ch = self.ch.robot;
                self.write_raw(robot_ch, 0, &cdr_string(&text))?;
            }
        }
        for (i, name) in scene.scalar_names.iter().enumerate() {
            let joint = if let Some(j) = name.strip_prefix("joints/").and_then(|n| n.strip_suffix("/position")) {
                Some(j.to_string())
            } else if name == "gripper/left" {
                Some(crate::robot::FINGER_JOINTS[0].to_string())
            } else if name == "gripper/right" {
                Some(crate::robot::FINGER_JOINTS[1].to_string())
            } else if let Some(d) = name.strip_prefix("drawer/") {
                Some(format!("{d}_slide"))
            } else {
                name.strip_prefix("base/").map(|b| format!("base_{b}"))
            };
            if let Some(j) = joint {
                let find = |what: &str| scene.scalar_names.iter().position(|n| *n == format!("{what}/{j}"));
                let (v, e) = (find("velocity"), find("effort"));
                self.enc.joint_scalars.push((j, i, v, e));
            }
        }
        // The scene, once.
        let mut update = SceneUpdate::default();
        for b in &scene.bodies {
            let (frame_id, at, locked) = match b.source {
                Source::Static => ("world".to_string(), b.pose, false),
                _ => (b.name.clone(), Iso::IDENTITY, true),
            };
            let mut e = SceneEntity {
                timestamp: stamp(0),
                frame_id,
                id: b.path.clone(),
                frame_locked: locked,
                ..Default::default()
            };
            for g in &b.geometry {
                add_primitive(&mut e, g, &at);
            }
            update.entities.push(e);
        }
        let ch = self.ch.scene;
        self.write(ch, 0, &update)?;
        self.write_points(scene)?;
        // From here on the writer runs on its own thread.
        if let Some(w) = self.writer.take() {
            let path = self.path.clone();
            let sync = self.pending.as_ref().and_then(|p| File::open(p.tmp_path()).ok());
            self.worker = Some(Worker::start(w, sync, self.enc.clone()).map_err(|e| merr(&path, e))?);
        }
        Ok(())
    }

    fn frame(&mut self, _scene: &SceneGeometry, frame: &Frame) -> Result<(), RecordError> {
        if frame.time - self.flushed_at >= FLUSH_SECONDS {
            // Close the chunk and write it through: a kill loses at most this much, and a full disk shows now.
            self.flushed_at = frame.time;
            let path = self.path.clone();
            let r = match &mut self.worker {
                Some(wk) => wk.command(Some(Cmd::Flush)).map_err(|e| err(&path, e)),
                None => self.writer()?.flush().map(drop).map_err(|e| merr(&path, e)),
            };
            self.note(r)?;
        }
        let ns = nanos(frame.time);
        let (tf, joints) = (self.header(self.ch.tf, ns), self.header(self.ch.joints, ns));
        let path = self.path.clone();
        if let Some(wk) = &mut self.worker {
            let r = wk.message(Item::Frame(tf, joints, Box::new(frame.clone()))).map_err(|e| err(&path, e));
            return self.note(r);
        }
        let (a, b) = self.enc.encode(frame);
        let r = self
            .writer()?
            .write_to_known_channel(&tf, &a)
            .and_then(|_| self.writer.as_mut().map_or(Ok(()), |w| w.write_to_known_channel(&joints, &b)))
            .map_err(|e| merr(&path, e));
        self.note(r)
    }

    fn event(&mut self, _step: u64, time: f64, event: &Event<'_>) -> Result<(), RecordError> {
        let ns = nanos(time);
        let ch = self.ch;
        match event {
            Event::Log { level, text } => {
                let l = match level {
                    Level::Info => FgLevel::Info,
                    Level::Warn => FgLevel::Warning,
                    Level::Error => FgLevel::Error,
                    Level::Debug => FgLevel::Debug,
                };
                self.log(ch.log, ns, l, "kitchen-sim", text)
            }
            Event::Plan { actions } => {
                let text: Vec<String> = actions.iter().enumerate().map(|(i, a)| format!("{}. {a}", i + 1)).collect();
                self.log(ch.plan, ns, FgLevel::Info, "plan", &text.join("\n"))?;
                self.log(ch.log, ns, FgLevel::Info, "kitchen-sim", &format!("plan: {} actions", actions.len()))
            }
            Event::ActionStart { index, action } => {
                self.log(ch.action, ns, FgLevel::Info, "action", &format!("{}. {action} ...", index + 1))
            }
            Event::ActionEnd { index, action, ok, detail } => {
                let text = format!("{}. {action} {}: {detail}", index + 1, if *ok { "ok" } else { "FAILED" });
                let l = if *ok { FgLevel::Info } else { FgLevel::Warning };
                self.log(ch.action, ns, l, "action", &text)?;
                self.log(ch.log, ns, l, "kitchen-sim", &text)
            }
            Event::State { facts } => self.log(ch.state, ns, FgLevel::Info, "state", &facts.join(" ")),
            Event::Grasp { object, held, .. } => {
                let text = if *held { format!("grasp: holding {object}") } else { format!("grasp: released {object}") };
                self.log(ch.log, ns, FgLevel::Info, "kitchen-sim", &text)
            }
            Event::Path { name, kind, points } => {
                let (id, rgb) = match kind {
                    PathKind::Planned => (format!("{name}/planned"), [0.2, 0.6, 1.0]),
                    PathKind::Executed => (format!("{name}/executed"), [1.0, 0.55, 0.1]),
                };
                let e = Self::line_entity(id, ns, points, line_primitive::Type::LineStrip, rgb);
                self.write(ch.paths, ns, &SceneUpdate { deletions: vec![], entities: vec![e] })
            }
            Event::Tree { name, segments } => {
                let points: Vec<DVec3> = segments.iter().flat_map(|s| [s[0], s[1]]).collect();
                let e = Self::line_entity(
                    format!("{name}/tree"),
                    ns,
                    &points,
                    line_primitive::Type::LineList,
                    [0.6, 0.6, 0.6],
                );
                self.write(ch.paths, ns, &SceneUpdate { deletions: vec![], entities: vec![e] })
            }
        }
    }

    fn finish(&mut self, _step: u64, time: f64, outcome: &Outcome) -> Result<(), RecordError> {
        let ns = nanos(time);
        let ch = self.ch;
        let line = format!("{}: {}", if outcome.success { "SUCCESS" } else { "FAILURE" }, outcome.reason);
        let level = if outcome.success { FgLevel::Info } else { FgLevel::Error };
        let body = std::iter::once(line.clone()).chain(outcome.summary.iter().cloned()).collect::<Vec<_>>().join("\n");
        let written = self
            .log(ch.summary, ns, level, "summary", &body)
            .and_then(|_| self.log(ch.log, ns, level, "kitchen-sim", &line));
        let path = self.path.clone();
        let meta = mcap::records::Metadata {
            name: "outcome".into(),
            metadata: BTreeMap::from([
                ("success".to_string(), outcome.success.to_string()),
                ("reason".to_string(), outcome.reason.clone()),
            ]),
        };
        // Finish the file even if a message could not be written: the summary section is what readers need.
        let done: Result<(), RecordError> = if let Some(mut wk) = self.worker.take() {
            // Queued messages first; the file is finished even after a failed write.
            let _ = wk.command(None);
            let sent = wk.tx.send(Cmd::Finish(meta)).map_err(|_| err(&path, "the writer thread stopped"));
            drop(wk.tx);
            let joined = match wk.handle.join() {
                Ok(r) => r.map_err(|e| err(&path, e)),
                Err(_) => Err(err(&path, "the writer thread panicked")),
            };
            if let Some(e) = wk.failed.lock().ok().and_then(|f| f.clone())
                && self.failed.is_none()
            {
                self.failed = Some(e);
            }
            sent.and(joined)
        } else if let Some(mut w) = self.writer.take() {
            let meta_result = w.write_metadata(&meta).map_err(|e| merr(&path, e));
            let finished = w.finish().map(drop).map_err(|e| merr(&path, e));
            let flushed = w.into_inner().into_inner().map(drop).map_err(|e| err(&path, e.error()));
            meta_result.and(finished).and(flushed)
        } else {
            return Ok(());
        };
        let pending = self.pending.take();
        let ok = written.and(done);
        if let Some(first) = self.failed.clone().or_else(|| ok.as_ref().err().map(|e| e.to_string())) {
            if let Some(p) = pending {
                p.discard();
            }
            return Err(err(
                &path,
                format!("{first}; the file was not written (any previous file of that name is unchanged)"),
            ));
        }
        match pending {
            Some(p) => p.commit().map_err(|e| err(&path, format!("renaming into place: {e}"))),
            None => Ok(()),
        }
    }
}
