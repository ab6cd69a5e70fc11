//! The offline pipeline: enumerate, compute δ*, build the edges, and hand the result to the
//! graph file writer.

use crate::dominance::{brute_force_edges, dominance_edges, edge_sites};
use crate::graph_file::{GraphMeta, ObjectMeta};
use crate::grasp::{enumerate, EnumStats, Enumeration};
use crate::mesh::Polyhedron;
use crate::Gripper;
use std::time::Instant;

/// How the edges are found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EdgeMethod {
    /// 3D dominance per pair of layers (§3.2).
    Dominance,
    /// Every ordered pair tested: the reference.
    Brute,
}

impl EdgeMethod {
    /// The name stored in the graph file and accepted on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EdgeMethod::Dominance => "dominance",
            EdgeMethod::Brute => "brute",
        }
    }
}

pub use crate::progress::{Progress, Quiet};

/// A built graph, ready to be written.
pub struct Built {
    /// The configurations and their layers.
    pub enumeration: Enumeration,
    /// Edges, sorted, without duplicates.
    pub edges: Vec<(u32, u32)>,
    /// Metadata for the graph file.
    pub meta: GraphMeta,
    /// Seconds spent on the edges.
    pub edge_seconds: f64,
}

impl Built {
    /// The enumeration's counts and timings.
    pub fn stats(&self) -> &EnumStats {
        &self.enumeration.stats
    }
}

/// Enumerate the configurations of `poly` on `gripper` and build the transition graph.
pub fn build(
    poly: &Polyhedron,
    gripper: &Gripper,
    sources: (&str, &str),
    method: EdgeMethod,
    progress: &dyn Progress,
) -> Built {
    let enumeration = enumerate(poly, gripper);
    let start = Instant::now();
    let sites = edge_sites(&enumeration, gripper);
    let edges = match method {
        EdgeMethod::Dominance => {
            progress.start("edges (dominance)", enumeration.layers.len() as u64);
            dominance_edges(&enumeration, &sites, &|n| progress.advance(n))
        }
        EdgeMethod::Brute => {
            progress.start("edges (brute force)", sites.len() as u64);
            brute_force_edges(&sites, &|n| progress.advance(n))
        }
    };
    progress.finish();
    let edge_seconds = start.elapsed().as_secs_f64();
    let meta = GraphMeta {
        object: ObjectMeta::of(poly),
        gripper: gripper.clone(),
        object_source: sources.0.to_string(),
        gripper_source: sources.1.to_string(),
        method: method.name().to_string(),
        layers: enumeration.layers.len() as u32,
    };
    Built {
        enumeration,
        edges,
        meta,
        edge_seconds,
    }
}
