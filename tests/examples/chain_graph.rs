//! Writes a synthetic graph file whose transitions form one chain 0 → 1 → … → n−1, so that
//! the plan from 0 to k has exactly k steps: the fixture for clients in other languages
//! (`clients/python/tests`) to check that plans longer than one reply
//! (`schemas::ipc::MAX_REPLY_CONFIGS` configurations) are reassembled whole.
//!
//! ```text
//! chain_graph OUT N
//! ```
//!
//! The configurations are not physical (a 10 mm cube with made-up pins, poses 0.1 mm
//! apart): the file only serves plans, which is all the fixture needs.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use planner_core::graph_file::{write_graph, GraphData, GraphMeta};
use planner_core::Gripper;
use schemas::ConfigRecord;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [out, n] = args.as_slice() else {
        bail!("usage: chain_graph OUT N");
    };
    let out = PathBuf::from(out);
    let n: u32 = n
        .parse()
        .with_context(|| format!("N `{n}` is not a count"))?;
    if n < 2 {
        bail!("N must be at least 2");
    }
    let configs: Vec<ConfigRecord> = (0..n)
        .map(|i| ConfigRecord {
            base_face: 0,
            faces: [1, 2, 3],
            pins: [[1, 1, 2], [2, 3, 4], [3, 1, 5]],
            layer: i % 4,
            jaw: 15.0,
            jaw_critical: 40.0,
            x: 10.0 + f64::from(i) * 0.1,
            y: 20.0,
            theta: 0.0,
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [10.0 + f64::from(i) * 0.1, 20.0, 0.0],
        })
        .collect();
    let edges: Vec<(u32, u32)> = (1..n).map(|i| (i - 1, i)).collect();
    let mut gripper = Gripper::bundled();
    gripper.jaw_max = 100.0;
    let meta = GraphMeta {
        object: e2e_tests::cube_meta(),
        gripper,
        object_source: "synthetic chain (clients' test fixture)".into(),
        gripper_source: "bundled".into(),
        method: "synthetic".into(),
        layers: 4,
    };
    let data = GraphData {
        meta: &meta,
        configs: &configs,
        edges: &edges,
    };
    write_graph(&out, &data).with_context(|| format!("cannot write {}", out.display()))?;
    Ok(())
}
