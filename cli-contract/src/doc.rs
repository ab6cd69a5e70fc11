//! The shapes the JSON documents share.

use planner_core::pose::wrap_angle;
use schemas::ipc::{PlanStep, Pose};
use schemas::ConfigRecord;
use serde::Serialize;

/// A configuration, the same in every document that shows one (lengths in the mesh's
/// units, millimetres for the shipped files; angles in radians in (−π, π]).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Configuration {
    /// Configuration id.
    pub id: u32,
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// The faces the three pins touch, increasing.
    pub faces: [u32; 3],
    /// `[q, r, k]` of each pin, in the order of `faces`: grid cell and extension (steps).
    pub pins: [[u32; 3]; 3],
    /// δ0, the jaw separation that holds the object.
    pub jaw: f64,
    /// δ*, the critical jaw separation (not capped at `jaw_max`).
    pub jaw_critical: f64,
    /// δ' = min(δ*, jaw_max), the widest usable opening.
    pub jaw_usable: f64,
    /// Gripper x of the base face's centroid.
    pub x: f64,
    /// Gripper y of the base face's centroid.
    pub y: f64,
    /// Angle of the base face's first edge from the gripper's x axis, in (−π, π].
    pub theta: f64,
}

impl Configuration {
    /// Configuration `id` as stored in a graph whose jaw range ends at `jaw_max`.
    pub fn of_record(id: u32, c: &ConfigRecord, jaw_max: f64) -> Configuration {
        Configuration {
            id,
            base_face: c.base_face,
            faces: c.faces,
            pins: c.pins,
            jaw: c.jaw,
            jaw_critical: c.jaw_critical,
            jaw_usable: c.jaw_usable(jaw_max),
            x: c.x,
            y: c.y,
            theta: wrap_angle(c.theta),
        }
    }

    /// A configuration as the planner service sends it.
    pub fn of_step(s: &PlanStep) -> Configuration {
        Configuration {
            id: s.id,
            base_face: s.base_face,
            faces: s.faces,
            pins: s.pins,
            jaw: s.jaw,
            jaw_critical: s.jaw_critical,
            jaw_usable: s.jaw_usable,
            x: s.x,
            y: s.y,
            theta: wrap_angle(s.theta),
        }
    }
}

/// A pose: `{"base_face", "x", "y", "theta"}`, θ wrapped.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PoseDoc {
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// Gripper x of the base face's centroid.
    pub x: f64,
    /// Gripper y of the base face's centroid.
    pub y: f64,
    /// Angle of the base face's first edge, in (−π, π].
    pub theta: f64,
}

impl From<&Pose> for PoseDoc {
    fn from(p: &Pose) -> PoseDoc {
        PoseDoc {
            base_face: p.base_face,
            x: p.x,
            y: p.y,
            theta: wrap_angle(p.theta),
        }
    }
}

/// A graph hash as every document writes it: 16 lower-case hex digits.
pub fn graph_hash(hash: u64) -> String {
    format!("{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_wrapped_and_hashes_are_sixteen_hex_digits() {
        let step = PlanStep {
            theta: 3.403,
            ..PlanStep::default()
        };
        let c = Configuration::of_step(&step);
        assert!((c.theta - (3.403 - std::f64::consts::TAU)).abs() < 1e-12);
        assert_eq!(graph_hash(0xab), "00000000000000ab");
        assert_eq!(graph_hash(u64::MAX).len(), 16);
    }
}
