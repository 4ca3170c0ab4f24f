//! The Rerun sink: writes a `.rrd` file with the rerun 0.36 SDK.
//!
//! Layout: `world` (z up) holds `world/fixtures/*` (static), `world/drawers/*`, `world/objects/*` and
//! the robot as its URDF link tree, `world/robot/<root>/.../<parent link>/<link>` (per logged frame, each link's
//! transform relative to its parent link, i.e. the joint's; primitives as static children `geom_<k>`);
//! `world/paths/*` and `world/trees/*` hold planned and executed TCP polylines and search trees. Scalars go under
//! `plots/...`, text under `logs`, and the plan, current action, symbolic state and summary under `task/*` (one
//! text view each in the default blueprint). Timelines: `sim_time` (duration) and `step` (sequence).
//!
//! Frames are buffered for `BATCH_SECONDS` of sim time and handed to a column-writer thread, which builds the
//! chunks (one per moving body and per plotted family; a body that stayed still is not sent again) and sends
//! them on; the file writer below writes each chunk through.

use crate::record::rr;
use std::path::{Path, PathBuf};

use crate::record::rr::{RecordingStream, RecordingStreamBuilder};

use crate::math::{DVec3, Iso};
use crate::scene::ShapeSpec;

use super::blueprint::{Eye, Node};
use super::rrd_file::RrdFile;
use super::{Event, Frame, Geometry, Level, Outcome, PathKind, RecordError, RunInfo, SceneGeometry, Sink};

/// Application id of every kitchen-sim recording (the viewer matches blueprints by it).
pub const APP_ID: &str = "kitchen_sim";

/// Frames are buffered and sent as columns (one chunk per entity per batch): far cheaper than a log call per
/// entity per frame. A batch spans at most this much sim time, and is then written through to the file, so a
/// run killed without warning loses at most this much of its recording.
const BATCH_SECONDS: f64 = 2.0;

/// How far (m, and quaternion components) a body may drift in a batch and still count as still: a micrometre.
const STILL: f32 = 1e-6;

#[derive(Default)]
struct FrameBatch {
    times: Vec<f64>,
    steps: Vec<i64>,
    /// Per moving body: translations and rotations.
    translations: Vec<Vec<[f32; 3]>>,
    rotations: Vec<Vec<rr::Quaternion>>,
    /// Per scalar series (named by the scene's `scalar_names`).
    scalars: Vec<Vec<f64>>,
}

/// The column writer: a thread that turns batches of frames into Rerun chunks (`send_columns` builds and
/// checks each chunk on the calling thread, which cost the simulation ~15 us per frame) and sends them on.
struct ColumnWriter {
    tx: std::sync::mpsc::SyncSender<FrameBatch>,
    handle: std::thread::JoinHandle<()>,
    failed: std::sync::Arc<std::sync::Mutex<Option<String>>>,
}

impl ColumnWriter {
    fn error(&self) -> Option<String> {
        self.failed.lock().ok().and_then(|f| f.clone())
    }

    fn start(mut columns: Columns) -> std::io::Result<ColumnWriter> {
        // One batch in flight and one queued: past that, the simulation waits (no frame is dropped).
        let (tx, rx) = std::sync::mpsc::sync_channel::<FrameBatch>(1);
        let failed = std::sync::Arc::new(std::sync::Mutex::new(None::<String>));
        let seen = failed.clone();
        let handle = std::thread::Builder::new().name("rerun-columns".into()).spawn(move || {
            for b in rx {
                let r = columns.send(b).and_then(|_| columns.rec.flush_async().map_err(|e| e.to_string()));
                if let Err(e) = r {
                    if let Ok(mut f) = seen.lock() {
                        f.get_or_insert(e);
                    }
                    return;
                }
            }
        })?;
        Ok(ColumnWriter { tx, handle, failed })
    }
}

/// What the column writer needs: the stream, the entity of each moving body and plotted family, and the
/// pose last sent per body.
struct Columns {
    rec: RecordingStream,
    moving_paths: Vec<String>,
    /// Plotted series grouped by entity: (entity path, indices into the frame's scalars). One entity holds a
    /// family of series (e.g. the seven joints' positions) as instances, named by a static `SeriesLines`: one
    /// chunk per family per batch instead of one per series, which is most of what the recording costs.
    scalar_groups: Vec<(String, Vec<usize>)>,
    /// Per moving body: the last pose sent. A batch in which a body stays within [`STILL`] of it is not sent
    /// (the viewer shows the latest pose): boxes at rest, a closed drawer, links on fixed joints.
    last_sent: Vec<Option<([f32; 3], [f32; 4])>>,
}

impl Columns {
    /// Sends a batch of frames as columns (one chunk per moving body and per plotted family).
    fn send(&mut self, b: FrameBatch) -> Result<(), String> {
        if b.times.is_empty() {
            return Ok(());
        }
        // Which bodies moved in this batch (the others keep the pose last sent).
        let near = |a: &[f32], c: &[f32]| a.iter().zip(c).all(|(x, y)| (x - y).abs() <= STILL);
        let mut send = vec![true; self.moving_paths.len()];
        for (k, slot) in self.last_sent.iter_mut().enumerate().take(send.len()) {
            let (ts, qs) = (&b.translations[k], &b.rotations[k]);
            if let Some((t, q)) = *slot
                && ts.iter().zip(qs).all(|(bt, bq)| near(bt, &t) && near(&bq.0, &q))
            {
                send[k] = false;
            } else if let (Some(t), Some(q)) = (ts.last(), qs.last()) {
                *slot = Some((*t, q.0));
            }
        }
        let rec = &self.rec;
        let e = |x: rr::RecordingStreamError| x.to_string();
        let ec = |x: rr::SerializationError| x.to_string();
        let times = || {
            [
                rr::TimeColumn::new_duration_secs("sim_time", b.times.iter().copied()),
                rr::TimeColumn::new_sequence("step", b.steps.iter().copied()),
            ]
        };
        for (k, path) in self.moving_paths.iter().enumerate() {
            if !send[k] {
                continue;
            }
            let cols = rr::Transform3D::update_fields()
                .with_many_translation(b.translations[k].iter().copied())
                .with_many_quaternion(b.rotations[k].iter().copied())
                .columns_of_unit_batches()
                .map_err(ec)?;
            rec.send_columns(path.as_str(), times(), cols).map_err(e)?;
        }
        let rows = b.times.len();
        for (path, members) in &self.scalar_groups {
            let mut values = Vec::with_capacity(rows * members.len());
            for r in 0..rows {
                values.extend(members.iter().map(|&i| b.scalars[i].get(r).copied().unwrap_or(f64::NAN)));
            }
            let cols = rr::Scalars::new(values).columns(std::iter::repeat_n(members.len(), rows)).map_err(ec)?;
            rec.send_columns(path.as_str(), times(), cols).map_err(e)?;
        }
        Ok(())
    }
}

pub struct RerunSink {
    rec: Option<RecordingStream>,
    file: RrdFile,
    path: PathBuf,
    plan: Vec<String>,
    actions: Vec<String>,
    batch: FrameBatch,
    /// Entity paths of the moving bodies and scalar series (copied from the scene at `begin`).
    moving_paths: Vec<String>,
    /// Per moving body: the moving body it is posed relative to (a robot link's parent link), if any.
    moving_parent: Vec<Option<usize>>,
    /// The column writer (from `begin`).
    columns: Option<ColumnWriter>,
    /// Each object's name and the half extents of its bounding box.
    objects: Vec<(String, [f32; 3])>,
}

fn err(path: &Path, e: impl std::fmt::Display) -> RecordError {
    RecordError::Write { path: path.to_path_buf(), message: e.to_string() }
}

/// An entity path component from free text: letters, digits and `_` only.
fn component(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect()
}

fn vec3(v: DVec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn transform(p: &Iso) -> rr::Transform3D {
    let q = p.rotation;
    rr::Transform3D::from_translation_rotation(
        vec3(p.translation),
        rr::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]),
    )
}

fn color(c: [f64; 3]) -> rr::Color {
    rr::Color::from_rgb((c[0] * 255.0).round() as u8, (c[1] * 255.0).round() as u8, (c[2] * 255.0).round() as u8)
}

/// The entity and series name of a plotted scalar: `joints/<joint>/position` is the series "<joint> position" of
/// `plots/joints/position`; `velocity/<joint>` is the series "<joint>" of `plots/velocity`.
fn series_of(name: &str) -> (String, String) {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [family, series, kind] => (format!("plots/{family}/{kind}"), format!("{series} {kind}")),
        [family, series] => (format!("plots/{family}"), series.to_string()),
        _ => (format!("plots/{name}"), name.to_string()),
    }
}

/// Half extents of the axis-aligned box (in the body frame) around a body's shapes.
fn half_extents(geometry: &[Geometry]) -> [f32; 3] {
    let mut half = [0.0f32; 3];
    for g in geometry {
        let h = match g.shape {
            ShapeSpec::Box([x, y, z]) => DVec3::new(x, y, z) * 0.5,
            ShapeSpec::Cylinder { radius, length } => DVec3::new(radius, radius, length * 0.5),
            ShapeSpec::Capsule { radius, length } => DVec3::new(radius, radius, length * 0.5 + radius),
            ShapeSpec::Sphere(r) => DVec3::splat(r),
        };
        // The corners of the shape's box, moved into the body frame.
        for corner in 0..8 {
            let c = DVec3::new(
                if corner & 1 == 0 { -h.x } else { h.x },
                if corner & 2 == 0 { -h.y } else { h.y },
                if corner & 4 == 0 { -h.z } else { h.z },
            );
            let p = g.local.transform_point(c);
            for (k, v) in [p.x, p.y, p.z].into_iter().enumerate() {
                half[k] = half[k].max(v.abs() as f32);
            }
        }
    }
    half
}

/// The default layout: the kitchen in 3D beside tabbed plots, the log and the task's four text documents (one
/// text document per view: the viewer shows one at a time).
fn default_layout(eye: Option<Eye>) -> Node {
    Node::horizontal(
        vec![
            Node::view("3D", "kitchen", "/world").with_eye(eye),
            Node::vertical(
                vec![
                    Node::tabs(vec![
                        Node::view("TimeSeries", "joints (rad)", "/plots/joints"),
                        Node::view("TimeSeries", "velocity (rad/s)", "/plots/velocity"),
                        Node::view("TimeSeries", "effort (N·m)", "/plots/effort"),
                        Node::view("TimeSeries", "tracking error (rad)", "/plots/tracking"),
                        Node::view("TimeSeries", "drawer opening (m)", "/plots/drawer"),
                        Node::view_of(
                            "TimeSeries",
                            "base (m, rad) & gripper (m)",
                            &["/plots/base/**", "/plots/gripper/**"],
                        ),
                    ]),
                    Node::view("TextLog", "log", "/logs"),
                    Node::tabs(vec![
                        Node::view_of("TextDocument", "plan", &["/task/plan"]),
                        Node::view_of("TextDocument", "current action", &["/task/current"]),
                        Node::view_of("TextDocument", "symbolic state", &["/task/state"]),
                        Node::view_of("TextDocument", "summary", &["/task/summary"]),
                    ]),
                ],
                vec![2.0, 1.0, 1.2],
            ),
        ],
        vec![3.0, 2.0],
    )
}

impl RerunSink {
    /// Creates the file under a temporary name beside `path`; it takes its name when the recording is
    /// finished. The recording id is unique to the run; its name and properties say scene, planner and seed.
    pub fn create(path: impl AsRef<Path>, run: &RunInfo) -> Result<RerunSink, RecordError> {
        let path = path.as_ref().to_path_buf();
        let (file, sink) = RrdFile::create(&path).map_err(|e| err(&path, e))?;
        let sinks: Vec<Box<dyn rr::sink::LogSink>> = vec![Box::new(sink)];
        let rec = RecordingStreamBuilder::new(APP_ID)
            .recording_id(run.unique_id())
            .recording_name(run.name())
            .set_sinks(sinks)
            .map_err(|e| err(&path, e))?;
        rec.send_recording_name(run.name()).map_err(|e| err(&path, e))?;
        let text = |v: String| [rr::components::Text(v.into())];
        rec.send_property(
            "run",
            &rr::AnyValues::default()
                .with_component::<rr::components::Text>("scene", text(run.scene.clone()))
                .with_component::<rr::components::Text>("motion", text(run.motion.clone()))
                .with_component::<rr::components::Text>("seed", text(run.seed.to_string()))
                .with_component::<rr::components::Text>("kitchen_sim", text(env!("CARGO_PKG_VERSION").to_string())),
        )
        .map_err(|e| err(&path, e))?;
        Ok(RerunSink {
            rec: Some(rec),
            file,
            path,
            plan: Vec::new(),
            actions: Vec::new(),
            batch: FrameBatch::default(),
            moving_paths: Vec::new(),
            moving_parent: Vec::new(),
            columns: None,
            objects: Vec::new(),
        })
    }

    /// Hands the buffered frames to the column writer (blocking while it is a batch behind).
    fn flush_frames(&mut self) -> Result<(), RecordError> {
        if self.batch.times.is_empty() {
            return Ok(());
        }
        let b = std::mem::take(&mut self.batch);
        let path = self.path.clone();
        match &self.columns {
            Some(c) => match c.error() {
                Some(e) => Err(err(&path, e)),
                None => c.tx.send(b).map_err(|_| err(&path, "the column writer stopped")),
            },
            None => Err(err(&path, "the recording has not begun")),
        }
    }

    /// Stops the column writer once it has sent every batch; returns its first error.
    fn stop_columns(&mut self) -> Result<(), RecordError> {
        let Some(c) = self.columns.take() else { return Ok(()) };
        drop(c.tx);
        let joined = c.handle.join();
        let failed = c.failed.lock().ok().and_then(|f| f.clone());
        match (joined, failed) {
            (Err(_), _) => Err(err(&self.path, "the column writer panicked")),
            (_, Some(e)) => Err(err(&self.path, e)),
            _ => Ok(()),
        }
    }

    fn rec(&self) -> Result<&RecordingStream, RecordError> {
        self.rec.as_ref().ok_or_else(|| err(&self.path, "the recording is already finished"))
    }

    fn set_time(&self, step: u64, time: f64) -> Result<(), RecordError> {
        let rec = self.rec()?;
        rec.set_duration_secs("sim_time", time.max(0.0));
        rec.set_time_sequence("step", step as i64);
        Ok(())
    }

    fn log_geometry(&self, base: &str, geometry: &[Geometry]) -> Result<(), RecordError> {
        let rec = self.rec()?;
        let e = |x| err(&self.path, x);
        for (k, g) in geometry.iter().enumerate() {
            let path = format!("{base}/geom_{k}");
            rec.log_static(path.as_str(), &transform(&g.local)).map_err(e)?;
            let c = color(g.color);
            match g.shape {
                ShapeSpec::Box([x, y, z]) => rec.log_static(
                    path.as_str(),
                    &rr::Boxes3D::from_half_sizes([[x as f32 / 2.0, y as f32 / 2.0, z as f32 / 2.0]])
                        .with_colors([c])
                        .with_fill_mode(rr::FillMode::Solid),
                ),
                ShapeSpec::Cylinder { radius, length } => rec.log_static(
                    path.as_str(),
                    &rr::Cylinders3D::from_lengths_and_radii([length as f32], [radius as f32])
                        .with_colors([c])
                        .with_fill_mode(rr::FillMode::Solid),
                ),
                ShapeSpec::Capsule { radius, length } => rec.log_static(
                    path.as_str(),
                    // Rerun capsules start at the origin and run along +z: centre them like URDF capsules.
                    &rr::Capsules3D::from_lengths_and_radii([length as f32], [radius as f32])
                        .with_translations([[0.0, 0.0, -length as f32 / 2.0]])
                        .with_colors([c])
                        .with_fill_mode(rr::FillMode::Solid),
                ),
                ShapeSpec::Sphere(r) => rec.log_static(
                    path.as_str(),
                    &rr::Ellipsoids3D::from_radii([r as f32]).with_colors([c]).with_fill_mode(rr::FillMode::Solid),
                ),
            }
            .map_err(e)?;
        }
        Ok(())
    }

    /// Half extents of the box around an object's shapes (from the scene at `begin`).
    fn object_half_extents(&self, object: &str) -> [f32; 3] {
        self.objects.iter().find(|(n, _)| n == object).map_or([0.05; 3], |(_, h)| *h)
    }

    fn text_log(&self, level: Level, text: &str) -> Result<(), RecordError> {
        let lvl = match level {
            Level::Info => rr::TextLogLevel::INFO,
            Level::Warn => rr::TextLogLevel::WARN,
            Level::Error => rr::TextLogLevel::ERROR,
            Level::Debug => rr::TextLogLevel::DEBUG,
        };
        self.rec()?.log("logs", &rr::TextLog::new(text).with_level(lvl)).map_err(|e| err(&self.path, e))
    }

    fn task_document(&self) -> Result<(), RecordError> {
        let mut md = String::from("## Plan\n\n");
        for (i, a) in self.plan.iter().enumerate() {
            md.push_str(&format!("{}. `{a}`\n", i + 1));
        }
        if !self.actions.is_empty() {
            md.push_str("\n## Actions\n\n");
            for a in &self.actions {
                md.push_str(&format!("- {a}\n"));
            }
        }
        self.rec()?.log("task/plan", &rr::TextDocument::from_markdown(md)).map_err(|e| err(&self.path, e))
    }
}

impl Sink for RerunSink {
    fn name(&self) -> &'static str {
        "rerun"
    }

    fn path(&self) -> &Path {
        &self.path
    }

    fn begin(&mut self, scene: &SceneGeometry) -> Result<(), RecordError> {
        self.moving_paths = scene.moving.iter().map(|&i| scene.bodies[i].path.clone()).collect();
        self.moving_parent = scene
            .moving
            .iter()
            .map(|&i| scene.bodies[i].parent.and_then(|p| scene.moving.iter().position(|&m| m == p)))
            .collect();
        let mut names: Vec<Vec<String>> = Vec::new();
        let mut groups: Vec<(String, Vec<usize>)> = Vec::new();
        for (i, n) in scene.scalar_names.iter().enumerate() {
            let (path, series) = series_of(n);
            match groups.iter().position(|g| g.0 == path) {
                Some(k) => {
                    groups[k].1.push(i);
                    names[k].push(series);
                }
                None => {
                    groups.push((path, vec![i]));
                    names.push(vec![series]);
                }
            }
        }
        self.objects = scene
            .bodies
            .iter()
            .filter_map(|b| match &b.source {
                super::geometry::Source::Object(name) => Some((name.clone(), half_extents(&b.geometry))),
                _ => None,
            })
            .collect();
        let rec = self.rec()?;
        let e = |x| err(&self.path, x);
        let eye = scene.eye.map(|(position, target)| Eye { position: vec3(position), target: vec3(target) });
        super::blueprint::send_default(rec, APP_ID, &default_layout(eye), "sim_time").map_err(e)?;
        rec.log_static("world", &rr::ViewCoordinates::RIGHT_HAND_Z_UP()).map_err(e)?;
        for b in &scene.bodies {
            if matches!(b.source, super::geometry::Source::Static) {
                rec.log_static(b.path.as_str(), &transform(&b.pose)).map_err(e)?;
            }
            self.log_geometry(&b.path, &b.geometry)?;
        }
        for ((path, _), names) in groups.iter().zip(&names) {
            rec.log_static(path.as_str(), &rr::SeriesLines::new().with_names(names.iter().map(String::as_str)))
                .map_err(e)?;
        }
        if !scene.robot_urdf.is_empty() {
            rec.log_static("robot/urdf", &rr::TextDocument::new(scene.robot_urdf.clone())).map_err(e)?;
        }
        let columns = Columns {
            rec: rec.clone(),
            moving_paths: self.moving_paths.clone(),
            last_sent: vec![None; self.moving_paths.len()],
            scalar_groups: groups,
        };
        let writer = ColumnWriter::start(columns).map_err(|x| err(&self.path, x))?;
        self.columns = Some(writer);
        Ok(())
    }

    fn frame(&mut self, scene: &SceneGeometry, frame: &Frame) -> Result<(), RecordError> {
        let b = &mut self.batch;
        if b.times.is_empty() {
            b.translations = vec![Vec::new(); self.moving_paths.len()];
            b.rotations = vec![Vec::new(); self.moving_paths.len()];
            b.scalars = vec![Vec::new(); scene.scalar_names.len()];
        }
        b.times.push(frame.time.max(0.0));
        b.steps.push(frame.step as i64);
        for (k, world) in frame.poses.iter().enumerate().take(self.moving_paths.len()) {
            // A robot link is posed relative to its parent link: the transform of the joint between them.
            let p = match self.moving_parent.get(k).copied().flatten().and_then(|pk| frame.poses.get(pk)) {
                Some(parent) => parent.inverse() * *world,
                None => *world,
            };
            let q = p.rotation;
            b.translations[k].push(vec3(p.translation));
            b.rotations[k].push(rr::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32]));
        }
        for (series, v) in b.scalars.iter_mut().zip(&frame.scalars) {
            series.push(*v);
        }
        if self.batch.times.last().zip(self.batch.times.first()).is_some_and(|(l, f)| l - f >= BATCH_SECONDS) {
            // The column writer sends it on and through the batcher into the file without waiting (the file
            // writer flushes each chunk through), so a kill loses about one batch; a write error (a full disk)
            // surfaces at the next batch.
            self.flush_frames()?;
            if let Some(e) = self.file.error() {
                return Err(err(&self.path, e));
            }
        }
        Ok(())
    }

    fn event(&mut self, step: u64, time: f64, event: &Event<'_>) -> Result<(), RecordError> {
        self.set_time(step, time)?;
        let e = |x| err(&self.path, x);
        match event {
            Event::Log { level, text } => self.text_log(*level, text)?,
            Event::Plan { actions } => {
                self.plan = actions.to_vec();
                self.task_document()?;
                self.text_log(Level::Info, &format!("plan ({} actions):\n{}", actions.len(), actions.join("\n")))?;
            }
            Event::ActionStart { index, action } => {
                self.text_log(Level::Info, &format!("action {}: {action}", index + 1))?;
                self.rec()?
                    .log("task/current", &rr::TextDocument::new(format!("{}. {action}", index + 1)))
                    .map_err(e)?;
            }
            Event::ActionEnd { index, action, ok, detail } => {
                let line = format!("{}. {action}: {} {detail}", index + 1, if *ok { "ok" } else { "FAILED" });
                self.actions.push(line.clone());
                self.text_log(if *ok { Level::Info } else { Level::Warn }, &line)?;
                self.task_document()?;
            }
            Event::Path { name, kind, points } => {
                let (sub, c) = match kind {
                    PathKind::Planned => ("planned", rr::Color::from_rgb(40, 160, 255)),
                    PathKind::Executed => ("executed", rr::Color::from_rgb(255, 140, 0)),
                };
                let strip: Vec<[f32; 3]> = points.iter().map(|p| vec3(*p)).collect();
                self.rec()?
                    .log(
                        format!("world/paths/{}/{sub}", component(name)),
                        &rr::LineStrips3D::new([strip]).with_colors([c]).with_radii([0.004]),
                    )
                    .map_err(e)?;
            }
            Event::Tree { name, segments } => {
                let strips: Vec<Vec<[f32; 3]>> = segments.iter().map(|s| vec![vec3(s[0]), vec3(s[1])]).collect();
                self.rec()?
                    .log(
                        format!("world/trees/{}", component(name)),
                        &rr::LineStrips3D::new(strips)
                            .with_colors([rr::Color::from_rgb(120, 200, 120)])
                            .with_radii([0.0015]),
                    )
                    .map_err(e)?;
            }
            Event::Grasp { object, held, grasp } => {
                let base = format!("world/objects/{}/held", component(object));
                let rec = self.rec()?;
                if *held {
                    // An outline around the carried box, and the hand's tool frame where it holds it; both move
                    // with the box (they are its children) until it is let go.
                    let half = self.object_half_extents(object);
                    rec.log(
                        base.as_str(),
                        &rr::Boxes3D::from_half_sizes([half.map(|h| h + 0.006)])
                            .with_colors([rr::Color::from_rgb(255, 200, 0)])
                            .with_radii([0.003])
                            .with_labels([format!("carried: {object}")])
                            .with_show_labels(true),
                    )
                    .map_err(e)?;
                    // The tool frame as three arrows (x red, y green, z blue), in the box's frame.
                    let o = vec3(grasp.translation);
                    let axes = [DVec3::X, DVec3::Y, DVec3::Z].map(|a| vec3(grasp.rotation * a * 0.08));
                    rec.log(
                        format!("{base}/grasp").as_str(),
                        &rr::Arrows3D::from_vectors(axes)
                            .with_origins([o, o, o])
                            .with_colors([
                                rr::Color::from_rgb(230, 40, 40),
                                rr::Color::from_rgb(40, 200, 40),
                                rr::Color::from_rgb(40, 90, 255),
                            ])
                            .with_radii([0.004]),
                    )
                    .map_err(e)?;
                } else {
                    rec.log(base.as_str(), &rr::Clear::recursive()).map_err(e)?;
                }
            }
            Event::State { facts } => {
                let md = facts.iter().map(|f| format!("- `{f}`")).collect::<Vec<_>>().join("\n");
                self.rec()?.log("task/state", &rr::TextDocument::from_markdown(md)).map_err(e)?;
            }
        }
        Ok(())
    }

    fn finish(&mut self, step: u64, time: f64, outcome: &Outcome) -> Result<(), RecordError> {
        let result = (|| {
            self.flush_frames()?;
            self.stop_columns()?;
            self.set_time(step, time)?;
            let verdict = if outcome.success { "SUCCESS" } else { "FAILURE" };
            self.text_log(
                if outcome.success { Level::Info } else { Level::Error },
                &format!("{verdict}: {}", outcome.reason),
            )?;
            let mut md = format!("## {verdict}\n\n{}\n\n", outcome.reason);
            for l in &outcome.summary {
                md.push_str(&format!("    {l}\n"));
            }
            self.rec()?.log("task/summary", &rr::TextDocument::from_markdown(md)).map_err(|e| err(&self.path, e))
        })();
        // Flush everything into the file, then write the footer and rename the file into place.
        let _ = self.stop_columns();
        if let Some(rec) = self.rec.take() {
            let _ = rec.flush_blocking();
            rec.disconnect();
        }
        let done = self.file.finish().map_err(|e| err(&self.path, e));
        result.and(done)
    }
}

impl Drop for RerunSink {
    fn drop(&mut self) {
        // Not finished (the recorder finishes every sink; this is a sink used on its own): keep what was logged.
        let _ = self.flush_frames();
        let _ = self.stop_columns();
        if let Some(rec) = self.rec.take() {
            let _ = rec.flush_blocking();
            rec.disconnect();
            let _ = self.file.finish();
        }
    }
}
