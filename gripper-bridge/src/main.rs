//! The `gripper-bridge` command line: `schedule`, `sim`, `run`, and the executor service
//! with its clients (`executor`, `submit`, `cancel`, `status`, `watch`: [`exec_cli`]).

mod exec_cli;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use cli_contract::errln;
use cli_contract::exit::{Exit, Failure};
use cli_contract::pose::{PoseArg, Widths};
use gripper_bridge::run::{event_line, Progress, RunError, RunOptions, RunOutcome, Start};
use gripper_bridge::schedule::build_schedule;
use gripper_bridge::sim_process::{serve, SimProcessOptions, SimSignals};
use gripper_bridge::transport::DEFAULT_CONTROLLER;
use gripper_sim::geometry::ObjectModel;
use gripper_sim::sim::{SimMotion, SimOptions, World};
use gripper_sim::simcore::{FaultPlan, SimCore};
use planner_core::graph_file::Graph;
use planner_core::search::Searcher;
use planner_core::{Gripper, Polyhedron};
use planner_server::transport::{quiet_ipc_logs, DEFAULT_SERVICE};
use schemas::executor::{Outcome, Reason};
use schemas::ipc::PlanStep;
use serde_json::json;

/// Executes in-hand manipulation plans on a (simulated) reconfigurable gripper.
#[derive(Parser, Debug)]
#[command(name = "gripper-bridge", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Print the timed command schedule of the plan between two configurations (JSON).
    Schedule(ScheduleArgs),
    /// Run the simulated gripper controller until SIGINT/SIGTERM (SIGUSR1: e-stop).
    Sim(SimArgs),
    /// Ask the planner server for a plan and execute it on a controller.
    Run(RunArgs),
    /// Serve goals over iceoryx2 until SIGINT/SIGTERM: plan, execute, cancel, resume,
    /// publishing progress.
    Executor(exec_cli::ExecutorArgs),
    /// Send a goal (or a resume) to an executor.
    Submit(exec_cli::SubmitArgs),
    /// Cancel an executor's running goal and say where it stopped.
    Cancel(exec_cli::ClientArgs),
    /// An executor's state, its last goal's outcome and where the object is.
    Status(exec_cli::ClientArgs),
    /// Print an executor's progress messages, one line each.
    Watch(exec_cli::WatchArgs),
}

/// Arguments of `gripper-bridge schedule`.
#[derive(Args, Debug)]
struct ScheduleArgs {
    /// The graph file (from `planner build`).
    #[arg(long, value_name = "FILE")]
    graph: PathBuf,
    /// Start configuration id.
    #[arg(long, value_name = "ID")]
    from: u32,
    /// Goal configuration id.
    #[arg(long, value_name = "ID")]
    to: u32,
    /// Largest acceptable number of steps, at least 1 (default: no limit).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    max_steps: Option<u32>,
}

/// Arguments of `gripper-bridge sim`.
#[derive(Args, Debug)]
struct SimArgs {
    /// Take the object and the gripper from this graph file's metadata (default: the
    /// bundled tetrahedron and 5x5 gripper, i.e. those of the default graph).
    #[arg(long, value_name = "FILE")]
    graph: Option<PathBuf>,
    /// The controller name (prefix of its iceoryx2 services).
    #[arg(long, value_name = "NAME", default_value = DEFAULT_CONTROLLER)]
    controller: String,
    /// Real seconds per nominal second of motion: 1 is real time, 0 instantaneous (same
    /// simulation and checks, no waiting).
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    time_scale: f64,
    /// Largest jaw increment between two quasi-static projections, in the mesh's length
    /// units (mm for the shipped files; default ρ/20).
    #[arg(long, value_name = "LENGTH")]
    jaw_increment: Option<f64>,
    /// Inject a fault: drop@SEQ, reject@SEQ, duplicate@SEQ, delay@SEQ:MS, estop@SEQ[:MS],
    /// crash@SEQ, nudge@SEQ:DX (SEQ: schedule number). Repeatable.
    #[arg(long = "fault", value_name = "SPEC")]
    faults: Vec<String>,
    /// Append one JSON line per received command to this file.
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// Milliseconds between state reports (the heartbeat).
    #[arg(long, value_name = "MS", default_value_t = 10)]
    state_period_ms: u64,
    /// Start with the object lying on the plate at this pose, no pin set and the jaw
    /// open: base face, x and y of its centroid (mm), θ (radians). Without it the
    /// simulator holds no object until a run places one.
    #[arg(long, value_name = "BASE,X,Y,THETA", allow_hyphen_values = true)]
    object_pose: Option<PoseArg>,
}

/// Arguments of `gripper-bridge run`.
#[derive(Args, Debug)]
struct RunArgs {
    /// Start configuration id (the controller holds the object there).
    #[arg(
        long,
        value_name = "ID",
        required_unless_present_any = ["resume", "from_pose"],
        conflicts_with = "from_pose"
    )]
    from: Option<u32>,
    /// Start from the object lying on the plate at this observed pose, no pin set: the
    /// plan begins with the capture by a configuration whose inescapable region holds the
    /// whole uncertainty box.
    #[arg(
        long,
        value_name = "BASE,X,Y,THETA",
        allow_hyphen_values = true,
        conflicts_with_all = ["resume", "resume_from", "place"]
    )]
    from_pose: Option<PoseArg>,
    /// The observed pose's uncertainty: half-widths in x and y (mm) and θ (radians).
    #[arg(
        long,
        value_name = "DX,DY,DTHETA",
        requires = "from_pose",
        default_value = "0,0,0"
    )]
    uncertainty: Widths,
    /// Among the plans with the fewest steps, ask for one whose least margin is the
    /// largest.
    #[arg(long)]
    robust: bool,
    /// Goal configuration id.
    #[arg(long, value_name = "ID", required_unless_present = "resume")]
    to: Option<u32>,
    /// The planner server's iceoryx2 service.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_SERVICE)]
    service: String,
    /// The controller name.
    #[arg(long, value_name = "NAME", default_value = DEFAULT_CONTROLLER)]
    controller: String,
    /// The graph file, for the object and the gripper (default: the file the server
    /// serves, as it reports).
    #[arg(long, value_name = "FILE")]
    graph: Option<PathBuf>,
    /// Resume after this many completed steps (the controller holds the object at that
    /// step's configuration, or inside the next one's inescapable region).
    #[arg(long, value_name = "STEPS", conflicts_with = "resume")]
    resume_from: Option<usize>,
    /// Resume the run recorded in this state file (plan and completed steps from it).
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    /// Record progress in this state file after every step (for `--resume`; a resumed run
    /// records into the file it resumed from by default).
    #[arg(long, value_name = "FILE")]
    state_file: Option<PathBuf>,
    /// Put the object at the start configuration first even if the simulated controller
    /// already holds it somewhere.
    #[arg(long)]
    place: bool,
    /// Milliseconds added to every command's deadline.
    #[arg(long, value_name = "MS", default_value_t = 1000)]
    ack_timeout_ms: u64,
    /// Milliseconds without a state report after which the controller counts as lost.
    #[arg(long, value_name = "MS", default_value_t = 500)]
    heartbeat_timeout_ms: u64,
    /// Milliseconds to wait for the planner server and the controller.
    #[arg(long, value_name = "MS", default_value_t = 5000)]
    connect_timeout_ms: u64,
    /// Print the outcome as JSON on stdout (progress stays on stderr).
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let json = match &cli.command {
        Command::Run(a) => a.json,
        Command::Schedule(_) => true,
        Command::Submit(a) => a.json(),
        Command::Cancel(a) | Command::Status(a) => a.json(),
        _ => false,
    };
    let result = match cli.command {
        Command::Schedule(a) => schedule(a).map(|()| Exit::Success),
        Command::Sim(a) => sim(a).map(|()| Exit::Success),
        Command::Run(a) => run(a),
        Command::Executor(a) => exec_cli::executor(a),
        Command::Submit(a) => exec_cli::submit(a),
        Command::Cancel(a) => exec_cli::cancel(a),
        Command::Status(a) => exec_cli::status(a),
        Command::Watch(a) => exec_cli::watch(a),
    };
    match result {
        Ok(exit) => ExitCode::from(exit.code()),
        // One message per error, the exit status from what failed (docs/api.md).
        Err(e) => cli_contract::out::fail(&failure_of(&e), json),
    }
}

/// The exit status and status name of a failed command.
fn failure_of(e: &anyhow::Error) -> Failure {
    let message = format!("{e:#}");
    match e.downcast_ref::<RunError>() {
        Some(RunError::Controller { .. }) => {
            Failure::new(Exit::Unreachable, "controller_unreachable", message)
        }
        _ => cli_contract::exit::classify(e.as_ref(), message),
    }
}

fn open_graph(path: &Path) -> Result<Graph> {
    Graph::open(path).with_context(|| format!("cannot open the graph file {}", path.display()))
}

fn model_of(graph: &Graph) -> Result<ObjectModel> {
    ObjectModel::from_meta(&graph.meta().object).context("the graph's object is not a valid mesh")
}

/// The JSON document `schedule` prints (a struct, so that keys keep this order).
#[derive(serde::Serialize)]
struct ScheduleDoc<'a> {
    status: &'static str,
    from: u32,
    to: u32,
    graph_hash: String,
    jaw_speed: f64,
    pin_speed: f64,
    approach_speed: f64,
    path: &'a [u32],
    steps: usize,
    total_duration: f64,
    commands: &'a [gripper_bridge::schedule::ScheduledCommand],
}

fn schedule(a: ScheduleArgs) -> Result<()> {
    let graph = open_graph(&a.graph)?;
    let mut searcher = Searcher::new(&graph);
    let plan = searcher
        .plan(a.from, a.to, a.max_steps)
        .with_context(|| format!("no plan from {} to {}", a.from, a.to))?;
    let gripper = &graph.meta().gripper;
    let steps: Vec<PlanStep> = plan
        .path
        .iter()
        .map(|&id| {
            graph
                .config(id)
                .map(|r| PlanStep::from_record(id, r, gripper.jaw_max))
                .with_context(|| format!("configuration {id} missing from the graph"))
        })
        .collect::<Result<_>>()?;
    let s = build_schedule(&steps, gripper);
    let out = ScheduleDoc {
        status: "ok",
        from: a.from,
        to: a.to,
        graph_hash: cli_contract::doc::graph_hash(graph.graph_hash()),
        jaw_speed: gripper.jaw_speed,
        pin_speed: gripper.pin_speed,
        approach_speed: gripper.approach_speed,
        path: &s.path,
        steps: s.steps,
        total_duration: s.total_duration,
        commands: &s.commands,
    };
    cli_contract::out::json_of(&out);
    Ok(())
}

fn sim(a: SimArgs) -> Result<()> {
    quiet_ipc_logs();
    if !(a.time_scale.is_finite() && a.time_scale >= 0.0) {
        bail!("--time-scale must be a finite number >= 0");
    }
    let (model, gripper) = match &a.graph {
        Some(p) => {
            let g = open_graph(p)?;
            (model_of(&g)?, g.meta().gripper.clone())
        }
        None => (ObjectModel::new(Polyhedron::bundled()), Gripper::bundled()),
    };
    let mut opts = SimOptions::for_gripper(&gripper);
    if let Some(h) = a.jaw_increment {
        if !(h.is_finite() && h > 0.0) {
            bail!("--jaw-increment must be a positive length");
        }
        opts.jaw_increment = h;
    }
    let mut faults = FaultPlan::default();
    for spec in &a.faults {
        faults
            .faults
            .push(FaultPlan::parse_one(spec).map_err(anyhow::Error::msg)?);
    }
    let log: Option<Box<dyn std::io::Write + Send>> = match &a.log {
        Some(p) => Some(Box::new(
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(p)
                .with_context(|| format!("cannot open the log {}", p.display()))?,
        )),
        None => None,
    };
    let mut world = World::new(model, gripper, opts);
    if let Some(PoseArg(pose)) = a.object_pose {
        // Lying on the plate under the open jaw, no pin out: the simulator checks that
        // the pose is on a face of the object and clear of the plates.
        let jaw = world.jaw();
        world
            .execute(&SimMotion::Place {
                pose,
                jaw,
                pins: Vec::new(),
            })
            .map_err(|f| anyhow::anyhow!("--object-pose: {}", f.message))?;
    }
    let core = SimCore::new(world, faults, log, a.time_scale);
    let signals = SimSignals::default();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, signals.shutdown.clone())
            .context("cannot install signal handler")?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGUSR1, signals.estop.clone())
        .context("cannot install SIGUSR1 handler")?;
    let popts = SimProcessOptions {
        controller: a.controller.clone(),
        time_scale: a.time_scale,
        state_period: Duration::from_millis(a.state_period_ms.max(1)),
    };
    let stats = serve(core, &popts, &signals, &mut || {
        errln!(
            "gripper-bridge sim: controller `{}` ready (pid {}, time scale {})",
            a.controller,
            std::process::id(),
            a.time_scale
        );
    })
    .context("the simulated controller failed")?;
    errln!(
        "gripper-bridge sim: stopped ({} received, {} executed, {} refused)",
        stats.received,
        stats.executed,
        stats.refused
    );
    let _ = signals.shutdown.load(Ordering::SeqCst);
    Ok(())
}

/// `gripper-bridge run`: exit status 0 when the plan ran to its end, 1 when the run
/// failed (the outcome says why), 2 or 3 when it could not start (docs/api.md).
fn run(a: RunArgs) -> Result<Exit> {
    quiet_ipc_logs();
    let start = match (&a.resume, a.from, a.from_pose, a.to) {
        (Some(p), _, _, _) => Start::Resume(p.clone()),
        (None, Some(from), None, Some(to)) => Start::Plan {
            from,
            to,
            completed: a.resume_from.unwrap_or(0),
        },
        (None, None, Some(PoseArg(pose)), Some(to)) => Start::Capture {
            observed: a.uncertainty.around(pose),
            to,
        },
        _ => bail!("--to and one of --from or --from-pose are required"),
    };
    // SIGINT/SIGTERM cancel the run: it stops in the safe state and says where.
    let cancel = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, cancel.clone())
            .context("cannot install signal handler")?;
    }
    let opts = RunOptions {
        service: a.service.clone(),
        controller: a.controller.clone(),
        graph: a.graph.clone(),
        state_file: a.state_file.clone(),
        place: a.place,
        robust: a.robust,
        ack_timeout: Duration::from_millis(a.ack_timeout_ms),
        heartbeat_timeout: Duration::from_millis(a.heartbeat_timeout_ms),
        connect_timeout: Duration::from_millis(a.connect_timeout_ms),
        cancel: Some(cancel),
    };
    let mut total = 0;
    let outcome = gripper_bridge::run::run(&start, &opts, &mut |p| match p {
        Progress::Planned { path, completed } => {
            total = path.len().saturating_sub(1);
            errln!(
                "plan {} -> {}: {total} steps {path:?}{}",
                path.first().copied().unwrap_or(0),
                path.last().copied().unwrap_or(0),
                if completed > 0 {
                    format!(", resuming after step {completed}")
                } else {
                    String::new()
                }
            );
        }
        Progress::Event(e) => {
            if let Some(line) = event_line(e, total) {
                errln!("{line}");
            }
        }
    })?;
    print_outcome(&a, &outcome)?;
    Ok(if outcome.report.failure.is_none() {
        Exit::Success
    } else {
        Exit::NoPlan
    })
}

fn print_outcome(a: &RunArgs, outcome: &RunOutcome) -> Result<()> {
    let RunOutcome {
        from,
        to,
        observed,
        path,
        margins,
        setup_ms,
        plan_us,
        report,
    } = outcome;
    // From a configuration its own margin is +∞ (nothing to capture): not shown.
    let shown: &[f64] = match (observed, margins.split_first()) {
        (None, Some((_, rest))) => rest,
        _ => margins,
    };
    let robustness = shown.iter().copied().fold(f64::INFINITY, f64::min);
    if let Some(b) = observed {
        errln!(
            "capture by configuration {from} of the box ({}, {}, {}, {}) ± ({}, {}, {}): margin {:.4}",
            b.pose.base_face,
            b.pose.x,
            b.pose.y,
            b.pose.theta,
            b.dx,
            b.dy,
            b.dtheta,
            margins.first().copied().unwrap_or(f64::NAN)
        );
    }
    if robustness.is_finite() {
        errln!(
            "robustness {robustness:.4} (least margin{})",
            if a.robust { ", robust plan" } else { "" }
        );
    }
    match &report.failure {
        None => match report.final_pose {
            Some(p) => errln!(
                "success: object at configuration {to}'s pose (base {}, x {:.6}, y {:.6}, θ {:.6}), \
                 error {:.2e} (tolerance {:.2e})",
                p.base_face,
                p.x,
                p.y,
                p.theta,
                report.final_pose_error.unwrap_or(f64::NAN),
                report.pose_tolerance
            ),
            None => errln!("success: {} steps done (the controller does not report the pose)", report.completed_steps),
        },
        Some(f) => {
            errln!(
                "{} at {} of {}{}: {}",
                match f.fault.outcome() {
                    Outcome::Cancelled => "CANCELLED",
                    _ => "FAILED",
                },
                if f.step == 0 {
                    "the capture".to_string()
                } else {
                    format!("step {}", f.step)
                },
                report.total_steps,
                f.schedule_seq
                    .filter(|s| *s != u32::MAX)
                    .map(|s| format!(" (command {s}, phase {})", f.phase.unwrap_or(0)))
                    .unwrap_or_default(),
                f.fault
            );
            errln!(
                "  safe state: nothing more sent; the controller holds jaw and pins. Resume with \
                 --resume-from {} (or --resume STATE_FILE)",
                f.completed_steps
            );
        }
    }
    if a.json {
        let mut out = json!({
            "status": "ok",
            "outcome": report.failure.as_ref().map_or(Outcome::Succeeded, |f| f.fault.outcome()).name(),
            "reason": report.failure.as_ref().and_then(|f| f.fault.reason()).map(Reason::name),
            "from": from,
            "to": to,
            "path": path,
            "margins": shown,
            "robustness": if robustness.is_finite() { json!(robustness) } else { json!(null) },
            "robust": a.robust,
            "setup_ms": setup_ms,
            "plan_request_us": plan_us,
            "request_to_first_command_us": report.first_command_us,
            "report": report,
        });
        if let (Some(b), Some(map)) = (observed, out.as_object_mut()) {
            map.insert(
                "pose".into(),
                json!(cli_contract::doc::PoseDoc::from(&b.pose)),
            );
            map.insert(
                "uncertainty".into(),
                json!({"x": b.dx, "y": b.dy, "theta": b.dtheta}),
            );
            map.insert("capture".into(), json!(from));
        }
        cli_contract::out::json(out);
    }
    Ok(())
}
