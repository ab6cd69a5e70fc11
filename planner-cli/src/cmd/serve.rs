//! `planner serve --graph FILE [--service NAME]`: serve path queries until SIGINT/SIGTERM.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

use planner_server::server::{PlannerServer, ServerConfig, ServerControl};
use planner_server::transport::DEFAULT_SERVICE;

/// Arguments of `planner serve`.
#[derive(Args, Debug, Clone)]
pub struct ServeArgs {
    /// The graph file to serve (refused with the reason if missing or corrupt).
    #[arg(long, value_name = "FILE")]
    pub graph: PathBuf,
    /// The iceoryx2 service name to serve on.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SERVICE)]
    pub service: String,
    /// Read plans off the labels one link at a time, without label jumps (4 bytes of
    /// memory a label entry, added when they take at most a quarter of the memory
    /// available; the log says which).
    #[arg(long)]
    pub no_label_jumps: bool,
}

/// Runs `planner serve`: SIGINT/SIGTERM stop it cleanly, SIGHUP reloads the graph file.
///
/// The handlers only set flags. An idle server blocks waiting for requests, and looks at
/// the flags whenever it wakes: at the latest after `planner_server::wake::IDLE_WAIT`
/// (100 ms), so a signal to an idle server takes effect within that.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    crate::init_tracing();
    planner_server::transport::quiet_ipc_logs();
    let control = ServerControl::default();
    // A second SIGINT/SIGTERM while the first is being handled exits at once: a server
    // wedged in shutdown must still be stoppable from the terminal.
    for sig in [SIGINT, SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 1, control.shutdown.clone())
            .context("cannot install signal handler")?;
        signal_hook::flag::register(sig, control.shutdown.clone())
            .context("cannot install signal handler")?;
    }
    signal_hook::flag::register(SIGHUP, control.reload.clone())
        .context("cannot install SIGHUP handler")?;

    let config = ServerConfig {
        label_jumps: !args.no_label_jumps,
        ..ServerConfig::new(args.graph.clone(), args.service.clone())
    };
    let server = PlannerServer::start(config)?;
    let g = server.graph();
    tracing::info!(
        graph = %args.graph.display(),
        service = %args.service,
        configs = g.num_configs(),
        edges = g.num_edges(),
        hash = format_args!("{:016x}", g.graph_hash()),
        "serving"
    );
    let stats = server.run(&control);
    tracing::info!(
        requests = stats.requests,
        error_replies = stats.error_replies,
        send_failures = stats.send_failures,
        reloads = stats.reloads,
        failed_reloads = stats.failed_reloads,
        sleeps = stats.sleeps,
        "stopped"
    );
    Ok(())
}
