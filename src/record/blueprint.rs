//! The default layout of a `.rrd` recording: a small blueprint builder over Rerun's blueprint archetypes.
//!
//! Written here rather than with `rerun::blueprint::Blueprint` because the SDK's builder keeps view properties
//! crate-private in 0.36, and the 3D view's starting eye (`EyeControls3D`) is one. This builder logs the same
//! archetypes the SDK's does (containers, views, view contents, viewport, time panel) and adds the eye. Its
//! container and view ids are derived from their place in the layout, so the blueprint is the same bytes for the
//! same scene.

use crate::record::rr::blueprint::archetypes as bp;
use crate::record::rr::blueprint::components as bpc;
use crate::record::rr::datatypes;
use crate::record::rr::re_log_types::{BlueprintActivationCommand, LogMsg};
use crate::record::rr::{RecordingStream, RecordingStreamBuilder, RecordingStreamResult};

/// Where the 3D view's eye starts: an orbital eye at `position` looking at `target`, z up.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Eye {
    pub position: [f32; 3],
    pub target: [f32; 3],
}

/// One node of the layout.
pub enum Node {
    Container { kind: bpc::ContainerKind, children: Vec<Node>, shares: Vec<f32> },
    View { class: &'static str, name: String, origin: Option<String>, contents: Vec<String>, eye: Option<Eye> },
}

impl Node {
    pub fn horizontal(children: Vec<Node>, shares: Vec<f32>) -> Node {
        Node::Container { kind: bpc::ContainerKind::Horizontal, children, shares }
    }
    pub fn vertical(children: Vec<Node>, shares: Vec<f32>) -> Node {
        Node::Container { kind: bpc::ContainerKind::Vertical, children, shares }
    }
    pub fn tabs(children: Vec<Node>) -> Node {
        Node::Container { kind: bpc::ContainerKind::Tabs, children, shares: Vec::new() }
    }
    /// A view of class `class` ("3D", "TimeSeries", "TextLog", "TextDocument") rooted at `origin`.
    pub fn view(class: &'static str, name: &str, origin: &str) -> Node {
        Node::View { class, name: name.to_string(), origin: Some(origin.to_string()), contents: Vec::new(), eye: None }
    }
    /// A view that shows exactly the entities matched by `contents` (query expressions).
    pub fn view_of(class: &'static str, name: &str, contents: &[&str]) -> Node {
        let contents = contents.iter().map(|c| c.to_string()).collect();
        Node::View { class, name: name.to_string(), origin: None, contents, eye: None }
    }
    /// Sets the starting eye of a 3D view.
    pub fn with_eye(mut self, e: Option<Eye>) -> Node {
        if let Node::View { eye, .. } = &mut self {
            *eye = e;
        }
        self
    }
}

/// A stable id from a node's place in the tree (FNV-1a over the place, spread over 16 bytes; UUID v4 layout).
fn id_of(place: &str) -> [u8; 16] {
    let mut out = [0u8; 16];
    for (half, salt) in [(0usize, 0u8), (8, 0x5a)] {
        let mut h = crate::hash::Fnv1a::new();
        h.bytes(&[salt]);
        h.bytes(place.as_bytes());
        out[half..half + 8].copy_from_slice(&h.finish().to_be_bytes());
    }
    out[6] = (out[6] & 0x0f) | 0x40;
    out[8] = (out[8] & 0x3f) | 0x80;
    out
}

fn uuid_text(b: &[u8; 16]) -> String {
    let hex: String = b.iter().map(|x| format!("{x:02x}")).collect();
    format!("{}-{}-{}-{}-{}", &hex[0..8], &hex[8..12], &hex[12..16], &hex[16..20], &hex[20..32])
}

/// Logs `node` (children first) and returns its blueprint path and id.
fn log_node(rec: &RecordingStream, node: &Node, place: &str) -> RecordingStreamResult<(String, [u8; 16])> {
    let id = id_of(place);
    match node {
        Node::Container { kind, children, shares } => {
            let mut paths = Vec::new();
            for (k, child) in children.iter().enumerate() {
                paths.push(log_node(rec, child, &format!("{place}/{k}"))?.0);
            }
            let path = format!("container/{}", uuid_text(&id));
            let mut arch = bp::ContainerBlueprint::new(*kind)
                .with_contents(paths.iter().map(|p| bpc::IncludedContent(datatypes::EntityPath(p.clone().into()))));
            let shares = shares.iter().map(|&s| datatypes::Float32(s));
            match kind {
                bpc::ContainerKind::Horizontal => arch = arch.with_col_shares(shares.map(bpc::ColumnShare)),
                bpc::ContainerKind::Vertical => arch = arch.with_row_shares(shares.map(bpc::RowShare)),
                _ => {}
            }
            rec.log(path.as_str(), &arch)?;
            Ok((path, id))
        }
        Node::View { class, name, origin, contents, eye } => {
            let path = format!("view/{}", uuid_text(&id));
            let queries: Vec<String> =
                if contents.is_empty() { vec!["$origin/**".to_string()] } else { contents.clone() };
            let contents =
                bp::ViewContents::new(queries.into_iter().map(|q| bpc::QueryExpression(datatypes::Utf8(q.into()))));
            rec.log(format!("{path}/ViewContents").as_str(), &contents)?;
            let arch = bp::ViewBlueprint::new(*class)
                .with_display_name(name.as_str())
                .with_space_origin(origin.clone().unwrap_or_else(|| "/".to_string()));
            rec.log(path.as_str(), &arch)?;
            if let Some(e) = eye {
                let controls = bp::EyeControls3D::new()
                    .with_kind(bpc::Eye3DKind::Orbital)
                    .with_position(e.position)
                    .with_look_target(e.target)
                    .with_eye_up([0.0, 0.0, 1.0]);
                rec.log(format!("{path}/EyeControls3D").as_str(), &controls)?;
            }
            Ok((path, id))
        }
    }
}

/// Sends `root` as the application's default blueprint (it does not replace a layout the user has made active)
/// through `recording`, with the time panel on `timeline`.
pub fn send_default(
    recording: &RecordingStream,
    app_id: &'static str,
    root: &Node,
    timeline: &str,
) -> RecordingStreamResult<()> {
    let (rec, storage) = RecordingStreamBuilder::new(app_id)
        .recording_id(uuid_text(&id_of(&format!("blueprint of {}", recording_id(recording)))))
        .blueprint()
        .memory()?;
    rec.set_time_sequence("blueprint", 0);
    let (_, root_id) = log_node(&rec, root, "root")?;
    rec.log("viewport", &bp::ViewportBlueprint::new().with_root_container(datatypes::Uuid { bytes: root_id }))?;
    rec.log("time_panel", &bp::TimePanelBlueprint::new().with_timeline(timeline))?;
    let msgs: Vec<LogMsg> = storage.take();
    let Some(blueprint_id) = msgs.first().map(|m| m.store_id().clone()) else { return Ok(()) };
    recording.send_blueprint(msgs, BlueprintActivationCommand { blueprint_id, make_active: false, make_default: true });
    Ok(())
}

fn recording_id(rec: &RecordingStream) -> String {
    rec.store_info().map(|i| i.store_id.recording_id().to_string()).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_stable_distinct_uuids() {
        let a = uuid_text(&id_of("root/0"));
        assert_eq!(a, uuid_text(&id_of("root/0")));
        assert_ne!(a, uuid_text(&id_of("root/1")));
        assert_eq!(a.len(), 36);
        assert_eq!(&a[14..15], "4");
    }
}
