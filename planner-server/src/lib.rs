//! The planner server and its clients: path queries over iceoryx2 shared-memory
//! request/response.
//!
//! * [`server`]: the serving loop (maps a graph file, answers [`schemas::ipc`] requests,
//!   reloads on request or SIGHUP, stops on SIGINT/SIGTERM).
//! * [`client`]: [`client::PlannerClient`], a blocking client with a timeout on every call.
//! * [`echo`]: an echo service with the planner's message types, the raw IPC baseline.
//! * [`loadtest`]: the load-test harness measuring the planner against the echo baseline.
//! * [`transport`]: what the server, the echo service and the clients must agree on
//!   (service limits, port types, the polling backoff).
//! * [`render`]: SVG pictures of configurations, ICS regions, plans and the graph.
//! * [`cli_build`], [`cli_serve`], [`cli_query`], [`cli_loadtest`], [`cli_render`],
//!   [`cli_demo`]: the `planner` subcommands (build/export/plan, serve, query, loadtest,
//!   render, demo).

pub mod cli_build;
pub mod cli_demo;
pub mod cli_loadtest;
pub mod cli_query;
pub mod cli_render;
pub mod cli_serve;
pub mod client;
pub mod echo;
pub mod loadtest;
pub mod render;
pub mod server;
pub mod transport;

/// Initialises `tracing` output to stderr for a subcommand, honouring `RUST_LOG`.
///
/// A second call (the lead's `main` may already have installed a subscriber) is harmless.
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
