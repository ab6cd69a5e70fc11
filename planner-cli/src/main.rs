//! The `planner` command line.

use clap::{Parser, Subcommand};

mod cmd;

use cmd::{build as cli_build, demo as cli_demo, loadtest as cli_loadtest};
use cmd::{query as cli_query, render as cli_render, serve as cli_serve};

/// In-hand manipulation planner for a reconfigurable gripper.
#[derive(Parser, Debug)]
#[command(name = "planner", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Enumerate immobilizing configurations, compute δ*, build the edges, write the graph file.
    Build(cli_build::BuildArgs),
    /// Write configurations.json and edges.csv (model.md's export) from a graph file.
    Export(cli_build::ExportArgs),
    /// Plan in process on a graph file: the fewest steps from a configuration or an
    /// observed pose to a configuration, the one nearest a pose, or any in a region.
    Plan(cmd::plan::PlanArgs),
    /// List the configurations that capture an observed pose box, widest margin first.
    Capture(cmd::capture::CaptureArgs),
    /// Serve path queries over iceoryx2 until SIGINT/SIGTERM (SIGHUP reloads the graph).
    Serve(cli_serve::ServeArgs),
    /// Ask a running server for a plan, a configuration, or its facts.
    Query(cli_query::QueryArgs),
    /// Load-test a running server against the raw IPC echo baseline.
    Loadtest(cli_loadtest::LoadtestArgs),
    /// Draw a configuration, its ICS region, a plan or the graph as SVG.
    Render(cli_render::RenderArgs),
    /// Build the default graph, serve it, plan, execute on the simulator and draw it.
    Demo(cli_demo::DemoArgs),
}

impl Command {
    /// Whether the command was asked for JSON: its errors then come as a JSON document
    /// on standard output too.
    fn wants_json(&self) -> bool {
        match self {
            Command::Build(a) => a.json,
            Command::Plan(a) => a.json,
            Command::Capture(a) => a.json,
            Command::Query(a) => a.json,
            Command::Loadtest(a) => a.json,
            Command::Export(_) | Command::Serve(_) | Command::Render(_) | Command::Demo(_) => false,
        }
    }
}

fn main() {
    let cli = Cli::parse();
    let json = cli.command.wants_json();
    let result = match cli.command {
        Command::Build(args) => cli_build::run_build(&args),
        Command::Export(args) => cli_build::run_export(&args),
        Command::Plan(args) => cmd::plan::run(&args),
        Command::Capture(args) => cmd::capture::run(&args),
        Command::Serve(args) => cli_serve::run(args),
        Command::Query(args) => cli_query::run(args),
        Command::Loadtest(args) => cli_loadtest::run(args),
        Command::Render(args) => cli_render::run(&args),
        Command::Demo(args) => cli_demo::run(&args),
    };
    // One message per error: the cause chain on one line (`{:#}`), the exit status from
    // what failed (docs/api.md).
    if let Err(e) = result {
        let failure = cli_contract::exit::classify(e.as_ref(), format!("{e:#}"));
        cli_contract::out::fail(&failure, json);
    }
}

/// Initialises `tracing` output to stderr for a subcommand, honouring `RUST_LOG`.
///
/// A second call is harmless.
pub(crate) fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}
