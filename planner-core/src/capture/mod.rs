//! Capture and robustness (`model.md`, "Capture and robustness"): how far a pose is inside
//! a configuration's inescapable region, which configurations capture an uncertain pose,
//! and, among the shortest plans, the one that keeps the widest margin.
//!
//! * [`margin`]: the margin of a pose for a configuration and the exact margin of a
//!   [`PoseBox`], both in closed form from the records.
//! * [`index`]: [`CaptureIndex`], every configuration that captures a box, with its margin,
//!   in microseconds.
//! * [`robust`]: [`RobustPlanner`], a shortest plan of largest robustness, from a
//!   configuration or from a box, to a configuration or to a set of them.
//!
//! ## The margin
//!
//! Configuration `b` rests on base face `f` at pose `(R_b, t_b)`; pin `i` touches face
//! `f_i` (outward normal `n_i`, plane `n_i · x = o_i` in mesh coordinates) and its tip
//! centre is at the gripper point `P_i = (q_i p, r_i p, δ'(b) − k_i h)`. With
//!
//! ```text
//! w_i = R_b n_i        (face i's outward normal in the gripper frame at b's pose)
//! e_i = n_i · c − o_i  (c: the base face's centroid, mesh coordinates)
//! ```
//!
//! the object at the pose `p = (x, y, θ)` on face `f` has `R_p = Rz(θ − θ_b) R_b` and
//! `t_p = (x, y, 0) − R_p c`, so the signed distance of `P_i` from face i's plane is
//! `(R_p n_i) · (P_i − t_p) − o_i`, that is
//!
//! ```text
//! d_i(p) = (Rz(θ − θ_b) w_i) · (P_i − (x, y, 0)) + e_i
//! ```
//!
//! and the margin of `p` for `b` is `min_i d_i(p) − ρ`. Only `b`'s rotation, orientation,
//! pins and δ' enter it: `b`'s own position never does.

pub mod index;
pub mod margin;
pub mod robust;

pub use index::{margin_of_step, Capture, CaptureError, CaptureIndex};
pub use margin::{BoxError, ConfigGeometry, PinPlane, PoseBox, RecordError};
pub use robust::{RobustError, RobustPlan, RobustPlanner, Start, StepMargin};
