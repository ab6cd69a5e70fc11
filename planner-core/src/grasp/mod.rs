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
use crate::progress::{Progress, Quiet};
use crate::Gripper;
use nalgebra::{Vector2, Vector3};
use rayon::prelude::*;
use schemas::ConfigRecord;
use std::sync::atomic::{AtomicUsize, Ordering};

pub mod reach;
pub mod survey;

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

/// Limits an enumeration keeps: past them it stops before the work, saying what the work
/// would have been.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Most candidate face triples (over all base faces) to test for force closure. They
    /// grow with the fourth power of the number of faces.
    pub max_face_triples: u128,
}

impl Limits {
    /// No limit at all.
    pub const NONE: Limits = Limits {
        max_face_triples: u128::MAX,
    };

    /// The default: about a minute of force-closure tests on two cores.
    pub const DEFAULT: Limits = Limits {
        max_face_triples: 1_000_000_000,
    };
}

/// Why an enumeration was refused before it started.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TooLarge {
    /// The mesh has so many faces that testing every face triple would take hours.
    #[error(
        "{faces} faces give {triples:.3e} candidate face triples to test (at most {limit:.0e}): \
         simplify the mesh to at most about {suggested_faces} faces"
    )]
    FaceTriples {
        /// Faces of the mesh.
        faces: usize,
        /// Candidate triples (faces that can carry a pin, over all base faces).
        triples: f64,
        /// The limit.
        limit: f64,
        /// About how many faces a mesh of this shape may have to stay within the limit.
        suggested_faces: usize,
    },
}

/// The prototypes of an object on a gripper: every immobilizing configuration up to its
/// placement on the grid, with δ*. [`Prototypes::configurations`] counts the placements
/// without making them, so a build can decide whether it can afford them.
#[derive(Clone, Debug)]
pub struct Prototypes {
    /// Base frames, by face number.
    pub frames: Vec<BaseFrame>,
    /// Layers (position prototypes).
    pub layers: Vec<Layer>,
    /// Prototypes with extensions and δ*.
    pub prototypes: Vec<Prototype>,
    /// Counts and timings so far.
    pub stats: EnumStats,
}

/// Enumerate every immobilizing configuration of `poly` on `gripper`, without limits and
/// without progress reports.
pub fn enumerate(poly: &Polyhedron, gripper: &Gripper) -> Enumeration {
    prototypes(poly, gripper, &Quiet).place(gripper, &Quiet)
}

/// Refuses, within milliseconds, an object whose face triples alone pass `limits`.
pub fn check_limits(poly: &Polyhedron, limits: &Limits) -> Result<(), TooLarge> {
    let nf = poly.faces().len();
    let candidates = reach::candidate_triples(&reach::pin_faces(poly));
    if candidates <= limits.max_face_triples {
        return Ok(());
    }
    // Candidates grow like F (F/2)^3 / 6 for a round object: solve for F.
    let scale = candidates as f64 / (nf as f64).powi(4).max(1.0);
    let suggested = (limits.max_face_triples as f64 / scale.max(1e-12)).powf(0.25);
    Err(TooLarge::FaceTriples {
        faces: nf,
        triples: candidates as f64,
        limit: limits.max_face_triples as f64,
        suggested_faces: suggested.floor() as usize,
    })
}

/// The prototypes of `poly` on `gripper` and their δ*; `progress` sees the stages "face
/// triples", "prototypes" and "critical jaw δ*". Its work grows with the face triples
/// ([`check_limits`] says whether to start).
pub fn prototypes(poly: &Polyhedron, gripper: &Gripper, progress: &dyn Progress) -> Prototypes {
    let tau = poly.tolerance();
    let nf = poly.faces().len();
    let mut stats = EnumStats {
        base_faces: nf,
        ..EnumStats::default()
    };
    let pin_faces = reach::pin_faces(poly);

    let start = std::time::Instant::now();
    progress.start("face triples", nf as u64);
    let frames: Vec<BaseFrame> = (0..nf)
        .into_par_iter()
        .map(|f| {
            let frame = BaseFrame::new(poly, f);
            progress.advance(1);
            frame
        })
        .collect();
    let triples: Vec<(usize, FaceTriple)> = pin_faces
        .par_iter()
        .enumerate()
        .flat_map_iter(|(base, faces)| {
            let frame = &frames[base];
            let mut out = Vec::new();
            for (ia, &a) in faces.iter().enumerate() {
                for (ib, &b) in faces.iter().enumerate().skip(ia + 1) {
                    for &c in &faces[ib + 1..] {
                        if let Some(t) = FaceTriple::new(frame, [a, b, c]) {
                            out.push((base, t));
                        }
                    }
                }
            }
            out.into_iter()
        })
        .collect();
    progress.finish();
    stats.face_triples = triples.len();

    // Layers: pin cells that the three faces' centre regions can be apart.
    progress.start("prototypes", triples.len() as u64);
    let dropped = AtomicUsize::new(0);
    let found: Vec<(Layer, Vec<ExtensionTriple>)> = triples
        .par_iter()
        .flat_map_iter(|(base, triple)| {
            let frame = &frames[*base];
            let out = layers_of(poly, frame, triple, gripper, tau, &dropped);
            progress.advance(1);
            out.into_iter()
        })
        .collect();
    progress.finish();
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
    progress.start("critical jaw δ*", prototypes.len() as u64);
    prototypes.par_iter_mut().for_each(|p| {
        let layer = &layers[p.layer as usize];
        let frame = &frames[layer.base_face];
        let pins = layer_pins(layer, gripper);
        let k = p.k.map(f64::from);
        p.jaw_critical = critical_jaw(frame, layer, &pins, &k, gripper, p.jaw);
        progress.advance(1);
    });
    progress.finish();
    stats.ics_seconds = start.elapsed().as_secs_f64();
    stats.layers = layers.len();
    stats.prototypes = prototypes.len();
    Prototypes {
        frames,
        layers,
        prototypes,
        stats,
    }
}

/// The layers of one face triple on one base face, each with its canonical extension
/// triples; counts into `dropped` the configurations (after shifts) that only the bottom
/// plate rules out.
fn layers_of(
    poly: &Polyhedron,
    frame: &BaseFrame,
    triple: &FaceTriple,
    gripper: &Gripper,
    tau: f64,
    dropped: &AtomicUsize,
) -> Vec<(Layer, Vec<ExtensionTriple>)> {
    let spacing = reach::spacings(frame, poly, &triple.faces, gripper);
    let slack = 2.0 * tau;
    let second = reach::cells_within(spacing[0][1].max + slack, gripper);
    let third = reach::cells_within(spacing[0][2].max + slack, gripper);
    let mut out = Vec::new();
    for &o2 in &second {
        if !spacing[0][1].admits(o2, gripper.pitch, slack) {
            continue;
        }
        for &o3 in &third {
            let rel = [o3[0] - o2[0], o3[1] - o2[1]];
            if o2 == o3
                || !spacing[0][2].admits(o3, gripper.pitch, slack)
                || !spacing[1][2].admits(rel, gripper.pitch, slack)
                || !fits_grid(gripper, &[[0, 0], o2, o3])
            {
                continue;
            }
            let mut layer = Layer {
                base_face: frame.base_face,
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
            layer.theta = crate::pose::wrap_angle(theta);
            layer.amplitude = a;
            let (protos, below) = extensions(frame, &layer, &pins, gripper, tau);
            if below > 0 {
                let shifts = shift_count(&layer.offsets, gripper);
                dropped.fetch_add(below * shifts, Ordering::Relaxed);
            }
            if !protos.is_empty() {
                out.push((layer, protos));
            }
        }
    }
    out
}

impl Prototypes {
    /// How many configurations the prototypes' placements on the grid make, exactly.
    pub fn configurations(&self, gripper: &Gripper) -> u64 {
        self.prototypes
            .iter()
            .map(|p| shift_count(&self.layers[p.layer as usize].offsets, gripper) as u64)
            .sum()
    }

    /// The configuration of prototype `proto` placed with its first pin at cell
    /// `(sq, sr)` (which must be in its [`shift_range`]).
    pub fn record(&self, proto: usize, sq: i32, sr: i32, gripper: &Gripper) -> ConfigRecord {
        let p = &self.prototypes[proto];
        let layer = &self.layers[p.layer as usize];
        let frame = &self.frames[layer.base_face];
        let (dx, dy) = gripper.pin_xy(sq as i64, sr as i64);
        let t = p.t + Vector2::new(dx, dy);
        let (rot, trans) = frame.pose(t.x, t.y, layer.theta);
        let pins = std::array::from_fn(|i| {
            let [q, r] = layer.offsets[i];
            [(q + sq) as u32, (r + sr) as u32, p.k[i]]
        });
        ConfigRecord {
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
        }
    }

    /// Every placement of every prototype on the grid: the configurations, in a
    /// deterministic order (by base face, layer, prototype, shift); `progress` sees the
    /// stage "configurations (shifts)".
    pub fn place(self, gripper: &Gripper, progress: &dyn Progress) -> Enumeration {
        let start = std::time::Instant::now();
        let mut stats = self.stats.clone();
        progress.start("configurations (shifts)", self.prototypes.len() as u64);
        let capacity = usize::try_from(self.configurations(gripper)).unwrap_or(0);
        let mut configs = Vec::with_capacity(capacity);
        for (i, p) in self.prototypes.iter().enumerate() {
            let layer = &self.layers[p.layer as usize];
            let (q_lo, q_hi, r_lo, r_hi) = shift_range(&layer.offsets, gripper);
            for sq in q_lo..=q_hi {
                for sr in r_lo..=r_hi {
                    configs.push(self.record(i, sq, sr, gripper));
                }
            }
            progress.advance(1);
        }
        progress.finish();
        stats.shift_seconds = start.elapsed().as_secs_f64();
        stats.configurations = configs.len();
        Enumeration {
            frames: self.frames,
            layers: self.layers,
            prototypes: self.prototypes,
            configs,
            stats,
        }
    }
}

/// Whether three relative cells fit on the grid together.
fn fits_grid(gripper: &Gripper, cells: &[[i32; 2]; 3]) -> bool {
    let span = |axis: usize| {
        let lo = cells.iter().map(|c| c[axis]).min().unwrap_or(0);
        let hi = cells.iter().map(|c| c[axis]).max().unwrap_or(0);
        hi - lo
    };
    span(0) < gripper.grid[0] as i32 && span(1) < gripper.grid[1] as i32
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
    // Tips of one configuration differ by a bounded height: no wider search can succeed.
    let spread = reach::extension_spread(frame, gripper);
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
    for j2 in -spread..=spread {
        let (mut lo, mut hi) = (-spread as f64, spread as f64);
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
        let lo = (lo.ceil() as i64 - 1).max(-spread);
        let hi = (hi.floor() as i64 + 1).min(spread);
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
