#![warn(missing_docs)]
//! The gripper bridge: from plans to timed gripper commands, and the controller protocol
//! they travel on.
//!
//! * [`schedule`]: a plan as the four phases of `model.md` per step, timed from the
//!   gripper's speeds (`gripper-bridge schedule`).
//! * [`controller`]: the [`controller::Controller`] trait (commands out, acknowledgements
//!   and state in) and [`controller::LocalController`], a simulated controller in process.
//! * [`transport`]: the iceoryx2 transport of that interface, both ends.
//! * [`bridge`]: the executor — one command at a time, deadlines, faults, the safe state,
//!   resuming (`gripper-bridge run`).
//! * [`run`]: one plan asked of the planner and executed (`gripper-bridge run`).
//! * [`service`]: the executor as a long-lived service taking goals, cancels and resumes
//!   (`gripper-bridge executor`); [`exec_ipc`]: its iceoryx2 services and their clients
//!   (`gripper-bridge submit | cancel | status | watch`).
//! * [`sim_process`]: a simulated controller (crate `gripper-sim`) served over the
//!   transport (`gripper-bridge sim`).
//!
//! The wire types are in [`schemas::controller`]; the user documentation is
//! `docs/bridge.md`.

pub mod bridge;
pub mod controller;
pub mod exec_ipc;
pub mod run;
pub mod schedule;
pub mod service;
pub mod sim_process;
pub mod transport;
