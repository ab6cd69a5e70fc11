#![warn(missing_docs)]
//! A simulated reconfigurable gripper controller, for the bridge and the tests to drive.
//!
//! * [`geometry`]: the real object (convex polyhedron with bounded faces), its placements,
//!   signed distances and the pose tolerances.
//! * [`qp`]: the nearest free pose, a small quadratic program.
//! * [`sim`]: the world (jaw, pins, object) and its quasi-static motion; every command is
//!   simulated first and refused with a fault if anything would go wrong.
//! * [`simcore`]: the controller's logic over the world: sessions, sequence numbers,
//!   acknowledgements, state reports and fault injection.
//!
//! Nothing here knows about processes or IPC: `gripper-bridge` serves a [`simcore::SimCore`]
//! over its controller transport (`gripper-bridge sim`) or wraps it in process.
//! The wire types are in [`schemas::controller`].

pub mod geometry;
pub mod qp;
pub mod sim;
pub mod simcore;
