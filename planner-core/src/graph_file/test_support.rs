//! Builders shared by the tests of this module and of `search`.

use super::build::Built;
use super::write::Encoded;
use super::*;
use crate::progress::Quiet;
use bytemuck::Zeroable;
use rand::{Rng, SeedableRng};
use std::path::Path;

pub(crate) use crate::graph::reference::{reach_matrix, weak_matrix};

/// A small gripper with every field set.
pub(crate) fn gripper() -> Gripper {
    Gripper {
        grid: [5, 5],
        pitch: 10.0,
        pin_radius: 1.0,
        height_step: 1.0,
        max_extension: 40,
        jaw_min: 0.0,
        jaw_max: 100.0,
        jaw_speed: 20.0,
        pin_speed: 10.0,
        approach_speed: 2.0,
    }
}

/// The metadata every test graph carries: a tetrahedron and [`gripper`].
pub(crate) fn meta() -> GraphMeta {
    GraphMeta {
        object: ObjectMeta {
            vertices: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            faces: vec![vec![0, 2, 1], vec![0, 1, 3], vec![0, 3, 2], vec![1, 2, 3]],
        },
        gripper: gripper(),
        object_source: "bundled".to_string(),
        gripper_source: "test".to_string(),
        method: "brute".to_string(),
        layers: 3,
    }
}

/// A configuration with distinctive values in every field.
pub(crate) fn config(rng: &mut impl Rng, base_face: u32) -> ConfigRecord {
    let mut c = ConfigRecord::zeroed();
    c.base_face = base_face;
    c.faces = [
        rng.gen_range(0..8),
        rng.gen_range(0..8),
        rng.gen_range(0..8),
    ];
    for p in &mut c.pins {
        *p = [
            rng.gen_range(0..5),
            rng.gen_range(0..5),
            rng.gen_range(1..40),
        ];
    }
    c.layer = rng.gen_range(0..10);
    c.jaw = rng.gen_range(1.0..50.0);
    c.jaw_critical = c.jaw + rng.gen_range(0.0..10.0);
    c.x = rng.gen_range(-30.0..30.0);
    c.y = rng.gen_range(-30.0..30.0);
    c.theta = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
    for r in &mut c.rotation {
        *r = [rng.gen(), rng.gen(), rng.gen()];
    }
    c.translation = [rng.gen(), rng.gen(), rng.gen()];
    c
}

/// Configurations on `faces` base faces and edges that never change base face,
/// sorted and deduplicated. `p_in` is the edge probability inside a cluster of ids,
/// `p_out` between clusters of the same face, mostly forward in cluster order: this
/// gives several SCCs per component, several components per face, and DAG structure.
pub(crate) fn random_graph(
    seed: u64,
    n: usize,
    faces: u32,
    clusters: usize,
    p_in: f64,
    p_out: f64,
) -> (Vec<ConfigRecord>, Vec<(u32, u32)>) {
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let configs: Vec<ConfigRecord> = (0..n)
        .map(|_| {
            let face = rng.gen_range(0..faces);
            config(&mut rng, face)
        })
        .collect();
    let cluster: Vec<usize> = (0..n).map(|_| rng.gen_range(0..clusters.max(1))).collect();
    let mut edges = Vec::new();
    for u in 0..n {
        for v in 0..n {
            if u == v || configs[u].base_face != configs[v].base_face {
                continue;
            }
            let p = if cluster[u] == cluster[v] {
                p_in
            } else if cluster[u] < cluster[v] {
                p_out
            } else {
                p_out / 8.0
            };
            if rng.gen_bool(p) {
                edges.push((u as u32, v as u32));
            }
        }
    }
    (configs, edges)
}

/// The file bytes `write_graph_with` would write, without touching the disk.
pub(crate) fn graph_bytes(
    configs: &[ConfigRecord],
    edges: &[(u32, u32)],
    opts: &WriteOptions,
) -> Vec<u8> {
    let meta = meta();
    let data = GraphData {
        meta: &meta,
        configs,
        edges,
    };
    let built = Built::new(Path::new("<test>"), &data, opts, &Quiet).expect("valid test input");
    let mut out = Vec::new();
    Encoded::new(&built.contents)
        .write_to(&mut out, &mut |_| Ok(()))
        .expect("writing to a Vec");
    out
}

/// `bytes` opened with the default checks, as the file `<test>`.
pub(crate) fn open_bytes(bytes: &[u8]) -> Result<Graph, GraphFileError> {
    Graph::from_bytes(bytes, Path::new("<test>"), &OpenOptions::default())
}
