//! What the pins can reach, decided before any layer is tried: which faces can carry a
//! pin, how far apart two pins on two given faces can stand, and how far apart their
//! extensions can be. Each bound only removes candidates that no immobilizing
//! configuration can use, so the enumeration stays exact while its work grows with what
//! it finds, not with every cell pair of the grid.

use crate::contact::{BaseFrame, NORMAL_EPS};
use crate::mesh::Polyhedron;
use crate::Gripper;
use nalgebra::Vector2;

/// Whether face `f` can carry a pin when the object rests on `base`: it looks up and is
/// not horizontal (`FaceTriple::new` refuses the others). Decided from the mesh normals
/// alone, without a base frame.
pub fn can_carry_pin(poly: &Polyhedron, base: usize, f: usize) -> bool {
    if f == base {
        return false;
    }
    let n = poly.faces()[base].normal;
    let m = poly.faces()[f].normal;
    // In the base frame the outward normal is `R m` with `R n = -e_z`: its vertical part
    // is `-n · m`, its horizontal part the rest of the unit vector.
    let mz = -n.dot(&m);
    let mh = (1.0 - mz * mz).max(0.0).sqrt();
    mz > NORMAL_EPS && mh > NORMAL_EPS
}

/// The faces that can carry a pin on each base face.
pub fn pin_faces(poly: &Polyhedron) -> Vec<Vec<usize>> {
    let nf = poly.faces().len();
    (0..nf)
        .map(|base| (0..nf).filter(|&f| can_carry_pin(poly, base, f)).collect())
        .collect()
}

/// Unordered triples of pin faces over all base faces: the candidates the enumeration
/// tests for force closure.
pub fn candidate_triples(pin_faces: &[Vec<usize>]) -> u128 {
    pin_faces.iter().map(|u| triples_of(u.len())).sum()
}

/// Unordered triples of `n` faces.
pub fn triples_of(n: usize) -> u128 {
    let n = n as u128;
    if n < 3 {
        0
    } else {
        n * (n - 1) * (n - 2) / 6
    }
}

/// Where a pin's tip centre can stand, seen from above, when it touches face `f`: the
/// face's polygon projected on the plate and moved by `ρ` along the normal's horizontal
/// part (the centre is `foot + ρ m` for a foot on the face).
fn centre_region(frame: &BaseFrame, poly: &Polyhedron, f: usize, rho: f64) -> Vec<Vector2<f64>> {
    let face = &frame.faces[f];
    let shift = rho * face.normal.xy();
    poly.face_points(f)
        .map(|p| (frame.rotation * (p - frame.origin)).xy() + shift)
        .collect()
}

/// The least and largest horizontal distance between the tip centres of two pins that
/// touch faces `a` and `b`, for any orientation: the distance between the two centre
/// regions is the same however the object is turned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spacing {
    /// Least distance (0 when the regions overlap).
    pub min: f64,
    /// Largest distance.
    pub max: f64,
}

impl Spacing {
    /// Whether two pins `offset` cells apart (`pitch` apart per cell) can touch the two
    /// faces, with `slack` for rounding.
    pub fn admits(&self, offset: [i32; 2], pitch: f64, slack: f64) -> bool {
        let d = (offset[0] as f64).hypot(offset[1] as f64) * pitch;
        d >= self.min - slack && d <= self.max + slack
    }
}

/// The spacing of every pair of pin faces of one base face, indexed `[i][j]` by position
/// in `faces`.
pub fn spacings(
    frame: &BaseFrame,
    poly: &Polyhedron,
    faces: &[usize],
    gripper: &Gripper,
) -> Vec<Vec<Spacing>> {
    let regions: Vec<Vec<Vector2<f64>>> = faces
        .iter()
        .map(|&f| centre_region(frame, poly, f, gripper.pin_radius))
        .collect();
    regions
        .iter()
        .map(|a| regions.iter().map(|b| spacing(a, b)).collect())
        .collect()
}

fn spacing(a: &[Vector2<f64>], b: &[Vector2<f64>]) -> Spacing {
    let mut max: f64 = 0.0;
    for p in a {
        for q in b {
            max = max.max((p - q).norm());
        }
    }
    let min = if convex_polygons_meet(a, b) {
        0.0
    } else {
        let mut min = f64::INFINITY;
        for p in a {
            min = min.min(distance_to_polygon_boundary(p, b));
        }
        for q in b {
            min = min.min(distance_to_polygon_boundary(q, a));
        }
        min
    };
    Spacing { min, max }
}

fn distance_to_segment(p: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).norm()
}

fn distance_to_polygon_boundary(p: &Vector2<f64>, poly: &[Vector2<f64>]) -> f64 {
    (0..poly.len())
        .map(|i| distance_to_segment(p, &poly[i], &poly[(i + 1) % poly.len()]))
        .fold(f64::INFINITY, f64::min)
}

/// Whether two convex polygons (in either orientation) share a point: no edge direction
/// of either separates them.
fn convex_polygons_meet(a: &[Vector2<f64>], b: &[Vector2<f64>]) -> bool {
    let separated_by = |poly: &[Vector2<f64>]| {
        (0..poly.len()).any(|i| {
            let e = poly[(i + 1) % poly.len()] - poly[i];
            let n = Vector2::new(-e.y, e.x);
            let project = |pts: &[Vector2<f64>]| {
                pts.iter()
                    .map(|p| n.dot(p))
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    })
            };
            let (alo, ahi) = project(a);
            let (blo, bhi) = project(b);
            ahi < blo || bhi < alo
        })
    };
    !(separated_by(a) || separated_by(b))
}

/// Largest difference of two pins' extensions in one configuration, in steps: every tip
/// centre sits within `ρ` of a point of the object, so between `-ρ` and `height + ρ`, and
/// two tips differ by at most `height + 2ρ`, i.e. `(height + 2ρ) / height_step` steps
/// (never more than `max_extension`).
pub fn extension_spread(frame: &BaseFrame, gripper: &Gripper) -> i64 {
    let steps = ((frame.height + 2.0 * gripper.pin_radius) / gripper.height_step).ceil() + 1.0;
    let max = gripper.max_extension as f64;
    if steps.is_finite() {
        steps.clamp(0.0, max) as i64
    } else {
        max as i64
    }
}

/// Relative cells `o` (not the origin) within `max` of the origin (`pitch` per cell) that
/// two pins of the grid can be apart.
pub fn cells_within(max: f64, gripper: &Gripper) -> Vec<[i32; 2]> {
    let pitch = gripper.pitch;
    let r = (max / pitch).floor().clamp(0.0, i32::MAX as f64 / 2.0) as i32;
    let rq = r.min(gripper.grid[0] as i32 - 1);
    let rs = r.min(gripper.grid[1] as i32 - 1);
    let mut out = Vec::new();
    for q in -rq..=rq {
        for s in -rs..=rs {
            if (q, s) != (0, 0) && (q as f64).hypot(s as f64) * pitch <= max {
                out.push([q, s]);
            }
        }
    }
    out
}
