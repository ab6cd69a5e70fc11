//! The gripper description (a TOML file, keys as in `model.md`).

use serde::{Deserialize, Serialize};

/// The reconfigurable gripper: pin grid, pin geometry, jaw range and speeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gripper {
    /// Pins along x and along y.
    pub grid: [u32; 2],
    /// Distance between neighbouring pins.
    pub pitch: f64,
    /// Radius ρ of each pin's tip sphere.
    pub pin_radius: f64,
    /// Length of one extension step.
    pub height_step: f64,
    /// Largest extension, in steps.
    pub max_extension: u32,
    /// Smallest jaw separation.
    pub jaw_min: f64,
    /// Largest jaw separation.
    pub jaw_max: f64,
    /// Jaw speed while no pin can touch the object (units per second).
    pub jaw_speed: f64,
    /// Pin speed (units per second).
    pub pin_speed: f64,
    /// Jaw speed while pins may touch the object (units per second).
    pub approach_speed: f64,
}

impl Gripper {
    /// Gripper coordinates (x, y) of pin (q, r).
    pub fn pin_xy(&self, q: i64, r: i64) -> (f64, f64) {
        (q as f64 * self.pitch, r as f64 * self.pitch)
    }
}
