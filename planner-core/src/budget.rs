//! What a build will cost, estimated before the costly part starts, and the limit it must
//! stay within.
//!
//! The prototypes of an object are cheap (they do not grow with the grid); their
//! placements, the edges between them and the file are what can exhaust a machine. Once
//! the prototypes are known, the number of configurations is exact
//! ([`crate::grasp::Prototypes::configurations`]), the number of edges is estimated from
//! the exact out-degrees of a random sample of configurations per base face, and the peak memory follows from both with the per-item costs below. A
//! build whose estimate passes its limit is refused before it allocates anything large.

use crate::contact::{rot2, BaseFrame};
use crate::dominance::{edge_site, is_edge, EdgeSite};
use crate::grasp::{shift_range, Prototypes};
use crate::Gripper;
use nalgebra::Vector2;
use rayon::prelude::*;
use std::fmt;

/// Bytes of peak memory a build takes per configuration: its record, its edge-test
/// inputs, and its share of the CSR and component arrays the writer builds.
pub const BYTES_PER_CONFIGURATION: u64 = 450;

/// Bytes of peak memory a build takes per edge: the edge list and the CSR both ways.
pub const BYTES_PER_EDGE: u64 = 16;

/// Memory a build takes whatever its size (the object, the prototypes, the threads).
pub const BASE_BYTES: u64 = 32 << 20;

/// Bytes of peak memory the label build takes per byte of labels in the file, as a
/// fraction (6/5): while it runs, every entry sits in a per-vertex list (4 bytes, half
/// of the file's 8, with the lists' spare room and the allocator's fragments on top);
/// the lists are freed as the file's entries are filled, and the links (the other 4
/// bytes) are found after that. Measured (docs/performance.md): 8x8 grid, 550 MB of
/// labels, a peak of 674 MiB, of which the build without labels takes 154 MiB (so about
/// 0.99 times the labels); 20x20, 10.8 GB of labels, 11.2 GiB, without labels 1.15 GiB
/// (1.0 times). The fraction is charged to the label budget, which the labels built stay
/// under, so a build whose labels fill their budget is still not under-counted.
pub const LABEL_BUILD_BYTES_PER_BYTE: (u64, u64) = (6, 5);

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
/// in the file (0 for none; the build of that many takes
/// [`LABEL_BUILD_BYTES_PER_BYTE`] times as much).
pub fn estimate(protos: &Prototypes, gripper: &Gripper, label_bytes: u64) -> Estimate {
    let configurations = protos.configurations(gripper);
    let (edges, edges_exact) = estimate_edges(protos, gripper);
    let bytes = BASE_BYTES
        .saturating_add(configurations.saturating_mul(BYTES_PER_CONFIGURATION))
        .saturating_add(edges.saturating_mul(BYTES_PER_EDGE))
        .saturating_add(
            label_bytes.saturating_mul(LABEL_BUILD_BYTES_PER_BYTE.0) / LABEL_BUILD_BYTES_PER_BYTE.1,
        );
    Estimate {
        configurations,
        edges,
        edges_exact,
        bytes,
    }
}

/// The edges: the exact out-degree of a random sample of each base face's
/// configurations, times the configurations.
///
/// For a source a and a target prototype, a -> (prototype, shift) is an edge exactly when
/// the shift moves b's pins so that a's position lies in b's free triangle at θ_a
/// (`dominance`'s key inequalities, linear in the shift): the triangle's bounding box
/// gives the few shifts to test, and each is tested with the edge rule itself.
fn estimate_edges(protos: &Prototypes, gripper: &Gripper) -> (u64, bool) {
    let nf = protos.frames.len();
    let mut by_face: Vec<Vec<(usize, u64)>> = vec![Vec::new(); nf];
    for (i, p) in protos.prototypes.iter().enumerate() {
        let layer = &protos.layers[p.layer as usize];
        let n = placements(protos, i, gripper).count() as u64;
        if n > 0 {
            by_face[layer.base_face].push((i, n));
        }
    }
    let mut rng = SplitMix::new(0x9e37_79b9_7f4a_7c15);
    let mut total = 0f64;
    let mut exact = true;
    // Each sampled source is tested against every target prototype of its face, so the
    // work is the sample times the targets: the pair budget is shared among the faces.
    let faces_with_work = by_face.iter().filter(|m| m.len() > 1).count().max(1);
    let pairs_per_face = PAIR_BUDGET / faces_with_work;
    for (face, members) in by_face.iter().enumerate() {
        let n: u64 = members.iter().map(|m| m.1).sum();
        if n < 2 {
            continue;
        }
        let sample = (pairs_per_face / members.len().max(1)).clamp(MIN_SAMPLE, DEGREE_SAMPLE);
        let frame = &protos.frames[face];
        let targets: Vec<Target> = members
            .iter()
            .map(|&(proto, _)| Target::new(protos, proto, frame, gripper))
            .collect();
        let sources: Vec<(usize, i32, i32)> = if n as usize <= sample {
            members
                .iter()
                .flat_map(|&(proto, _)| placements(protos, proto, gripper))
                .map(|(q, r, proto)| (proto, q, r))
                .collect()
        } else {
            exact = false;
            (0..sample)
                .map(|_| {
                    // A placement drawn uniformly among the face's configurations.
                    let mut pick = rng.below(n);
                    let mut chosen = members[0].0;
                    for &(proto, count) in members {
                        if pick < count {
                            chosen = proto;
                            break;
                        }
                        pick -= count;
                    }
                    let layer = &protos.layers[protos.prototypes[chosen].layer as usize];
                    let (q_lo, _, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
                    let rows = (r_hi - r_lo + 1) as u64;
                    (
                        chosen,
                        q_lo + (pick / rows) as i32,
                        r_lo + (pick % rows) as i32,
                    )
                })
                .collect()
        };
        let degrees: u64 = sources
            .par_iter()
            .map(|&(proto, q, r)| {
                let a = site(protos, proto, q, r, frame, gripper);
                targets
                    .iter()
                    .map(|t| t.edges_from(&a, (proto, q, r), protos, frame, gripper))
                    .sum::<u64>()
            })
            .sum();
        total += degrees as f64 / sources.len() as f64 * n as f64;
    }
    (total.round() as u64, exact)
}

/// Most sources sampled per base face for the edge estimate (all of them when fewer).
const DEGREE_SAMPLE: usize = 400;

/// Fewest sources sampled per base face, however many targets it has.
const MIN_SAMPLE: usize = 8;

/// (Sampled source, target prototype) pairs the edge estimate tests over all base faces:
/// a few seconds on two cores. Without it a 24-face sphere's estimate (400 sources against
/// about 9,600 targets on each of 24 faces) took longer than building its edges; the
/// bundled object (4 faces of about 1,600 targets) keeps its full sample of 400.
const PAIR_BUDGET: usize = 4_000_000;

/// A target prototype of the edge estimate: its lines at its first placement.
struct Target {
    proto: usize,
    site: EdgeSite,
    q0: i32,
    r0: i32,
    range: (i32, i32, i32, i32),
}

impl Target {
    fn new(protos: &Prototypes, proto: usize, frame: &BaseFrame, gripper: &Gripper) -> Target {
        let layer = &protos.layers[protos.prototypes[proto].layer as usize];
        let range = shift_range(&layer.offsets, gripper);
        let (q0, r0) = (range.0, range.2);
        Target {
            proto,
            site: site(protos, proto, q0, r0, frame, gripper),
            q0,
            r0,
            range,
        }
    }

    /// Edges from `a` (the configuration `key`) to this prototype's placements.
    fn edges_from(
        &self,
        a: &EdgeSite,
        key: (usize, i32, i32),
        protos: &Prototypes,
        frame: &BaseFrame,
        gripper: &Gripper,
    ) -> u64 {
        let (c, s) = a.cos_sin;
        // Shifting b by d moves each line's right-hand side by d · u_i: a -> b(d) needs
        // d · u_i >= t_a · u_i - s_i(b) for i = 1, 2, 3.
        let u = self.site.lines.map(|l| rot2(&l.horiz, c, s));
        let k: [f64; 3] = std::array::from_fn(|i| {
            a.t.dot(&u[i]) - self.site.lines[i].rhs(&u[i], self.site.usable)
        });
        let (q_lo, q_hi, r_lo, r_hi) = self.range;
        let pitch = gripper.pitch;
        let (dq, dr) = match bounding_box(&u, &k) {
            Some([x0, x1, y0, y1]) => (
                ((x0 / pitch).floor() as i64, (x1 / pitch).ceil() as i64),
                ((y0 / pitch).floor() as i64, (y1 / pitch).ceil() as i64),
            ),
            // Unbounded (the normals do not surround the origin at this θ): every shift.
            None => (
                ((q_lo - self.q0) as i64, (q_hi - self.q0) as i64),
                ((r_lo - self.r0) as i64, (r_hi - self.r0) as i64),
            ),
        };
        let mut count = 0;
        let q_from = (self.q0 as i64 + dq.0).max(q_lo as i64);
        let q_to = (self.q0 as i64 + dq.1).min(q_hi as i64);
        let r_from = (self.r0 as i64 + dr.0).max(r_lo as i64);
        let r_to = (self.r0 as i64 + dr.1).min(r_hi as i64);
        for q in q_from..=q_to {
            for r in r_from..=r_to {
                let (q, r) = (q as i32, r as i32);
                if (self.proto, q, r) == key {
                    continue;
                }
                let b = site(protos, self.proto, q, r, frame, gripper);
                if is_edge(&[a.clone(), b], 0, 1) {
                    count += 1;
                }
            }
        }
        count
    }
}

/// The bounding box `[x_lo, x_hi, y_lo, y_hi]` of `{d : d · u_i >= k_i}` when it is a
/// bounded triangle (empty: a box that holds no shift), `None` when it is unbounded.
fn bounding_box(u: &[Vector2<f64>; 3], k: &[f64; 3]) -> Option<[f64; 4]> {
    let cross = |a: &Vector2<f64>, b: &Vector2<f64>| a.x * b.y - a.y * b.x;
    let c = [
        cross(&u[0], &u[1]),
        cross(&u[1], &u[2]),
        cross(&u[2], &u[0]),
    ];
    // Bounded exactly when the three normals surround the origin.
    if !(c.iter().all(|&x| x > 0.0) || c.iter().all(|&x| x < 0.0)) {
        return None;
    }
    let mut bb = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for (i, j) in [(0, 1), (1, 2), (2, 0)] {
        let det = cross(&u[i], &u[j]);
        // d · u_i = k_i and d · u_j = k_j.
        let x = (k[i] * u[j].y - k[j] * u[i].y) / det;
        let y = (u[i].x * k[j] - u[j].x * k[i]) / det;
        bb = [bb[0].min(x), bb[1].max(x), bb[2].min(y), bb[3].max(y)];
    }
    Some(bb)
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

/// A small deterministic generator: an estimate must be the same on every run.
pub(crate) struct SplitMix(u64);

impl SplitMix {
    /// A generator started from `seed`.
    pub(crate) fn new(seed: u64) -> SplitMix {
        SplitMix(seed)
    }

    /// The next 64 random bits.
    pub(crate) fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (n > 0), without the modulo bias that matters at these sizes.
    pub(crate) fn below(&mut self, n: u64) -> u64 {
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

/// Gives memory freed by the program back to the operating system where the allocator
/// keeps it otherwise: glibc's `malloc` returns only the top of its heap on `free`, so
/// many small blocks freed while a large array is filled would still count towards the
/// peak. Elsewhere a no-op.
pub(crate) fn return_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: `malloc_trim` only releases free pages of the allocator's own arenas; it
    // takes no pointer and is safe to call from any thread at any time.
    unsafe {
        libc::malloc_trim(0);
    }
}
