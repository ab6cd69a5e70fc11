//! Maximum inescapable regions: the range of orientations and the critical jaw separation
//! δ* (§2.3–§2.5).
//!
//! At jaw δ and orientation θ the free placements form the triangle T(δ, θ) bounded by the
//! three contact lines; T is non-empty exactly on the range of orientations, the arc around
//! θ0 where `δ >= B - A cos(θ - θ0)`. At the vertex where lines i and j meet, pins i and j
//! both touch their planes; the enclosure condition asks that both touch *inside* their
//! polygons. For one ordered pair (i, j) and one edge of face i, the signed margin of pin
//! i's foot from that edge, with the object at that vertex, has the form
//!
//! ```text
//! φ(δ, θ) = K0 + Kδ δ + Kc cos θ + Ks sin θ
//! ```
//!
//! (the paper's critical sinusoid, eq. 5, one per edge rather than per piecewise-linear
//! segment end). δ* is the smallest δ >= δ0 at which some φ < 0 for a θ of the closed
//! range. That minimum of δ over {on or above the contact sinusoid} ∩ {φ <= 0} is reached
//! either where the critical sinusoid crosses the contact sinusoid, or — when the failing
//! side lies above the critical sinusoid (Kδ < 0) — at the critical sinusoid's own minimum,
//! if that lies inside the range. Both are closed forms; δ* is their least value over the
//! six pairs and all edges.

use crate::contact::{perp, BaseFrame};
use crate::grasp::Layer;
use crate::Gripper;
use nalgebra::{Matrix2, Vector2};
use std::f64::consts::PI;

/// The jaw separation of the contact sinusoid at θ: the lowest δ at which T(δ, θ) is
/// non-empty.
pub fn contact_jaw(layer: &Layer, jaw0: f64, theta: f64) -> f64 {
    jaw0 + layer.amplitude * (1.0 - (theta - layer.theta).cos())
}

/// Half-width of the range of orientations at δ: θ is in the range exactly when
/// `|wrap(θ - θ0)| <= half_width`. `None` below δ0, π above δ_max = δ0 + 2A.
pub fn range_half_width(layer: &Layer, jaw0: f64, delta: f64) -> Option<f64> {
    if delta < jaw0 {
        return None;
    }
    let c = 1.0 - (delta - jaw0) / layer.amplitude;
    Some(if c <= -1.0 { PI } else { c.min(1.0).acos() })
}

/// One critical sinusoid: the margin of pin `i`'s foot from one edge of its face, with the
/// object at the vertex where lines `i` and `j` meet.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Critical {
    /// The pin whose foot is measured.
    pub i: usize,
    /// The other pin defining the vertex.
    pub j: usize,
    /// Constant term.
    pub k0: f64,
    /// Coefficient of δ.
    pub kd: f64,
    /// Coefficient of cos θ.
    pub kc: f64,
    /// Coefficient of sin θ.
    pub ks: f64,
}

impl Critical {
    /// φ(δ, θ).
    pub fn eval(&self, delta: f64, theta: f64) -> f64 {
        self.k0 + self.kd * delta + self.kc * theta.cos() + self.ks * theta.sin()
    }
}

/// All critical sinusoids of a configuration (6 ordered pin pairs × the edges of the first
/// pin's face).
pub fn critical_sinusoids(
    frame: &BaseFrame,
    layer: &Layer,
    pins: &[Vector2<f64>; 3],
    k: &[f64; 3],
    gripper: &Gripper,
) -> Vec<Critical> {
    let faces = layer.triple.faces.map(|f| &frame.faces[f]);
    let mut out = Vec::new();
    for i in 0..3 {
        for j in 0..3 {
            if i == j {
                continue;
            }
            let (fi, fj) = (faces[i], faces[j]);
            // Pin i's base-frame position P' solves ĥ_i·P' = e_i - d_i δ and
            // ĥ_j·P' = e_j - d_j δ - Rz(θ)ĥ_j·D, D the gripper vector from pin i to pin j.
            let Some(g) =
                Matrix2::new(fi.horiz.x, fi.horiz.y, fj.horiz.x, fj.horiz.y).try_inverse()
            else {
                continue;
            };
            let dvec = pins[j] - pins[i];
            let a = fj.horiz.dot(&dvec);
            let b = perp(&fj.horiz).dot(&dvec);
            let p0 = g * Vector2::new(fi.e(k[i], gripper), fj.e(k[j], gripper));
            let pd = g * Vector2::new(-fi.d(), -fj.d());
            let pc = g * Vector2::new(0.0, -a);
            let ps = g * Vector2::new(0.0, -b);
            let zk = -k[i] * gripper.height_step;
            for e in &fi.edges {
                let nh = e.normal.xy();
                let nz = e.normal.z;
                out.push(Critical {
                    i,
                    j,
                    k0: nh.dot(&p0) + nz * zk
                        - gripper.pin_radius * e.normal.dot(&fi.normal)
                        - e.offset,
                    kd: nh.dot(&pd) + nz,
                    kc: nh.dot(&pc),
                    ks: nh.dot(&ps),
                });
            }
        }
    }
    out
}

/// δ* for a configuration of `layer` with extensions `k` and immobilized jaw `jaw0`
/// (closed form; see the module documentation).
pub fn critical_jaw(
    frame: &BaseFrame,
    layer: &Layer,
    pins: &[Vector2<f64>; 3],
    k: &[f64; 3],
    gripper: &Gripper,
    jaw0: f64,
) -> f64 {
    let a = layer.amplitude;
    let b = jaw0 + a;
    let (s0, c0) = layer.theta.sin_cos();
    let mut best = f64::INFINITY;
    for cr in critical_sinusoids(frame, layer, pins, k, gripper) {
        // Crossings with the contact sinusoid δ = B - A cos(θ - θ0):
        // p cos θ + q sin θ + r = 0.
        let p = cr.kc - cr.kd * a * c0;
        let q = cr.ks - cr.kd * a * s0;
        let r = cr.k0 + cr.kd * b;
        let amp = p.hypot(q);
        if amp > 0.0 && r.abs() <= amp {
            let base = q.atan2(p);
            let off = (-r / amp).clamp(-1.0, 1.0).acos();
            for theta in [base + off, base - off] {
                best = best.min(contact_jaw(layer, jaw0, theta));
            }
        }
        // The critical sinusoid's own minimum, when failure lies above it.
        if cr.kd < 0.0 {
            let amp = cr.kc.hypot(cr.ks);
            let delta = (cr.k0 - amp) / -cr.kd;
            let theta = cr.ks.atan2(cr.kc) + PI;
            if delta >= contact_jaw(layer, jaw0, theta) {
                best = best.min(delta);
            }
        }
    }
    best.max(jaw0)
}
