//! The `planner` command line.

use clap::{CommandFactory, Parser, Subcommand};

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
    /// Print a completion script for a shell to standard output (e.g. `planner
    /// completions bash > /etc/bash_completion.d/planner`).
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff) to standard output: `planner man | man -l -`.
    Man,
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
            Command::Export(_)
            | Command::Serve(_)
            | Command::Render(_)
            | Command::Demo(_)
            | Command::Completions { .. }
            | Command::Man => false,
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
        Command::Completions { shell } => {
            let mut text = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "planner", &mut text);
            print_text(&text);
            Ok(())
        }
        Command::Man => man(),
    };
    // One message per error: the cause chain on one line (`{:#}`), the exit status from
    // what failed (docs/api.md).
    if let Err(e) = result {
        let failure = cli_contract::exit::classify(e.as_ref(), format!("{e:#}"));
        cli_contract::out::fail(&failure, json);
    }
}

/// Prints generated text through the command line's standard output (a closed pipe ends
/// the program quietly).
fn print_text(text: &[u8]) {
    let text = String::from_utf8_lossy(text);
    cli_contract::outln!("{}", text.trim_end());
}

/// `planner man`: the manual page of `planner` and its subcommands, one after the other.
fn man() -> anyhow::Result<()> {
    let cmd = Cli::command();
    let mut page = Vec::new();
    clap_mangen::Man::new(cmd.clone()).render(&mut page)?;
    for sub in cmd.get_subcommands() {
        let title = format!("planner-{}", sub.get_name());
        clap_mangen::Man::new(sub.clone())
            .title(title)
            .render(&mut page)?;
    }
    print_text(&page);
    Ok(())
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
