//! Planning in-hand manipulation for a reconfigurable gripper.
//!
//! The modules follow the paper (Sudsang and Ponce, "In-hand manipulation: geometry and
//! algorithms") and the project's model (`shared/spec/model.md`, summarised in
//! `ARCHITECTURE.md`):
//!
//! * [`mesh`], [`gripper`]: the inputs, loaded and validated.
//! * [`contact`]: the base frame of a resting face, contact lines and the contact
//!   sinusoid (§2.1–§2.3).
//! * [`grasp`]: enumeration of immobilizing configurations, prototypes and shifts (§3.1).
//! * [`budget`]: what a build will cost, estimated before its costly part.
//! * [`ics`]: the critical jaw separation δ* and the range of orientations (§2.4–§2.5).
//! * [`region`]: the maximum ICS region of a stored configuration as slices T(δ', θ).
//! * [`dominance`]: the transition graph's edges by 3D dominance, and the brute-force
//!   reference (§3.2).
//! * `graph` (crate-private): the graph algorithms behind the file's index (CSR,
//!   SCCs and WCCs, condensation, interval labels and closure bitsets).
//! * [`graph_file`]: the memory-mapped graph file.
//! * [`labels`]: exact distance labels (a 2-hop cover) stored in the graph file.
//! * [`search`]: shortest plans on a mapped graph.
//! * [`export`]: the JSON/CSV export that outside checks read.
//! * [`pose`]: the pose conventions every part shares (angle wrap, pose metric).
//! * [`query`]: every question of the planner service, answered from one graph
//!   ([`query::Planner`]): the server and the command line both ask it.
//! * [`capture`]: margins of poses and pose boxes, the configurations that capture a box
//!   ([`capture::CaptureIndex`]) and robust plans ([`capture::RobustPlanner`]).

// Strict geometric tests are written `!(x > tau)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod budget;
pub mod capture;
pub mod contact;
pub mod dominance;
pub mod export;
mod graph;
pub mod graph_file;
pub mod grasp;
pub mod gripper;
pub mod ics;
mod label_estimate;
pub mod labels;
pub mod mesh;
pub mod pipeline;
pub mod pose;
mod prefetch;
pub mod progress;
pub mod query;
pub mod region;
pub mod search;

pub use gripper::Gripper;
pub use mesh::Polyhedron;
pub use schemas::ConfigRecord;
