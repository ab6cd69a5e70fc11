//! The small pieces of geometry several phases share.

use nalgebra::{Point3, Vector3};

/// Signed distance of `v` from the line through `p` and `q`: positive when `p → v → q`
/// turns counter-clockwise about `normal` (a convex corner of a loop that is
/// counter-clockwise about `normal`).
pub(super) fn turn(
    p: &Point3<f64>,
    v: &Point3<f64>,
    q: &Point3<f64>,
    normal: &Vector3<f64>,
) -> f64 {
    let chord = q - p;
    let length = chord.norm();
    if length == 0.0 {
        return 0.0;
    }
    let cross = (v - p).cross(&chord);
    let distance = cross.norm() / length;
    if cross.dot(normal) >= 0.0 {
        distance
    } else {
        -distance
    }
}

/// Newell's normal of a polygon (twice its vector area), taken about the first point so
/// that large coordinates do not swamp the sum.
pub(super) fn newell_normal<'a>(points: impl Iterator<Item = &'a Point3<f64>>) -> Vector3<f64> {
    let points: Vec<&Point3<f64>> = points.collect();
    let Some(origin) = points.first() else {
        return Vector3::zeros();
    };
    let mut normal = Vector3::zeros();
    for i in 0..points.len() {
        let a = points[i] - *origin;
        let b = points[(i + 1) % points.len()] - *origin;
        normal.x += (a.y - b.y) * (a.z + b.z);
        normal.y += (a.z - b.z) * (a.x + b.x);
        normal.z += (a.x - b.x) * (a.y + b.y);
    }
    normal
}

/// The lowest and highest corners of the axis-aligned box around `points`.
pub(super) fn bounding_box(points: &[Point3<f64>]) -> (Point3<f64>, Point3<f64>) {
    let mut lo = Point3::from(Vector3::repeat(f64::INFINITY));
    let mut hi = Point3::from(Vector3::repeat(f64::NEG_INFINITY));
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}
