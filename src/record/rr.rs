//! The Rerun SDK names the recorder uses, gathered in one module: what `rerun::` would re-export, taken from
//! the SDK's own crates (`re_sdk`, `re_sdk_types`, `re_log_encoding`) so that the build leaves out the
//! `rerun` facade's Rerun Cloud client (see Cargo.toml).

pub use re_log_encoding;
pub use re_sdk::external::re_log_types;
pub use re_sdk::log::{Chunk, LogMsg, TimeColumn};
pub use re_sdk::{
    RecordingStream, RecordingStreamBuilder, RecordingStreamError, RecordingStreamResult, SerializationError,
    build_info, sink,
};
pub use re_sdk_types::archetypes::*;
pub use re_sdk_types::components::{self, Color, FillMode, Text, TextLogLevel};
pub use re_sdk_types::datatypes::{self, Quaternion};
pub use re_sdk_types::{AnyValues, blueprint};
