//! The configuration record: one immobilizing configuration as stored in the graph file.

use bytemuck::{Pod, Zeroable};

/// One immobilizing configuration, as stored (and read in place) in the graph file.
///
/// Conventions are those of `shared/spec/model.md`: pins are listed in increasing face
/// number, `pins[i] = [q, r, k]` touches `faces[i]`, and the pose maps mesh coordinates to
/// gripper coordinates as `p = rotation * p_mesh + translation`.
///
/// The layout is `#[repr(C)]` without padding so that a slice of records can be viewed
/// directly over the memory-mapped file.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct ConfigRecord {
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// The faces touched by the three pins, increasing.
    pub faces: [u32; 3],
    /// `[q, r, k]` of each pin: grid cell and extension.
    pub pins: [[u32; 3]; 3],
    /// The layer (configurations of equal orientation: one per position prototype).
    pub layer: u32,
    /// Jaw separation δ0 at which the object is immobilized.
    pub jaw: f64,
    /// Critical jaw separation δ* (not capped by the gripper's range).
    pub jaw_critical: f64,
    /// Gripper x of the base face's centroid.
    pub x: f64,
    /// Gripper y of the base face's centroid.
    pub y: f64,
    /// Angle of the base face's first edge, counter-clockwise from the gripper's x axis.
    pub theta: f64,
    /// Row-major rotation of the pose.
    pub rotation: [[f64; 3]; 3],
    /// Translation of the pose.
    pub translation: [f64; 3],
}

// The size `docs/graph-format.md` and `ARCHITECTURE.md` quote (a record is read in place,
// so a change is a format change: `planner_core::graph_file::FORMAT_VERSION`).
const _: () = assert!(core::mem::size_of::<ConfigRecord>() == 192);
const _: () = assert!(core::mem::align_of::<ConfigRecord>() == 8);

impl ConfigRecord {
    /// The usable jaw bound δ' = min(δ*, jaw_max).
    pub fn jaw_usable(&self, jaw_max: f64) -> f64 {
        self.jaw_critical.min(jaw_max)
    }
}
