//! Enumeration of immobilizing configurations: prototypes and their shifts (§3.1).
//!
//! The structure of the problem does most of the work:
//!
//! * The orientation θ0 of an immobilizing configuration depends only on the base face, the
//!   three faces and the pins' *relative* cells (§2.2), so it is computed once per
//!   *layer* (a position prototype: first pin at the origin).
//! * For fixed cells every contact, equilibrium and clearance quantity is affine in the
//!   extensions `k`, and adding the same integer to all three leaves the pose unchanged.
//!   So each condition is an affine inequality in the relative extensions
//!   `(j2, j3) = (k2 - k1, k3 - k1)`; the feasible integer points are found row by row, and
//!   the canonical common offset is then a closed form.
//! * Shifting a prototype across the grid moves the pose by the same shift and changes
//!   nothing else, δ* included.

use crate::contact::{meeting_point, pin_in_base, pin_lines, BaseFrame, FaceTriple};
use crate::ics::critical_jaw;
use crate::mesh::Polyhedron;
use crate::Gripper;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use schemas::ConfigRecord;
use std::sync::atomic::{AtomicUsize, Ordering};

/// A layer: one position prototype, all of whose configurations share θ.
#[derive(Clone, Debug)]
pub struct Layer {
    /// The resting face.
    pub base_face: usize,
    /// The three faces and their force weights.
    pub triple: FaceTriple,
    /// Cells of the pins relative to the first pin (whose offset is `[0, 0]`).
    pub offsets: [[i32; 2]; 3],
    /// The immobilized orientation θ0.
    pub theta: f64,
    /// Amplitude A of the contact sinusoid.
    pub amplitude: f64,
}

/// A prototype with its canonical extensions: a configuration before shifts.
#[derive(Clone, Debug)]
pub struct Prototype {
    /// Index into [`Enumeration::layers`].
    pub layer: u32,
    /// Canonical extensions.
    pub k: [u32; 3],
    /// δ0.
    pub jaw: f64,
    /// δ*.
    pub jaw_critical: f64,
    /// Base-face centroid with the first pin at cell (0, 0).
    pub t: Vector2<f64>,
}

/// Counts and timings of an enumeration.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EnumStats {
    /// Base faces tried (all faces).
    pub base_faces: usize,
    /// Face triples that pass force closure, over all base faces.
    pub face_triples: usize,
    /// Position prototypes with at least one immobilizing extension triple.
    pub layers: usize,
    /// Prototypes with their extension triples (configurations before shifts).
    pub prototypes: usize,
    /// Configurations after shifts.
    pub configurations: usize,
    /// Configurations (after shifts) that satisfy every other condition but put a pin's
    /// tip centre below `pin_radius`, into the bottom plate (model.md, condition 2).
    pub below_plate: usize,
    /// Seconds spent on prototypes and their extensions.
    pub prototype_seconds: f64,
    /// Seconds spent on δ*.
    pub ics_seconds: f64,
    /// Seconds spent on shifts.
    pub shift_seconds: f64,
}

/// The result of enumerating an object on a gripper.
#[derive(Clone, Debug)]
pub struct Enumeration {
    /// Base frames, by face number.
    pub frames: Vec<BaseFrame>,
    /// Layers (position prototypes).
    pub layers: Vec<Layer>,
    /// Prototypes with extensions.
    pub prototypes: Vec<Prototype>,
    /// All configurations, in a deterministic order (by base face, layer, prototype, shift).
    pub configs: Vec<ConfigRecord>,
    /// Counts and timings.
    pub stats: EnumStats,
}

/// Everything derived from one configuration's cells and extensions: δ0, the pose and the
/// quantities that must stay inside the face polygons.
#[derive(Clone, Debug)]
pub struct Derived {
    /// δ0 = B - A.
    pub jaw: f64,
    /// Gripper (x, y) of the base-face centroid.
    pub t: Vector2<f64>,
    /// Pin feet on their faces, base frame.
    pub feet: [Vector3<f64>; 3],
    /// Point of application of the base reaction, base frame (z = 0).
    pub base_point: Vector3<f64>,
    /// Residual moment about z of the contact forces (≈ 0 at θ0).
    pub moment_z: f64,
}

/// Evaluate a layer at extensions `k` (real-valued, so affine coefficients can be taken).
pub fn derive(
    frame: &BaseFrame,
    layer: &Layer,
    pins: &[Vector2<f64>; 3],
    k: &[f64; 3],
    gripper: &Gripper,
) -> Derived {
    let tr = &layer.triple;
    let jaw = tr.b(frame, k, gripper) - layer.amplitude;
    let lines = pin_lines(frame, &tr.faces, pins, k, gripper);
    let t = meeting_point(&lines, layer.theta, jaw);
    let mut moment = Vector3::zeros();
    let feet = std::array::from_fn(|i| {
        let m = frame.faces[tr.faces[i]].normal;
        let centre = pin_in_base(&pins[i], jaw - k[i] * gripper.height_step, &t, layer.theta);
        let foot = centre - gripper.pin_radius * m;
        moment += tr.mu[i] * foot.cross(&m);
        foot
    });
    // Pins push along -m_i with weights μ_i, the plate along +z with weight 1 at b:
    // Σ foot_i × (-μ_i m_i) + b × e_z = 0 fixes b's two horizontal coordinates.
    let base_point = Vector3::new(-moment.y, moment.x, 0.0);
    Derived {
        jaw,
        t,
        feet,
        base_point,
        moment_z: moment.z,
    }
}

/// The margins of every polygon condition (pin feet inside their faces, base reaction
/// inside the base polygon), in a fixed order. A configuration satisfies them when all
/// exceed τ.
pub fn margins(frame: &BaseFrame, layer: &Layer, d: &Derived, out: &mut Vec<f64>) {
    out.clear();
    for i in 0..3 {
        for e in &frame.faces[layer.triple.faces[i]].edges {
            out.push(e.margin(&d.feet[i]));
        }
    }
    for e in &frame.faces[frame.base_face].edges {
        out.push(e.margin(&d.base_point));
    }
}

/// Pin gripper positions of a layer with the first pin at cell (0, 0).
pub fn layer_pins(layer: &Layer, gripper: &Gripper) -> [Vector2<f64>; 3] {
    layer.offsets.map(|[q, r]| {
        let (x, y) = gripper.pin_xy(q as i64, r as i64);
        Vector2::new(x, y)
    })
}

/// Enumerate every immobilizing configuration of `poly` on `gripper`.
pub fn enumerate(poly: &Polyhedron, gripper: &Gripper) -> Enumeration {
    let tau = poly.tolerance();
    let mut stats = EnumStats {
        base_faces: poly.faces().len(),
        ..EnumStats::default()
    };
    let frames: Vec<BaseFrame> = (0..poly.faces().len())
        .map(|f| BaseFrame::new(poly, f))
        .collect();

    let start = std::time::Instant::now();
    let mut triples = Vec::new();
    for frame in &frames {
        let n = frame.faces.len();
        for a in 0..n {
            for b in a + 1..n {
                for c in b + 1..n {
                    if [a, b, c].contains(&frame.base_face) {
                        continue;
                    }
                    if let Some(t) = FaceTriple::new(frame, [a, b, c]) {
                        triples.push((frame.base_face, t));
                    }
                }
            }
        }
    }
    stats.face_triples = triples.len();

    // Candidate layers: every pair of relative cells within reach of the object.
    let offsets = relative_offsets(gripper);
    let dropped = AtomicUsize::new(0);
    let found: Vec<(Layer, Vec<ExtensionTriple>)> = triples
        .par_iter()
        .flat_map_iter(|(base, triple)| {
            let frame = &frames[*base];
            let reach = horizontal_diameter(poly, frame) + 2.0 * gripper.pin_radius + tau;
            let mut out = Vec::new();
            for &o2 in &offsets {
                for &o3 in &offsets {
                    if o2 == o3 || !fits(gripper, &[[0, 0], o2, o3], reach) {
                        continue;
                    }
                    let mut layer = Layer {
                        base_face: *base,
                        triple: triple.clone(),
                        offsets: [[0, 0], o2, o3],
                        theta: 0.0,
                        amplitude: 0.0,
                    };
                    let pins = layer_pins(&layer, gripper);
                    let (a, theta) = triple.sinusoid(frame, &pins);
                    if !(a > tau) {
                        continue;
                    }
                    layer.theta = theta;
                    layer.amplitude = a;
                    let (protos, below) = extensions(frame, &layer, &pins, gripper, tau);
                    let shifts = shift_count(&layer.offsets, gripper);
                    if below > 0 {
                        dropped.fetch_add(below * shifts, Ordering::Relaxed);
                    }
                    if !protos.is_empty() {
                        out.push((layer, protos));
                    }
                }
            }
            out.into_iter()
        })
        .collect();
    stats.prototype_seconds = start.elapsed().as_secs_f64();
    stats.below_plate = dropped.into_inner();

    let start = std::time::Instant::now();
    let mut layers = Vec::with_capacity(found.len());
    let mut prototypes = Vec::new();
    for (li, (layer, protos)) in found.into_iter().enumerate() {
        for (k, jaw, t) in protos {
            prototypes.push(Prototype {
                layer: li as u32,
                k,
                jaw,
                jaw_critical: f64::NAN,
                t,
            });
        }
        layers.push(layer);
    }
    prototypes.par_iter_mut().for_each(|p| {
        let layer = &layers[p.layer as usize];
        let frame = &frames[layer.base_face];
        let pins = layer_pins(layer, gripper);
        let k = p.k.map(f64::from);
        p.jaw_critical = critical_jaw(frame, layer, &pins, &k, gripper, p.jaw);
    });
    stats.ics_seconds = start.elapsed().as_secs_f64();
    stats.layers = layers.len();
    stats.prototypes = prototypes.len();

    let start = std::time::Instant::now();
    let mut configs = Vec::new();
    for p in &prototypes {
        let layer = &layers[p.layer as usize];
        let frame = &frames[layer.base_face];
        let (q_lo, q_hi, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
        for sq in q_lo..=q_hi {
            for sr in r_lo..=r_hi {
                let (dx, dy) = gripper.pin_xy(sq as i64, sr as i64);
                let t = p.t + Vector2::new(dx, dy);
                let (rot, trans) = frame.pose(t.x, t.y, layer.theta);
                let pins = std::array::from_fn(|i| {
                    let [q, r] = layer.offsets[i];
                    [(q + sq) as u32, (r + sr) as u32, p.k[i]]
                });
                configs.push(ConfigRecord {
                    base_face: layer.base_face as u32,
                    faces: layer.triple.faces.map(|f| f as u32),
                    pins,
                    layer: p.layer,
                    jaw: p.jaw,
                    jaw_critical: p.jaw_critical,
                    x: t.x,
                    y: t.y,
                    theta: layer.theta,
                    rotation: [
                        [rot[(0, 0)], rot[(0, 1)], rot[(0, 2)]],
                        [rot[(1, 0)], rot[(1, 1)], rot[(1, 2)]],
                        [rot[(2, 0)], rot[(2, 1)], rot[(2, 2)]],
                    ],
                    translation: [trans.x, trans.y, trans.z],
                });
            }
        }
    }
    stats.shift_seconds = start.elapsed().as_secs_f64();
    stats.configurations = configs.len();
    Enumeration {
        frames,
        layers,
        prototypes,
        configs,
        stats,
    }
}

/// Offsets of a pin relative to the first one that fit on the grid, excluding (0, 0).
fn relative_offsets(gripper: &Gripper) -> Vec<[i32; 2]> {
    let (gq, gr) = (gripper.grid[0] as i32, gripper.grid[1] as i32);
    let mut v = Vec::new();
    for q in -(gq - 1)..gq {
        for r in -(gr - 1)..gr {
            if (q, r) != (0, 0) {
                v.push([q, r]);
            }
        }
    }
    v
}

/// Whether three relative cells fit on the grid together and are close enough that all
/// three pins can touch the object.
fn fits(gripper: &Gripper, cells: &[[i32; 2]; 3], reach: f64) -> bool {
    let span = |axis: usize| {
        let lo = cells.iter().map(|c| c[axis]).min().unwrap_or(0);
        let hi = cells.iter().map(|c| c[axis]).max().unwrap_or(0);
        hi - lo
    };
    if span(0) >= gripper.grid[0] as i32 || span(1) >= gripper.grid[1] as i32 {
        return false;
    }
    (0..3).all(|i| {
        (i + 1..3).all(|j| {
            let dq = (cells[i][0] - cells[j][0]) as f64;
            let dr = (cells[i][1] - cells[j][1]) as f64;
            dq.hypot(dr) * gripper.pitch <= reach
        })
    })
}

/// The range of shifts `(q_lo, q_hi, r_lo, r_hi)` that keep all pins on the grid.
pub fn shift_range(offsets: &[[i32; 2]; 3], gripper: &Gripper) -> (i32, i32, i32, i32) {
    let lo = |a: usize| offsets.iter().map(|c| c[a]).min().unwrap_or(0);
    let hi = |a: usize| offsets.iter().map(|c| c[a]).max().unwrap_or(0);
    (
        -lo(0),
        gripper.grid[0] as i32 - 1 - hi(0),
        -lo(1),
        gripper.grid[1] as i32 - 1 - hi(1),
    )
}

/// How many placements on the grid a layer with these relative cells has.
fn shift_count(offsets: &[[i32; 2]; 3], gripper: &Gripper) -> usize {
    let (q_lo, q_hi, r_lo, r_hi) = shift_range(offsets, gripper);
    let n = |lo: i32, hi: i32| (hi - lo + 1).max(0) as usize;
    n(q_lo, q_hi) * n(r_lo, r_hi)
}

/// Largest horizontal distance between two points of the object on this base face.
fn horizontal_diameter(poly: &Polyhedron, frame: &BaseFrame) -> f64 {
    let pts: Vec<Vector2<f64>> = poly
        .vertices()
        .iter()
        .map(|p| (frame.rotation * (p - frame.origin)).xy())
        .collect();
    let mut d: f64 = 0.0;
    for (i, a) in pts.iter().enumerate() {
        for b in &pts[i + 1..] {
            d = d.max((a - b).norm());
        }
    }
    d
}

/// A canonical extension triple of a layer: `(k, δ0, t)` with the first pin at (0, 0).
type ExtensionTriple = ([u32; 3], f64, Vector2<f64>);

/// The immobilizing extension triples of one layer, with canonical heights, and how many
/// triples satisfy every other condition but reach into the bottom plate.
///
/// A tip's height `δ0 - k_i h` does not change under the canonical shift, so a triple
/// whose canonical form reaches below the plate has no valid form at all.
fn extensions(
    frame: &BaseFrame,
    layer: &Layer,
    pins: &[Vector2<f64>; 3],
    gripper: &Gripper,
    tau: f64,
) -> (Vec<ExtensionTriple>, usize) {
    let max = gripper.max_extension as i64;
    // Affine coefficients of every margin and of δ0 in (j2, j3), at k1 = 0.
    let eval = |k: [f64; 3], buf: &mut Vec<f64>| {
        let d = derive(frame, layer, pins, &k, gripper);
        margins(frame, layer, &d, buf);
        d.jaw
    };
    let (mut m0, mut m2, mut m3) = (Vec::new(), Vec::new(), Vec::new());
    let jaw0 = eval([0.0, 0.0, 0.0], &mut m0);
    let jaw2 = eval([0.0, 1.0, 0.0], &mut m2) - jaw0;
    let jaw3 = eval([0.0, 0.0, 1.0], &mut m3) - jaw0;
    let c2: Vec<f64> = m2.iter().zip(&m0).map(|(a, b)| a - b).collect();
    let c3: Vec<f64> = m3.iter().zip(&m0).map(|(a, b)| a - b).collect();
    // A coefficient below this is treated as zero when bounding a row: the exact check
    // below decides those points anyway.
    let tiny = 1e-12 * (1.0 + gripper.height_step);

    let mut out = Vec::new();
    let mut below = 0;
    let mut buf = Vec::new();
    let h = gripper.height_step;
    for j2 in -max..=max {
        let (mut lo, mut hi) = (-max as f64, max as f64);
        for ((&v0, &a), &b) in m0.iter().zip(&c2).zip(&c3) {
            let rest = v0 + a * j2 as f64 - tau;
            if b > tiny {
                lo = lo.max(-rest / b);
            } else if b < -tiny {
                hi = hi.min(-rest / b);
            }
        }
        if lo > hi + 2.0 {
            continue;
        }
        let lo = (lo.ceil() as i64 - 1).max(-max);
        let hi = (hi.floor() as i64 + 1).min(max);
        for j3 in lo..=hi {
            let jaw_rel = jaw0 + jaw2 * j2 as f64 + jaw3 * j3 as f64;
            // Smallest common offset c: strict clearance, δ0 >= jaw_min, k >= 0.
            let clear =
                ((gripper.pin_radius + frame.height + tau - jaw_rel) / h).floor() as i64 + 1;
            let jaw_min = ((gripper.jaw_min - jaw_rel) / h).ceil() as i64;
            let nonneg = -(j2.min(j3).min(0));
            let c = clear.max(jaw_min).max(nonneg);
            let k = [c, c + j2, c + j3];
            if k.iter().any(|&ki| ki > max) {
                continue;
            }
            let kf = k.map(|ki| ki as f64);
            let d = derive(frame, layer, pins, &kf, gripper);
            if d.jaw > gripper.jaw_max
                || d.jaw < gripper.jaw_min
                || !(d.jaw - gripper.pin_radius - frame.height > tau)
            {
                continue;
            }
            margins(frame, layer, &d, &mut buf);
            if !buf.iter().all(|&m| m > tau) {
                continue;
            }
            if !kf
                .iter()
                .all(|&ki| gripper.clears_plate(gripper.tip_height(d.jaw, ki), tau))
            {
                below += 1;
                continue;
            }
            out.push((k.map(|ki| ki as u32), d.jaw, d.t));
        }
    }
    (out, below)
}
