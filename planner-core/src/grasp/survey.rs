//! What enumerating an object's prototypes will find and cost, known within a second
//! before the enumeration starts.
//!
//! The work of [`super::prototypes`] is one layer search per face triple that passes force
//! closure, and what it keeps grows with the layers and prototypes those searches find.
//! Both are sums over the candidate face triples, so a uniform sample of candidates, run
//! through the same searches, estimates them (and the configurations the prototypes
//! will be placed as, the number every later stage grows with) with an error of a few
//! per cent, and its wall time, scaled, estimates the stage's.

use super::{layers_of, reach, shift_count, Layer, Prototype};
use crate::contact::{BaseFrame, FaceTriple};
use crate::mesh::Polyhedron;
use crate::Gripper;
use rayon::prelude::*;
use std::sync::atomic::AtomicUsize;
use std::time::Instant;

/// Candidate face triples a survey runs through the layer search: about half a second
/// on two cores for a round mesh; meshes with fewer candidates are surveyed exactly.
pub const SURVEY_SAMPLE: u64 = 20_000;

/// Bytes the prototype enumeration holds per face triple, layer and prototype while it
/// runs (its records, with the allocation of each layer's extension list), before any
/// configuration is placed.
pub const BYTES_PER_TRIPLE: u64 = std::mem::size_of::<(usize, FaceTriple)>() as u64;
/// See [`BYTES_PER_TRIPLE`].
pub const BYTES_PER_LAYER: u64 = 2 * std::mem::size_of::<Layer>() as u64 + 24;
/// See [`BYTES_PER_TRIPLE`].
pub const BYTES_PER_PROTOTYPE: u64 = 2 * std::mem::size_of::<Prototype>() as u64;

/// What the prototype enumeration of an object on a gripper is expected to find.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Survey {
    /// Candidate face triples (exact).
    pub candidates: u64,
    /// Candidates run through the layer search to make the estimate (all when
    /// `exact`).
    pub sampled: u64,
    /// Whether every candidate was run (the counts are then exact).
    pub exact: bool,
    /// Face triples that pass force closure.
    pub face_triples: u64,
    /// Layers (position prototypes).
    pub layers: u64,
    /// Prototypes (configurations before shifts).
    pub prototypes: u64,
    /// Configurations after shifts: what every later stage grows with.
    pub configurations: u64,
    /// Seconds the prototype search takes on this machine (scaled from the sample).
    pub seconds: f64,
}

impl Survey {
    /// Bytes the enumeration holds before its configurations are placed.
    pub fn enumeration_bytes(&self) -> u64 {
        self.face_triples
            .saturating_mul(BYTES_PER_TRIPLE)
            .saturating_add(self.layers.saturating_mul(BYTES_PER_LAYER))
            .saturating_add(self.prototypes.saturating_mul(BYTES_PER_PROTOTYPE))
    }
}

/// Survey the prototype enumeration of `poly` on `gripper`: exactly when it has at most
/// [`SURVEY_SAMPLE`] candidate face triples, else from a deterministic uniform sample of
/// that many.
pub fn survey(poly: &Polyhedron, gripper: &Gripper) -> Survey {
    survey_sampling(poly, gripper, SURVEY_SAMPLE)
}

/// [`survey`] with `size` candidates in the sample.
fn survey_sampling(poly: &Polyhedron, gripper: &Gripper, size: u64) -> Survey {
    let pin_faces = reach::pin_faces(poly);
    let candidates = reach::candidate_triples(&pin_faces);
    let start = Instant::now();
    let exact = candidates <= size as u128;
    let picks: Vec<(usize, [usize; 3])> = if exact {
        pin_faces
            .iter()
            .enumerate()
            .flat_map(|(base, faces)| {
                let n = faces.len();
                (0..n).flat_map(move |a| {
                    (a + 1..n).flat_map(move |b| {
                        (b + 1..n).map(move |c| (base, [faces[a], faces[b], faces[c]]))
                    })
                })
            })
            .collect()
    } else {
        sample(&pin_faces, candidates, size)
    };
    let tau = poly.tolerance();
    let mut bases: Vec<usize> = picks.iter().map(|p| p.0).collect();
    bases.sort_unstable();
    bases.dedup();
    let frames: Vec<(usize, BaseFrame)> = bases
        .par_iter()
        .map(|&f| (f, BaseFrame::new(poly, f)))
        .collect();
    let frame_of = |base: usize| {
        frames
            .binary_search_by_key(&base, |f| f.0)
            .map(|i| &frames[i].1)
            .ok()
    };
    let dropped = AtomicUsize::new(0);
    let counts = picks
        .par_iter()
        .map(|&(base, faces)| {
            let Some(frame) = frame_of(base) else {
                return [0u64; 4];
            };
            let Some(triple) = FaceTriple::new(frame, faces) else {
                return [0u64; 4];
            };
            let found = layers_of(poly, frame, &triple, gripper, tau, &dropped);
            let layers = found.len() as u64;
            let mut protos = 0u64;
            let mut configs = 0u64;
            for (layer, ext) in &found {
                protos += ext.len() as u64;
                configs += ext.len() as u64 * shift_count(&layer.offsets, gripper) as u64;
            }
            [1, layers, protos, configs]
        })
        .reduce(
            || [0u64; 4],
            |a, b| std::array::from_fn(|i| a[i].saturating_add(b[i])),
        );
    let sampled = picks.len() as u64;
    let scale = |n: u64| {
        if exact || sampled == 0 {
            n
        } else {
            (n as f64 * candidates as f64 / sampled as f64).round() as u64
        }
    };
    let seconds = start.elapsed().as_secs_f64()
        * if exact || sampled == 0 {
            1.0
        } else {
            candidates as f64 / sampled as f64
        };
    Survey {
        candidates: candidates.min(u64::MAX as u128) as u64,
        sampled,
        exact,
        face_triples: scale(counts[0]),
        layers: scale(counts[1]),
        prototypes: scale(counts[2]),
        configurations: scale(counts[3]),
        seconds,
    }
}

/// `n` candidate triples drawn uniformly (with replacement) from the `total` unordered
/// triples of pin faces over all base faces.
fn sample(pin_faces: &[Vec<usize>], total: u128, n: u64) -> Vec<(usize, [usize; 3])> {
    let weights: Vec<u128> = pin_faces
        .iter()
        .map(|u| reach::triples_of(u.len()))
        .collect();
    let mut rng = crate::budget::SplitMix::new(0x5eed_f00d_cafe_d00d);
    let mut out = Vec::with_capacity(n as usize);
    while (out.len() as u64) < n {
        // A base face in proportion to its triples, then three distinct pin faces of it:
        // every unordered triple of the whole set is equally likely.
        let mut pick = (rng.next() as u128 * (1u128 << 64) + rng.next() as u128) % total;
        let mut base = 0;
        for (b, &w) in weights.iter().enumerate() {
            if pick < w {
                base = b;
                break;
            }
            pick -= w;
        }
        let faces = &pin_faces[base];
        let k = faces.len() as u64;
        let (a, b, c) = (rng.below(k), rng.below(k), rng.below(k));
        if a == b || b == c || a == c {
            continue;
        }
        let mut t = [a as usize, b as usize, c as usize];
        t.sort_unstable();
        out.push((base, t.map(|i| faces[i])));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::prototypes;
    use crate::progress::Quiet;

    /// The exact survey counts what the enumeration finds.
    #[test]
    fn an_exact_survey_counts_what_the_enumeration_finds() {
        let poly = Polyhedron::bundled();
        let gripper = Gripper::bundled();
        let s = survey(&poly, &gripper);
        assert!(s.exact);
        let p = prototypes(&poly, &gripper, &Quiet);
        assert_eq!(s.face_triples, p.stats.face_triples as u64);
        assert_eq!(s.layers, p.stats.layers as u64);
        assert_eq!(s.prototypes, p.stats.prototypes as u64);
        assert_eq!(s.configurations, p.configurations(&gripper));
    }

    /// A sampled survey lands within ten per cent of the enumeration's exact counts.
    #[test]
    fn a_sampled_survey_estimates_the_counts_within_a_few_per_cent() {
        let text = crate::mesh::sample::uv_sphere_obj(6, 4, 20.0);
        let poly = Polyhedron::from_obj_str(&text, "sphere").unwrap();
        let gripper = Gripper::bundled();
        // The 24-face sphere has 3,960 candidates: 3,000 drawn.
        let s = survey_sampling(&poly, &gripper, 3000);
        assert!(!s.exact, "{} candidates", s.candidates);
        let p = prototypes(&poly, &gripper, &Quiet);
        let close = |est: u64, exact: u64| {
            let r = est as f64 / exact as f64;
            assert!((0.9..1.1).contains(&r), "estimate {est} for {exact}");
        };
        close(s.face_triples, p.stats.face_triples as u64);
        close(s.layers, p.stats.layers as u64);
        close(s.prototypes, p.stats.prototypes as u64);
        close(s.configurations, p.configurations(&gripper));
    }
}
