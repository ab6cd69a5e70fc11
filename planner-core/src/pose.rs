//! Poses and the conventions every part of the project shares (`model.md`, "Pose").
//!
//! * A pose on one base face is `(x, y, θ)`: the gripper coordinates of the base face's
//!   centroid and the angle, counter-clockwise about z from the gripper's x axis, of the
//!   base face's first edge. [`Pose`] is the wire type of that triple.
//! * Angles are compared and printed wrapped to (−π, π] ([`wrap_angle`]).
//! * Two poses on one base face are compared in the metric
//!   `d² = Δx² + Δy² + (L · wrap(Δθ))²` ([`distance`]), with `L` ([`lever`]) half the
//!   object's size, the diagonal of its bounding box: turning by Δθ moves the object's far
//!   points by about `L Δθ`, so a millimetre and `1/L` radian weigh alike. Poses on
//!   different base faces are infinitely far apart.

use schemas::ipc::PlanStep;
use schemas::ConfigRecord;

pub use schemas::ipc::Pose;

/// An angle taken to (−π, π] (defined in `schemas`, so that the wire replies, the C
/// client and the command lines wrap every angle by the same rule, bit for bit).
pub use schemas::ipc::wrap_angle;

/// The diagonal of the bounding box of `points`: an object's size, the scale of every
/// tolerance. 1 for no points (or points that span nothing), so that what is scaled by it
/// stays defined.
pub fn size_of(points: impl IntoIterator<Item = [f64; 3]>) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let d = (0..3).map(|k| (hi[k] - lo[k]).powi(2)).sum::<f64>().sqrt();
    if d.is_finite() && d > 0.0 {
        d
    } else {
        1.0
    }
}

/// `L`, the length that turns an angle into a distance in the pose metric: half the
/// object's `size`.
pub fn lever(size: f64) -> f64 {
    0.5 * size
}

/// The pose metric `sqrt(Δx² + Δy² + (L wrap(Δθ))²)` with `L = lever`; infinite across
/// base faces.
pub fn distance(a: &Pose, b: &Pose, lever: f64) -> f64 {
    if a.base_face != b.base_face {
        return f64::INFINITY;
    }
    let da = lever * wrap_angle(a.theta - b.theta);
    ((a.x - b.x).powi(2) + (a.y - b.y).powi(2) + da * da).sqrt()
}

/// The pose of a configuration record.
pub fn of_record(c: &ConfigRecord) -> Pose {
    Pose {
        base_face: c.base_face,
        x: c.x,
        y: c.y,
        theta: c.theta,
    }
}

/// The pose of a plan step.
pub fn of_step(s: &PlanStep) -> Pose {
    Pose {
        base_face: s.base_face,
        x: s.x,
        y: s.y,
        theta: s.theta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn wrap_angle_lands_in_the_half_open_interval() {
        assert_eq!(wrap_angle(0.0), 0.0);
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_angle(2.0 * PI + 0.25) - 0.25).abs() < 1e-12);
        for k in -40..40 {
            let a = k as f64 * 0.37;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
        assert!(wrap_angle(f64::NAN).is_nan());
    }

    #[test]
    fn distance_weighs_turns_by_the_lever_and_wraps() {
        let a = Pose {
            base_face: 1,
            x: 0.0,
            y: 0.0,
            theta: PI - 0.1,
        };
        let b = Pose {
            theta: -PI + 0.1,
            x: 3.0,
            y: 4.0,
            ..a
        };
        // 0.2 rad apart across the wrap, at lever 10: a 2 mm turn beside a 5 mm shift.
        let d = distance(&a, &b, 10.0);
        assert!((d - (25.0f64 + 4.0).sqrt()).abs() < 1e-9, "{d}");
        assert_eq!(
            distance(&a, &Pose { base_face: 2, ..a }, 10.0),
            f64::INFINITY
        );
        assert_eq!(lever(54.0), 27.0);
    }

    #[test]
    fn size_is_the_bounding_box_diagonal() {
        assert_eq!(
            size_of([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [1.0, 1.0, 0.0]]),
            5.0
        );
        assert_eq!(size_of([]), 1.0);
        assert_eq!(size_of([[2.0, 2.0, 2.0]]), 1.0);
    }
}
