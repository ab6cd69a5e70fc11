//! The transition graph's edges (§3.2): a -> b when the object at pose a lies in
//! V_b(δ'(b)), i.e. every pin of b, at b's extensions and jaw δ'(b), is on the free side of
//! its face's grown plane.
//!
//! For the pin lines of b at orientation θ_a with normals `u_i = Rz(θ_a) ĥ_i`, the test is
//! `t_a · u_i <= s_i(b)` for i = 1, 2, 3. Within one pair of layers (all a of layer A share
//! θ_a; all b of layer B share the faces, hence the `u_i`) the points `x(a) = (t_a · u_i)`
//! and the triangles `y(b) = (s_i(b))` live in one common 3D frame, and the edges are the
//! pairs with `x(a) <= y(b)` componentwise: 3D dominance.
//!
//! The dominance pairs are reported by divide and conquer on the first coordinate
//! (Preparata–Shamos style): the pairs that straddle the split already satisfy the first
//! coordinate, and are found by a sweep on the second coordinate with an ordered set on the
//! third. That costs O(N log² N + K) for N points and triangles and K pairs — output
//! sensitive, simpler than the O(N log N + K) merge variant, and the log factor is small at
//! these layer sizes. Layer pairs whose orientation lies outside every range of
//! orientations of B are skipped before any work.
//!
//! [`brute_force_edges`] tests every pair with the same two key functions, so the two
//! methods give bit-identical edge sets.

use crate::contact::BaseFrame;
use crate::contact::{pin_lines, rot2, PinLine};
use crate::grasp::{Enumeration, Layer};
use crate::ics::range_half_width;
use crate::pose::wrap_angle as wrap;
use crate::Gripper;
use nalgebra::Vector2;
use rayon::prelude::*;
use schemas::ConfigRecord;
use std::collections::BTreeSet;

/// What the edge test needs of one configuration, precomputed.
#[derive(Clone, Debug)]
pub struct EdgeSite {
    /// Its base face.
    pub base_face: u32,
    /// Its layer.
    pub layer: u32,
    /// Its pose (x, y).
    pub t: Vector2<f64>,
    /// cos θ, sin θ of its pose.
    pub cos_sin: (f64, f64),
    /// Its three pin lines (at its extensions).
    pub lines: [PinLine; 3],
    /// δ'(b) = min(δ*, jaw_max).
    pub usable: f64,
}

/// Precompute the edge test's inputs for every configuration.
pub fn edge_sites(en: &Enumeration, gripper: &Gripper) -> Vec<EdgeSite> {
    en.configs
        .iter()
        .map(|c| {
            let layer = &en.layers[c.layer as usize];
            edge_site(c, layer, &en.frames[layer.base_face], gripper)
        })
        .collect()
}

/// The edge test's inputs for one configuration of `layer`.
pub fn edge_site(
    c: &ConfigRecord,
    layer: &Layer,
    frame: &BaseFrame,
    gripper: &Gripper,
) -> EdgeSite {
    let pins = record_pins(c, gripper);
    let k = c.pins.map(|p| p[2] as f64);
    EdgeSite {
        base_face: c.base_face,
        layer: c.layer,
        t: Vector2::new(c.x, c.y),
        cos_sin: (c.theta.cos(), c.theta.sin()),
        lines: pin_lines(frame, &layer.triple.faces, &pins, &k, gripper),
        usable: c.jaw_usable(gripper.jaw_max),
    }
}

/// The normals `u_i` of b's lines at a's orientation.
fn normals(b: &EdgeSite, a_cos_sin: (f64, f64)) -> [Vector2<f64>; 3] {
    b.lines.map(|l| rot2(&l.horiz, a_cos_sin.0, a_cos_sin.1))
}

/// Point keys `x_i = t_a · u_i`.
fn point_keys(t: &Vector2<f64>, u: &[Vector2<f64>; 3]) -> [f64; 3] {
    // Adding 0.0 turns -0.0 into +0.0, so the ordered set agrees with `<=`.
    [t.dot(&u[0]) + 0.0, t.dot(&u[1]) + 0.0, t.dot(&u[2]) + 0.0]
}

/// Triangle keys `y_i = s_i(b)` at δ'(b).
fn triangle_keys(b: &EdgeSite, u: &[Vector2<f64>; 3]) -> [f64; 3] {
    [
        b.lines[0].rhs(&u[0], b.usable) + 0.0,
        b.lines[1].rhs(&u[1], b.usable) + 0.0,
        b.lines[2].rhs(&u[2], b.usable) + 0.0,
    ]
}

fn dominated(x: &[f64; 3], y: &[f64; 3]) -> bool {
    x[0] <= y[0] && x[1] <= y[1] && x[2] <= y[2]
}

/// Whether a -> b is an edge (the rule of `model.md`, evaluated directly).
pub fn is_edge(sites: &[EdgeSite], a: usize, b: usize) -> bool {
    let (sa, sb) = (&sites[a], &sites[b]);
    if a == b || sa.base_face != sb.base_face {
        return false;
    }
    let u = normals(sb, sa.cos_sin);
    dominated(&point_keys(&sa.t, &u), &triangle_keys(sb, &u))
}

/// Every edge by testing every ordered pair of configurations on the same base face: the
/// reference and the benchmark baseline.
pub fn brute_force_edges(sites: &[EdgeSite], progress: &(dyn Fn(u64) + Sync)) -> Vec<(u32, u32)> {
    let mut edges: Vec<(u32, u32)> = (0..sites.len())
        .into_par_iter()
        .flat_map_iter(|a| {
            let mut out = Vec::new();
            for b in 0..sites.len() {
                if is_edge(sites, a, b) {
                    out.push((a as u32, b as u32));
                }
            }
            progress(1);
            out.into_iter()
        })
        .collect();
    edges.par_sort_unstable();
    edges
}

/// Configurations grouped by layer, with what the range prefilter needs.
struct LayerGroup {
    base_face: u32,
    theta: f64,
    /// Largest half-width of the range of orientations at δ' over the layer.
    reach: f64,
    members: Vec<u32>,
    /// Each member's half-width of the range of orientations at δ' (-1: empty).
    half_widths: Vec<f64>,
}

/// Every edge by 3D dominance, one pair of layers at a time, layer pairs in parallel.
/// `progress` is called once per source layer done; the result is sorted.
pub fn dominance_edges(
    en: &Enumeration,
    sites: &[EdgeSite],
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<(u32, u32)> {
    let mut groups: Vec<LayerGroup> = en
        .layers
        .iter()
        .map(|l| LayerGroup {
            base_face: l.base_face as u32,
            theta: l.theta,
            reach: -1.0,
            members: Vec::new(),
            half_widths: Vec::new(),
        })
        .collect();
    for (i, (c, s)) in en.configs.iter().zip(sites).enumerate() {
        let g = &mut groups[c.layer as usize];
        g.members.push(i as u32);
        let hw = range_half_width(&en.layers[c.layer as usize], c.jaw, s.usable).unwrap_or(-1.0);
        g.half_widths.push(hw);
        g.reach = g.reach.max(hw);
    }
    // The prefilter only skips pairs no test could pass; the slack covers the rounding of
    // acos near the range's ends.
    const SLACK: f64 = 1e-6;
    // The bins take twice the slack: they only have to hold every pair the test below admits.
    let by_angle = AngleBins::new(&groups, 2.0 * SLACK);
    let mut edges: Vec<(u32, u32)> = (0..groups.len())
        .into_par_iter()
        .flat_map_iter(|ga| {
            let la = &groups[ga];
            let mut out = Vec::new();
            let (mut pts, mut pt_ids) = (Vec::new(), Vec::new());
            let (mut tris, mut tri_ids) = (Vec::new(), Vec::new());
            for lb in by_angle.around(la).iter().map(|&b| &groups[b as usize]) {
                if la.members.is_empty()
                    || lb.members.is_empty()
                    || wrap(la.theta - lb.theta).abs() > lb.reach + SLACK
                {
                    continue;
                }
                let cs = sites[la.members[0] as usize].cos_sin;
                let u = normals(&sites[lb.members[0] as usize], cs);
                // Only triangles non-empty at θ_a can hold a point, and only points below
                // the largest triangle key in every coordinate can be held.
                let dtheta = wrap(la.theta - lb.theta).abs();
                tris.clear();
                tri_ids.clear();
                for (&b, &hw) in lb.members.iter().zip(&lb.half_widths) {
                    if dtheta <= hw + SLACK {
                        tris.push(triangle_keys(&sites[b as usize], &u));
                        tri_ids.push(b);
                    }
                }
                if tris.is_empty() {
                    continue;
                }
                let hi: [f64; 3] = std::array::from_fn(|i| {
                    tris.iter().map(|t| t[i]).fold(f64::NEG_INFINITY, f64::max)
                });
                pts.clear();
                pt_ids.clear();
                for &a in &la.members {
                    let x = point_keys(&sites[a as usize].t, &u);
                    if x[0] <= hi[0] && x[1] <= hi[1] && x[2] <= hi[2] {
                        pts.push(x);
                        pt_ids.push(a);
                    }
                }
                if pts.is_empty() {
                    continue;
                }
                dominance_pairs(&pts, &tris, &mut |p, t| {
                    let (a, b) = (pt_ids[p], tri_ids[t]);
                    if a != b {
                        out.push((a, b));
                    }
                });
            }
            progress(1);
            out.into_iter()
        })
        .collect();
    edges.par_sort_unstable();
    edges
}

/// The layers of each base face by the angles their ranges of orientations cover, so
/// that a source layer meets only the target layers whose range can contain its θ
/// (instead of every layer of its base face).
struct AngleBins {
    /// `[base face][bin]`: the layers whose range, widened by the slack, meets the bin.
    bins: Vec<Vec<Vec<u32>>>,
}

impl AngleBins {
    const COUNT: usize = 512;

    fn new(groups: &[LayerGroup], slack: f64) -> AngleBins {
        use std::f64::consts::PI;
        let faces = groups
            .iter()
            .map(|g| g.base_face as usize + 1)
            .max()
            .unwrap_or(0);
        let mut bins = vec![vec![Vec::new(); Self::COUNT]; faces];
        for (i, g) in groups.iter().enumerate() {
            if g.members.is_empty() || g.reach < 0.0 {
                continue;
            }
            let face = &mut bins[g.base_face as usize];
            let r = g.reach + slack;
            if r >= PI {
                face.iter_mut().for_each(|b| b.push(i as u32));
                continue;
            }
            let (first, last) = (Self::bin(g.theta - r), Self::bin(g.theta + r));
            let mut b = first;
            loop {
                face[b].push(i as u32);
                if b == last {
                    break;
                }
                b = (b + 1) % Self::COUNT;
            }
        }
        AngleBins { bins }
    }

    fn bin(angle: f64) -> usize {
        use std::f64::consts::PI;
        let a = wrap(angle);
        (((a + PI) / (2.0 * PI) * Self::COUNT as f64) as usize).min(Self::COUNT - 1)
    }

    /// The layers whose range (with slack) may contain θ of `layer`, on its base face.
    fn around(&self, layer: &LayerGroup) -> &[u32] {
        self.bins
            .get(layer.base_face as usize)
            .map_or(&[], |face| &face[Self::bin(layer.theta)])
    }
}

#[derive(Clone, Copy)]
struct Item {
    key: [f64; 3],
    /// Index into points (if `is_box` false) or boxes.
    idx: u32,
    is_box: bool,
}

/// Report every pair `(p, b)` with `points[p] <= boxes[b]` componentwise.
pub fn dominance_pairs(
    points: &[[f64; 3]],
    boxes: &[[f64; 3]],
    emit: &mut dyn FnMut(usize, usize),
) {
    let mut items: Vec<Item> = points
        .iter()
        .enumerate()
        .map(|(i, k)| Item {
            key: *k,
            idx: i as u32,
            is_box: false,
        })
        .chain(boxes.iter().enumerate().map(|(i, k)| Item {
            key: *k,
            idx: i as u32,
            is_box: true,
        }))
        .collect();
    // Points before boxes on equal first keys, so "before" means "<=" in coordinate 0.
    items.sort_unstable_by(|a, b| a.key[0].total_cmp(&b.key[0]).then(a.is_box.cmp(&b.is_box)));
    let mut buf = Vec::with_capacity(items.len());
    split(&mut items, &mut buf, emit);
}

/// Below this many items, direct comparison beats further splitting (measured on the
/// default graph: the comparisons are a few instructions each).
const LEAF: usize = 96;

/// Report the pairs within `items` (sorted by coordinate 0, points first on ties), and
/// leave `items` sorted by coordinate 1, merge-sort style, so no level sorts again.
fn split(items: &mut [Item], buf: &mut Vec<Item>, emit: &mut dyn FnMut(usize, usize)) {
    if items.len() <= LEAF {
        for (i, p) in items.iter().enumerate() {
            if p.is_box {
                continue;
            }
            for b in &items[i + 1..] {
                if b.is_box && p.key[1] <= b.key[1] && p.key[2] <= b.key[2] {
                    emit(p.idx as usize, b.idx as usize);
                }
            }
        }
        items.sort_unstable_by(|a, b| a.key[1].total_cmp(&b.key[1]));
        return;
    }
    let mid = items.len() / 2;
    {
        let (left, right) = items.split_at_mut(mid);
        split(left, buf, emit);
        split(right, buf, emit);
        // Every point on the left precedes every box on the right in coordinate 0; both
        // halves are now in coordinate-1 order, so one sweep finds the straddling pairs.
        let mut active: BTreeSet<(OrdF64, u32)> = BTreeSet::new();
        let mut pts = left.iter().filter(|i| !i.is_box).peekable();
        for b in right.iter().filter(|i| i.is_box) {
            while let Some(p) = pts.next_if(|p| p.key[1] <= b.key[1]) {
                active.insert((OrdF64(p.key[2]), p.idx));
            }
            for &(_, p) in active.range(..=(OrdF64(b.key[2]), u32::MAX)) {
                emit(p as usize, b.idx as usize);
            }
        }
    }
    buf.clear();
    let (left, right) = items.split_at(mid);
    let (mut i, mut j) = (0, 0);
    while i < left.len() && j < right.len() {
        if left[i].key[1] <= right[j].key[1] {
            buf.push(left[i]);
            i += 1;
        } else {
            buf.push(right[j]);
            j += 1;
        }
    }
    buf.extend_from_slice(&left[i..]);
    buf.extend_from_slice(&right[j..]);
    items.copy_from_slice(buf);
}

/// An f64 ordered by `total_cmp` (keys are finite and never -0.0).
#[derive(Clone, Copy, PartialEq)]
struct OrdF64(f64);

impl Eq for OrdF64 {}

impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for OrdF64 {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// The layer pins of a configuration record's layer (for callers that only have records).
pub fn record_pins(rec: &ConfigRecord, gripper: &Gripper) -> [Vector2<f64>; 3] {
    rec.pins.map(|[q, r, _]| {
        let (x, y) = gripper.pin_xy(q as i64, r as i64);
        Vector2::new(x, y)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn dominance_pairs_match_all_pairs() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for round in 0..200 {
            let n = rng.gen_range(0..120);
            let m = rng.gen_range(0..120);
            // Small integer grids force many ties, the case that breaks careless sweeps.
            let span = if round % 2 == 0 { 4.0 } else { 1000.0 };
            let mut gen =
                || -> [f64; 3] { std::array::from_fn(|_| (rng.gen::<f64>() * span).floor()) };
            let pts: Vec<[f64; 3]> = (0..n).map(|_| gen()).collect();
            let bxs: Vec<[f64; 3]> = (0..m).map(|_| gen()).collect();
            let mut got = Vec::new();
            dominance_pairs(&pts, &bxs, &mut |p, b| got.push((p, b)));
            got.sort_unstable();
            let mut want = Vec::new();
            for (p, x) in pts.iter().enumerate() {
                for (b, y) in bxs.iter().enumerate() {
                    if dominated(x, y) {
                        want.push((p, b));
                    }
                }
            }
            assert_eq!(got, want, "round {round}");
        }
    }
}
