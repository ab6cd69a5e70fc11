//! Types shared by the processes of the in-hand manipulation planner.
//!
//! Everything here is plain data: the configuration record stored in the graph file
//! ([`config`]), the request/response messages of the planner service ([`ipc`]) and the
//! command/acknowledgement messages between the gripper bridge and a controller
//! ([`controller`]). Nothing here computes geometry; that lives in `planner-core`.

pub mod config;
pub mod controller;
pub mod ipc;

pub use config::ConfigRecord;
