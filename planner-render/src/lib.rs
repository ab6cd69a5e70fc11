//! Pictures of configurations, ICS regions, plans and graphs, as SVG text.
//!
//! Every function here is pure: it takes the object, the gripper and the records to draw
//! and returns an SVG document as a `String`, so that pictures can be tested (parsed,
//! counted, compared with a golden file) without touching the disk. `planner render` and
//! `planner demo` (crate `planner-cli`) write them out.
//!
//! Output is deterministic: coordinates are written with two decimals (trailing zeros
//! trimmed), labels with a fixed number of decimals, elements in a fixed order, and
//! nothing depends on time or hashing.
//!
//! Conventions (`model.md`): gripper frame x right, y up, z up; the pictures seen from
//! above therefore flip y (SVG's y grows downwards). A pose maps mesh to gripper
//! coordinates as `p = R p_mesh + t`; a pin (q, r, k) stands at `(q pitch, r pitch)` with its
//! tip centre at `z = δ0 - k height_step`, and touches its face at the foot
//! `centre - ρ m` (m the face's outward normal in the gripper frame).
//!
//! Colours are the same in every picture: pins 1, 2, 3 (in increasing face order) are
//! vermillion, blue and green (Okabe–Ito, readable with the common colour-vision
//! deficiencies), the base face is purple, the immobilized point is black.
//!
//! One job a file: `svg` writes the document, `format` the numbers, `scene` holds what the
//! pictures share (the scene, placing a configuration, the top view and its shapes), and
//! `config`, `ics`, `capture`, `plan` and `graph` draw one kind of picture each. The ICS region's
//! geometry is planner-core's ([`planner_core::region`]).

mod capture;
mod config;
mod format;
mod graph;
mod ics;
mod plan;
mod scene;
mod svg;

pub use capture::capture_svg;
pub use config::config_svg;
pub use graph::{graph_svg, GraphSummary};
pub use ics::{ics_region, ics_svg, DEFAULT_SLICES};
pub use plan::plan_svg;
pub use planner_core::region::IcsRegion;
pub use scene::{RenderError, Scene, BASE_COLOUR, PIN_COLOURS};
