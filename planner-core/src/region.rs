//! The maximum ICS region as slices T(δ', θ): polygons for pictures and checks (§2.3–§2.5).
//!
//! At jaw δ and orientation θ, pin i is clear of its face's grown plane exactly when the
//! base centroid t lies on the free side of the pin's contact line, `t · u_i <= s_i(δ, θ)`
//! with `u_i = Rz(θ) ĥ_i` ([`PinLine`]). The three half-planes bound the triangle T(δ, θ)
//! of free placements; vertex i is where the lines of the other two pins meet, so the edge
//! opposite vertex i lies on pin i's line. T is not empty on the range of orientations
//! ([`range_half_width`]), and at the usable jaw δ' = min(δ*, jaw_max) its slices over that
//! range make up the maximum ICS region: from any of its placements, closing the jaws
//! brings the object to the immobilized pose.
//!
//! Everything starts from a stored [`ConfigRecord`], so that tools holding only a graph
//! file (the pictures, outside checks) get the enumeration's geometry without its tables.

use crate::contact::{line_intersection, pin_lines, BaseFrame, FaceTriple, PinLine};
use crate::dominance::record_pins;
use crate::grasp::Layer;
use crate::ics::range_half_width;
use crate::mesh::Polyhedron;
use crate::Gripper;
use nalgebra::Vector2;
use schemas::ConfigRecord;

/// Why a record's region cannot be computed.
#[derive(thiserror::Error, Debug, Clone, PartialEq, Eq)]
pub enum RegionError {
    /// The record names a face the object does not have (a corrupt or foreign record).
    #[error("face {face} but the object has {faces} faces")]
    NoSuchFace {
        /// The face number in the record.
        face: u32,
        /// How many faces the object has.
        faces: usize,
    },
    /// The record's three faces fail force closure on its base face.
    #[error("its three faces cannot hold the object on its base face")]
    NotAGrasp,
}

/// A record's contact geometry: what its triangles T(δ, θ) are built from.
#[derive(Clone, Debug)]
pub struct ContactLines {
    /// The pins' contact lines, in the record's pin order.
    pub lines: [PinLine; 3],
    /// The record's layer: base face, face triple, relative cells, the record's θ0 and the
    /// contact sinusoid's amplitude A.
    pub layer: Layer,
}

/// The contact lines and layer of record `c` of `poly` on `gripper`.
///
/// Only the face numbers are checked (they index the object); a record whose numbers are
/// not finite gives non-finite lines rather than an error.
pub fn contact_lines(
    poly: &Polyhedron,
    gripper: &Gripper,
    c: &ConfigRecord,
) -> Result<ContactLines, RegionError> {
    let nf = poly.faces().len();
    if let Some(&face) = std::iter::once(&c.base_face)
        .chain(c.faces.iter())
        .find(|&&f| f as usize >= nf)
    {
        return Err(RegionError::NoSuchFace { face, faces: nf });
    }
    let base = c.base_face as usize;
    let frame = BaseFrame::new(poly, base);
    let faces = c.faces.map(|f| f as usize);
    let pins = record_pins(c, gripper);
    let k = c.pins.map(|p| f64::from(p[2]));
    let lines = pin_lines(&frame, &faces, &pins, &k, gripper);
    let triple = FaceTriple::new(&frame, faces).ok_or(RegionError::NotAGrasp)?;
    let (amplitude, _) = triple.sinusoid(&frame, &pins);
    let first = c.pins[0];
    let offsets = c
        .pins
        .map(|p| [p[0] as i32 - first[0] as i32, p[1] as i32 - first[1] as i32]);
    let layer = Layer {
        base_face: base,
        triple,
        offsets,
        theta: c.theta,
        amplitude,
    };
    Ok(ContactLines { lines, layer })
}

/// The vertices of T(δ, θ), vertex i where the lines of the other two pins meet; `None`
/// when two lines are parallel.
pub fn triangle(lines: &[PinLine; 3], theta: f64, delta: f64) -> Option<[Vector2<f64>; 3]> {
    let v0 = line_intersection(&lines[1], &lines[2], theta, delta)?;
    let v1 = line_intersection(&lines[2], &lines[0], theta, delta)?;
    let v2 = line_intersection(&lines[0], &lines[1], theta, delta)?;
    Some([v0, v1, v2])
}

/// The maximum ICS region of a configuration at its usable jaw δ', sampled as slices: the
/// free placements T(δ', θ) at orientations across the range.
#[derive(Clone, Debug)]
pub struct IcsRegion {
    /// The immobilized pose (x0, y0, θ0).
    pub immobilized: (f64, f64, f64),
    /// δ0.
    pub jaw: f64,
    /// δ' = min(δ*, jaw_max), the jaw the slices are taken at.
    pub jaw_usable: f64,
    /// δ*.
    pub jaw_critical: f64,
    /// The contact sinusoid's amplitude A: δ(θ) = δ0 + A (1 - cos(θ - θ0)).
    pub amplitude: f64,
    /// Half-width of the range of orientations at δ' (π: every orientation).
    pub half_width: f64,
    /// Each slice: θ and the triangle's vertices (x, y), vertex i opposite pin i's line.
    pub slices: Vec<(f64, [Vector2<f64>; 3])>,
}

/// Samples the maximum ICS region of record `c` with `slices` slices (at least 2), evenly
/// spread over the closed range of orientations at δ', its ends (where T is a single point)
/// included. A slice whose lines are parallel is left out.
pub fn ics_region(
    poly: &Polyhedron,
    gripper: &Gripper,
    c: &ConfigRecord,
    slices: usize,
) -> Result<IcsRegion, RegionError> {
    let ContactLines { lines, layer } = contact_lines(poly, gripper, c)?;
    let jaw_usable = c.jaw_usable(gripper.jaw_max);
    let half_width = range_half_width(&layer, c.jaw, jaw_usable).unwrap_or(0.0);
    let n = slices.max(2);
    let mut out = Vec::with_capacity(n);
    for j in 0..n {
        let theta = c.theta - half_width + 2.0 * half_width * j as f64 / (n - 1) as f64;
        if let Some(t) = triangle(&lines, theta, jaw_usable) {
            out.push((theta, t));
        }
    }
    Ok(IcsRegion {
        immobilized: (c.x, c.y, c.theta),
        jaw: c.jaw,
        jaw_usable,
        jaw_critical: c.jaw_critical,
        amplitude: layer.amplitude,
        half_width,
        slices: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{pin_in_base, rot2};
    use crate::grasp::{enumerate, Enumeration};
    use std::f64::consts::PI;

    /// The bundled object and gripper and a spread of their configurations.
    fn bundled() -> (Polyhedron, Gripper, Enumeration) {
        let (poly, gripper) = (Polyhedron::bundled(), Gripper::bundled());
        let en = enumerate(&poly, &gripper);
        (poly, gripper, en)
    }

    fn sample(en: &Enumeration) -> impl Iterator<Item = &ConfigRecord> {
        en.configs.iter().step_by(997).take(12)
    }

    /// T(δ, θ) is non-empty exactly when the third line's inequality holds where the other
    /// two meet (§2.3): the range found by bisection on that test must agree with the
    /// closed form the slices are spread over.
    #[test]
    fn range_agrees_with_bisection() {
        let (poly, gripper, en) = bundled();
        let mut checked = 0;
        for c in sample(&en) {
            let region = ics_region(&poly, &gripper, c, 5).expect("region");
            let lines = contact_lines(&poly, &gripper, c).expect("lines").lines;
            let d = region.jaw_usable;
            let nonempty = |theta: f64| {
                let (s, co) = theta.sin_cos();
                let Some(p) = line_intersection(&lines[0], &lines[1], theta, d) else {
                    return false;
                };
                let u = rot2(&lines[2].horiz, co, s);
                p.dot(&u) <= lines[2].rhs(&u, d) + 1e-9
            };
            assert!(nonempty(c.theta));
            if region.half_width < PI - 1e-6 {
                let (mut lo, mut hi) = (0.0, PI);
                for _ in 0..60 {
                    let mid = 0.5 * (lo + hi);
                    if nonempty(c.theta + mid) {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                assert!(
                    (lo - region.half_width).abs() < 1e-6,
                    "bisection {lo} vs closed form {}",
                    region.half_width
                );
            }
            checked += 1;
        }
        assert!(checked > 0);
    }

    /// At δ0 and θ0 the three lines meet at the immobilized point, which stays free at
    /// δ' >= δ0.
    #[test]
    fn the_lines_meet_at_the_immobilized_point() {
        let (poly, gripper, en) = bundled();
        for c in sample(&en) {
            let lines = contact_lines(&poly, &gripper, c).expect("lines").lines;
            let t = triangle(&lines, c.theta, c.jaw).expect("triangle");
            for v in t {
                assert!(
                    (v.x - c.x).abs() < 1e-6 && (v.y - c.y).abs() < 1e-6,
                    "{v:?} vs ({}, {})",
                    c.x,
                    c.y
                );
            }
            let d = c.jaw_usable(gripper.jaw_max);
            let (s, co) = c.theta.sin_cos();
            for l in &lines {
                let u = rot2(&l.horiz, co, s);
                assert!(Vector2::new(c.x, c.y).dot(&u) <= l.rhs(&u, d) + 1e-9);
            }
        }
    }

    /// Each slice is T(δ', θ) by the definition, checked on the pins themselves rather than
    /// on their lines: with the base centroid inside the triangle, every pin's tip centre
    /// is at least ρ outside its face's plane; pushed just across the edge on pin i's line,
    /// pin i's tip cuts into its face.
    #[test]
    fn slices_are_the_free_placements() {
        let (poly, gripper, en) = bundled();
        let inside = [
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0],
            [0.6, 0.2, 0.2],
            [0.2, 0.6, 0.2],
            [0.2, 0.2, 0.6],
            [0.5, 0.5, 0.0],
        ];
        let step = 1e-6;
        let mut slices = 0;
        for c in sample(&en) {
            let region = ics_region(&poly, &gripper, c, 7).expect("region");
            let frame = BaseFrame::new(&poly, c.base_face as usize);
            let pins = record_pins(c, &gripper);
            let clearance = |i: usize, t: &Vector2<f64>, theta: f64| {
                let face = &frame.faces[c.faces[i] as usize];
                let z = region.jaw_usable - f64::from(c.pins[i][2]) * gripper.height_step;
                let tip = pin_in_base(&pins[i], z, t, theta);
                face.normal.dot(&tip) - face.offset - gripper.pin_radius
            };
            for (theta, tri) in &region.slices {
                for w in inside {
                    let t = tri[0] * w[0] + tri[1] * w[1] + tri[2] * w[2];
                    for i in 0..3 {
                        let g = clearance(i, &t, *theta);
                        assert!(g >= -1e-9, "pin {i} at {g} inside the slice at θ {theta}");
                    }
                }
                let (s, co) = theta.sin_cos();
                for i in 0..3 {
                    let on_line = (tri[(i + 1) % 3] + tri[(i + 2) % 3]) / 2.0;
                    let out = rot2(&frame.faces[c.faces[i] as usize].horiz, co, s);
                    let g = clearance(i, &(on_line + out * step), *theta);
                    assert!(
                        g < 0.0,
                        "pin {i} clear at {g} outside the slice at θ {theta}"
                    );
                }
                slices += 1;
            }
        }
        assert!(slices > 0);
    }

    #[test]
    fn a_record_naming_a_missing_face_is_refused() {
        let (poly, gripper, en) = bundled();
        let mut c = en.configs[0];
        c.faces[2] = 9;
        assert_eq!(
            contact_lines(&poly, &gripper, &c).err(),
            Some(RegionError::NoSuchFace { face: 9, faces: 4 })
        );
        let mut c = en.configs[0];
        c.faces[0] = c.base_face;
        assert_eq!(
            ics_region(&poly, &gripper, &c, 4).err(),
            Some(RegionError::NotAGrasp)
        );
    }
}
