//! `planner loadtest --clients N --queries M [--pairs reachable|uniform] [--interval-ms N]
//! [--service NAME] [--json]`: load a running server and compare with the raw IPC baseline.

use cli_contract::exit::{Exit, Failure};
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};

use planner_server::loadtest::{self, LoadtestConfig, PairMode};
use planner_server::transport::DEFAULT_SERVICE;

/// Pair sampling on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum PairsArg {
    /// Pairs with a plan.
    Reachable,
    /// Any two configurations.
    Uniform,
}

/// Arguments of `planner loadtest`.
#[derive(Args, Debug, Clone)]
pub struct LoadtestArgs {
    /// Client threads, each with its own iceoryx2 node.
    #[arg(long, value_name = "N", default_value_t = 4)]
    pub clients: usize,
    /// Plan requests per client (and as many echo requests).
    #[arg(long, value_name = "M", default_value_t = 10_000)]
    pub queries: usize,
    /// How start/goal pairs are drawn.
    #[arg(long, value_enum, default_value_t = PairsArg::Reachable)]
    pub pairs: PairsArg,
    /// The iceoryx2 service name of the server.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SERVICE)]
    pub service: String,
    /// The graph file the server serves (default: the path the server reports).
    #[arg(long, value_name = "FILE")]
    pub graph: Option<PathBuf>,
    /// Per-request timeout in milliseconds; later replies count as lost.
    #[arg(long, value_name = "MS", default_value_t = 2000)]
    pub timeout_ms: u64,
    /// Seed of the pair sampling.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Distinct pairs precomputed with the library.
    #[arg(long, value_name = "N", default_value_t = 4096)]
    pub pool: usize,
    /// Unmeasured (but checked) requests per client before the clock starts.
    #[arg(long, value_name = "N", default_value_t = 200)]
    pub warmup: usize,
    /// Skip the echo baseline.
    #[arg(long)]
    pub no_echo: bool,
    /// Do not yield the processor after each reply. With more clients than cores, the
    /// scheduler then switches clients in the middle of round trips, and the tail
    /// percentiles measure its time slices.
    #[arg(long)]
    pub no_yield: bool,
    /// Pace each client: N ms from the start of one of its requests to the start of its
    /// next (0: back to back). The echo baseline is paced the same way.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub interval_ms: u64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `planner loadtest`; fails (non-zero exit) if any request failed or was lost, so
/// that it can gate CI.
pub fn run(args: LoadtestArgs) -> anyhow::Result<()> {
    planner_server::transport::quiet_ipc_logs();
    let cfg = LoadtestConfig {
        service: args.service,
        clients: args.clients,
        queries: args.queries,
        pairs: match args.pairs {
            PairsArg::Reachable => PairMode::Reachable,
            PairsArg::Uniform => PairMode::Uniform,
        },
        graph: args.graph,
        timeout: Duration::from_millis(args.timeout_ms),
        seed: args.seed,
        pool: args.pool,
        warmup: args.warmup,
        skip_echo: args.no_echo,
        yield_between: !args.no_yield,
        interval: Duration::from_millis(args.interval_ms),
    };
    let report = loadtest::run(&cfg)?;
    if args.json {
        cli_contract::out::json_of(&report);
    } else {
        cli_contract::out::line(format_args!("{}", report.to_text().trim_end()));
    }
    if report.errors > 0 || report.lost > 0 {
        // Lost replies are the service failing, not the question.
        return Err(Failure::new(
            Exit::Unreachable,
            "connection_lost",
            format!("{} errors and {} lost replies", report.errors, report.lost),
        )
        .into());
    }
    Ok(())
}
