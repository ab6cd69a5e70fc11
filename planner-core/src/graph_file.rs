//! The graph file: configurations and transition edges, memory-mapped and read in place.
//!
//! (Format, writer and validating reader: to be written. See `docs/graph-format.md`.)

use crate::gripper::Gripper;
use schemas::ConfigRecord;
use serde::{Deserialize, Serialize};

/// The object as stored in a graph file: enough to re-check and to render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectMeta {
    /// Mesh vertices.
    pub vertices: Vec<[f64; 3]>,
    /// Face loops into `vertices`, counter-clockwise seen from outside, in face order.
    pub faces: Vec<Vec<u32>>,
}

/// Metadata of a graph: what it was built from, encoded with bincode in its own section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GraphMeta {
    /// The object.
    pub object: ObjectMeta,
    /// The gripper.
    pub gripper: Gripper,
    /// Where the object came from (a path, or "bundled").
    pub object_source: String,
    /// Where the gripper came from.
    pub gripper_source: String,
    /// Edge construction method ("dominance" or "brute").
    pub method: String,
    /// Layer count (position prototypes).
    pub layers: u32,
}

/// Everything a graph file is written from.
pub struct GraphData<'a> {
    /// Metadata.
    pub meta: &'a GraphMeta,
    /// Configurations, indexed by id.
    pub configs: &'a [ConfigRecord],
    /// Edges `(from, to)`, sorted and without duplicates.
    pub edges: &'a [(u32, u32)],
}
