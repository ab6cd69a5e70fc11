#![warn(missing_docs)]
//! The gripper bridge: from plans to timed gripper commands, and a simulated controller
//! to run them on.
//!
//! * [`schedule`]: a plan as the four phases of `model.md` per step, timed from the
//!   gripper's speeds (`gripper-bridge schedule`).
//! * [`controller`]: the [`controller::Controller`] trait (commands out, acknowledgements
//!   and state in) and an in-process simulated controller.
//! * [`transport`]: the iceoryx2 transport of that interface, both ends.
//! * [`bridge`]: the executor — one command at a time, deadlines, faults, the safe state,
//!   resuming (`gripper-bridge run`).
//! * [`geometry`], [`qp`], [`sim`]: the real object, the nearest-free-pose projection and
//!   the quasi-static simulation of pins, jaw and object.
//! * [`simcore`], [`simproc`]: the simulated controller's logic (sessions, sequence
//!   numbers, fault injection) and its process (`gripper-bridge sim`).
//!
//! The wire types are in [`schemas::controller`]; the user documentation is
//! `docs/bridge.md`.

pub mod bridge;
pub mod controller;
pub mod geometry;
pub mod qp;
pub mod schedule;
pub mod sim;
pub mod simcore;
pub mod simproc;
pub mod transport;
