//! What a build will cost, estimated before the costly part starts, and the limit it must
//! stay within.
//!
//! The prototypes of an object are cheap (they do not grow with the grid); their
//! placements, the edges between them and the file are what can exhaust a machine. Once
//! the prototypes are known, the number of configurations is exact
//! ([`crate::grasp::Prototypes::configurations`]), the number of edges is estimated by
//! testing every pair of a random sample of configurations per base face with the edge
//! rule itself, and the peak memory follows from both with the per-item costs below. A
//! build whose estimate passes its limit is refused before it allocates anything large.

use crate::contact::BaseFrame;
use crate::dominance::{edge_site, is_edge, EdgeSite};
use crate::grasp::{shift_range, Prototypes};
use crate::Gripper;
use rayon::prelude::*;
use std::fmt;

/// Bytes of peak memory a build takes per configuration: its record, its edge-test
/// inputs, and its share of the CSR and component arrays the writer builds.
pub const BYTES_PER_CONFIGURATION: u64 = 450;

/// Bytes of peak memory a build takes per edge: the edge list and the CSR both ways.
pub const BYTES_PER_EDGE: u64 = 16;

/// Memory a build takes whatever its size (the object, the prototypes, the threads).
pub const BASE_BYTES: u64 = 32 << 20;

/// Configurations sampled per base face for the edge estimate.
const EDGE_SAMPLE: usize = 1500;

/// What a build is expected to take.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// Configurations (exact).
    pub configurations: u64,
    /// Edges (estimated from a sample; exact when every configuration was sampled).
    pub edges: u64,
    /// Whether `edges` is exact.
    pub edges_exact: bool,
    /// Peak memory of the build, in bytes, labels included.
    pub bytes: u64,
}

impl fmt::Display for Estimate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} configurations, {}{} edges, about {} of memory",
            self.configurations,
            if self.edges_exact { "" } else { "about " },
            self.edges,
            human_bytes(self.bytes)
        )
    }
}

/// `bytes` as a short figure ("1.4 GiB").
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else if b >= (1u64 << 20) as f64 {
        format!("{:.0} MiB", b / (1u64 << 20) as f64)
    } else {
        format!("{:.0} KiB", b / 1024.0)
    }
}

/// The estimate for placing `protos` on `gripper`, with `label_bytes` of distance labels
/// (0 for none).
pub fn estimate(protos: &Prototypes, gripper: &Gripper, label_bytes: u64) -> Estimate {
    let configurations = protos.configurations(gripper);
    let (edges, edges_exact) = estimate_edges(protos, gripper);
    let bytes = BASE_BYTES
        .saturating_add(configurations.saturating_mul(BYTES_PER_CONFIGURATION))
        .saturating_add(edges.saturating_mul(BYTES_PER_EDGE))
        .saturating_add(label_bytes);
    Estimate {
        configurations,
        edges,
        edges_exact,
        bytes,
    }
}

/// The edges, from every pair of a sample of each base face's configurations: a sample
/// pair is an edge as often as any pair of that base face is.
fn estimate_edges(protos: &Prototypes, gripper: &Gripper) -> (u64, bool) {
    let nf = protos.frames.len();
    // Per base face: (prototype, placements) and the face's total.
    let mut by_face: Vec<Vec<(usize, u64)>> = vec![Vec::new(); nf];
    for (i, p) in protos.prototypes.iter().enumerate() {
        let layer = &protos.layers[p.layer as usize];
        let (q_lo, q_hi, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
        let n = (q_hi - q_lo + 1).max(0) as u64 * (r_hi - r_lo + 1).max(0) as u64;
        if n > 0 {
            by_face[layer.base_face].push((i, n));
        }
    }
    let mut rng = SplitMix(0x9e37_79b9_7f4a_7c15);
    let mut total = 0f64;
    let mut exact = true;
    for (face, members) in by_face.iter().enumerate() {
        let n: u64 = members.iter().map(|m| m.1).sum();
        if n < 2 {
            continue;
        }
        let frame = &protos.frames[face];
        let sites: Vec<EdgeSite> = if n as usize <= EDGE_SAMPLE {
            members
                .iter()
                .flat_map(|&(proto, _)| placements(protos, proto, gripper))
                .map(|(q, r, proto)| site(protos, proto, q, r, frame, gripper))
                .collect()
        } else {
            exact = false;
            (0..EDGE_SAMPLE)
                .map(|_| {
                    // A placement drawn uniformly among the face's configurations.
                    let mut pick = rng.below(n);
                    let &(proto, _) = members
                        .iter()
                        .find(|m| {
                            if pick < m.1 {
                                true
                            } else {
                                pick -= m.1;
                                false
                            }
                        })
                        .unwrap_or(&members[0]);
                    let layer = &protos.layers[protos.prototypes[proto].layer as usize];
                    let (q_lo, _, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
                    let rows = (r_hi - r_lo + 1) as u64;
                    let q = q_lo + (pick / rows) as i32;
                    let r = r_lo + (pick % rows) as i32;
                    site(protos, proto, q, r, frame, gripper)
                })
                .collect()
        };
        let s = sites.len();
        let hits: u64 = (0..s)
            .into_par_iter()
            .map(|a| (0..s).filter(|&b| is_edge(&sites, a, b)).count() as u64)
            .sum();
        let pairs = (s * (s - 1)) as f64;
        total += hits as f64 / pairs * (n as f64) * (n as f64 - 1.0);
    }
    (total.round() as u64, exact)
}

fn placements(
    protos: &Prototypes,
    proto: usize,
    gripper: &Gripper,
) -> impl Iterator<Item = (i32, i32, usize)> {
    let layer = &protos.layers[protos.prototypes[proto].layer as usize];
    let (q_lo, q_hi, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
    (q_lo..=q_hi).flat_map(move |q| (r_lo..=r_hi).map(move |r| (q, r, proto)))
}

fn site(
    protos: &Prototypes,
    proto: usize,
    q: i32,
    r: i32,
    frame: &BaseFrame,
    gripper: &Gripper,
) -> EdgeSite {
    let c = protos.record(proto, q, r, gripper);
    edge_site(&c, &protos.layers[c.layer as usize], frame, gripper)
}

/// A small deterministic generator: the estimate must be the same on every run.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0), without the modulo bias that matters at these sizes.
    fn below(&mut self, n: u64) -> u64 {
        ((self.next() as u128 * n as u128) >> 64) as u64
    }
}

/// The memory this process may use: the smaller of what the machine has available
/// (`MemAvailable`) and the address-space limit (`ulimit -v`), if the system says.
pub fn available_memory() -> Option<u64> {
    let available = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemAvailable:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<u64>().ok())
            .map(|kb| kb * 1024)
    });
    let limit = std::fs::read_to_string("/proc/self/limits")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("Max address space"))
                .and_then(|l| l.split_whitespace().nth(3))
                .and_then(|v| v.parse::<u64>().ok())
        });
    match (available, limit) {
        (Some(a), Some(l)) => Some(a.min(l)),
        (a, l) => a.or(l),
    }
}
