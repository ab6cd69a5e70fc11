#![warn(missing_docs)]
//! The contract the command lines (`planner`, `gripper-bridge`) keep with the scripts and
//! cell controllers that run them, written once (user documentation: `docs/api.md`).
//!
//! * [`exit`]: what the exit status means — 0 success, 1 a valid question with no plan,
//!   2 a bad request or input, 3 the service cannot be reached.
//! * [`out`]: standard output that ends the program quietly (status 0) when its reader
//!   closes the pipe, and JSON documents that all carry [`SCHEMA_VERSION`].
//! * [`doc`]: the shapes every JSON document shares — one for a configuration, the
//!   graph hash as 16 hex digits, angles wrapped to (−π, π], one status vocabulary
//!   (the wire protocol's names, [`schemas::ipc::Status::name`], and a few of the
//!   command line's own).
//! * [`pose`]: poses and their uncertainty as both command lines spell them.

pub mod doc;
pub mod exit;
pub mod out;
pub mod pose;

/// Version of the JSON documents the command lines print: bumped when a field changes
/// meaning or goes away (fields may be added without a bump).
pub const SCHEMA_VERSION: u32 = 1;
