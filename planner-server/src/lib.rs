//! The planner service and its clients: path queries over iceoryx2 shared-memory
//! request/response. This is what other programs link to talk to the planner; the
//! `planner` command line (crate `planner-cli`) is one of them.
//!
//! * [`server`]: the serving loop (loads a graph file, answers [`schemas::ipc`] requests,
//!   reloads on request, on SIGHUP or when the file changes, stops on SIGINT/SIGTERM).
//! * [`served`]: a graph as the server holds it: a validated private copy, its capture
//!   index, the stamp of the file it came from.
//! * [`client`]: [`client::PlannerClient`], a blocking client with a timeout on every call.
//! * [`echo`]: an echo service with the planner's message types, the raw IPC baseline.
//! * [`loadtest`]: the load-test harness measuring the planner against the echo baseline.
//! * [`transport`]: what the server, the echo service and the clients must agree on
//!   (service limits, port types, the polling backoff).
//! * [`wake`]: how an idle server (or a client waiting long) blocks, and how the other side
//!   wakes it without a system call on the loaded path.
//! * [`doorbell`]: the futex word in a shared page a sleeping server waits on.
//! * [`affinity`]: a sleeping server kept on the processor of the client that asked last.

pub mod affinity;
pub mod client;
pub mod doorbell;
pub mod echo;
pub mod loadtest;
pub mod served;
pub mod server;
#[cfg(test)]
mod test_support;
pub mod transport;
pub mod wake;
