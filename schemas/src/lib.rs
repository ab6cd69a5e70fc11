//! Types shared by the processes of the in-hand manipulation planner.
//!
//! Everything here is plain data: the configuration record stored in the graph file
//! ([`config`]), the request/response messages of the planner service ([`ipc`]) and the
//! command/acknowledgement messages between the gripper bridge and a controller
//! ([`controller`]), and the goals, replies and progress of the executor service
//! ([`executor`]), with their memory layouts for other languages ([`layout`], printed in
//! `docs/api.md`). Nothing here computes geometry (that is `planner-core`) or does I/O;
//! the wire types derive iceoryx2's `ZeroCopySend` and carry its type names, because
//! peers compare those when they open a service.

pub mod config;
pub mod controller;
pub mod executor;
pub mod ipc;
pub mod layout;

pub use config::ConfigRecord;
