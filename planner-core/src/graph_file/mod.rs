//! The graph file: configurations and transition edges, memory-mapped and read in place.
//!
//! A graph file holds everything a planner needs to answer queries without building
//! anything at start-up: the configurations ([`ConfigRecord`]s, viewed in place), the
//! forward and reverse adjacency in CSR form, the strongly and weakly connected components
//! and a reachability index over the SCC condensation. The byte layout, the validation
//! order and the reasoning behind the reachability index are in `docs/graph-format.md`;
//! this module is the only writer and reader of that format.
//!
//! * [`write_graph`] (or [`write_graph_with`]) computes the derived data and writes the
//!   file atomically (temporary file, fsync, rename, fsync of the directory), because a
//!   file that changes under a live map is undefined behaviour for every reader.
//! * [`Graph::open`] maps the file read-only and validates it completely before handing
//!   out any view, so that no accessor and no search can read out of bounds or panic,
//!   and (with the default [`OpenOptions`]) no search walks an edge the file does not
//!   contain.
//!
//! One job per file:
//!
//! * `format`: magic, version, byte order, header and section-table records, section
//!   kinds, alignment, checksums and the graph hash; the sizes the format document
//!   quotes are `const` assertions there.
//! * `build`: the entry points; checks the input, derives the index with
//!   `crate::graph` and the distance labels with [`crate::labels`], then writes.
//! * `write`: the byte writer; lays out the sections it is given and writes them
//!   atomically.
//! * `open`: [`Graph`], [`OpenOptions`], the backing map and the typed views.
//! * `validate`: every check [`Graph::open`] makes, in the documented order.
//! * `error`: [`GraphFileError`].

use crate::gripper::Gripper;
use crate::mesh::{MeshError, Polyhedron};
use schemas::ConfigRecord;
use serde::{Deserialize, Serialize};

mod build;
mod error;
mod format;
mod open;
mod validate;
mod write;

#[cfg(test)]
pub(crate) mod test_support;
#[cfg(test)]
mod tests;

pub use build::{
    write_graph, write_graph_with, write_graph_with_progress, WriteOptions, WriteSummary,
    DEFAULT_CLOSURE_BUDGET, DEFAULT_LABEL_BUDGET,
};
pub use error::{GraphFileError, JumpsSkipped};
pub use format::{source_hash, FORMAT_VERSION, MAGIC, SECTION_ALIGN};
pub use open::{Graph, OpenOptions};
pub use write::remove_temp_files;

/// The object as stored in a graph file: enough to re-check and to render.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObjectMeta {
    /// Mesh vertices.
    pub vertices: Vec<[f64; 3]>,
    /// Face loops into `vertices`, counter-clockwise seen from outside, in face order.
    pub faces: Vec<Vec<u32>>,
}

impl ObjectMeta {
    /// The description of `poly`: its vertices and face loops, in its face order.
    pub fn of(poly: &Polyhedron) -> ObjectMeta {
        ObjectMeta {
            vertices: poly.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(),
            faces: poly
                .faces()
                .iter()
                .map(|f| f.loop_.iter().map(|&v| v as u32).collect())
                .collect(),
        }
    }

    /// The polyhedron again, with the same face numbers (the loops are its maximal faces
    /// already, so nothing merges), checked like any mesh.
    pub fn polyhedron(&self) -> Result<Polyhedron, MeshError> {
        let vertices = self
            .vertices
            .iter()
            .map(|v| nalgebra::Point3::new(v[0], v[1], v[2]))
            .collect();
        let polygons = self
            .faces
            .iter()
            .map(|f| f.iter().map(|&v| v as usize).collect())
            .collect();
        Polyhedron::from_polygons(vertices, polygons, "graph metadata")
    }

    /// The object's size (bounding-box diagonal), without rebuilding the polyhedron.
    pub fn size(&self) -> f64 {
        crate::pose::size_of(self.vertices.iter().copied())
    }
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
