//! `planner demo`: the whole pipeline on the bundled tetrahedron and 5×5 gripper, as the
//! first command a newcomer runs.
//!
//! Stages, each timed and reported at the end:
//!
//! 1. build the transition graph (enumeration, δ*, edges by 3D dominance) and write it to
//!    `DIR/default.graph`;
//! 2. start the planner server on it (on a thread of this process, over iceoryx2 as
//!    `planner serve` would) and wait until it answers;
//! 3. the cell's story: pick two configurations far apart (the rule is
//!    [`planner_core::search::far_pair`]'s); the object is dropped on the plate near the
//!    first one's pose and a camera reports it within a box ([`observed_box`]: the widest
//!    of a few sizes that some configuration captures); ask the server for the
//!    configurations that capture the box, and for the plain and the robust plan from the
//!    box to the goal;
//! 4. draw the capture, the robust plan, both ends, the goal's ICS region and the graph
//!    into `DIR/*.svg`;
//! 5. execute through an executor on the simulated controller, which holds the object at
//!    a true pose inside the box but away from its centre ([`true_pose`]): the goal (start:
//!    the observed box; goal: the far configuration; robust) is submitted to the executor,
//!    which plans through the server, captures the object and runs the plan, and its
//!    progress messages are printed as they come (the simulator and the executor on
//!    threads, as `gripper-bridge sim --object-pose` and `gripper-bridge executor` would
//!    serve them; the goal as `gripper-bridge submit --wait` sends it).
//!
//! The pictures come before the execution so that they exist even when the execution
//! fails. The server, the simulator and the executor stop on the way out, on success and
//! on failure (their guards stop them in `Drop`); Ctrl-C or SIGTERM stops the executor
//! (which cancels the goal in progress) and the simulator.

use cli_contract::outln;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use planner_core::graph_file::{write_graph_with_progress, Graph, GraphData, WriteOptions};
use planner_core::mesh::Polyhedron;
use planner_core::pipeline::{build, EdgeMethod, Progress};
use planner_core::Gripper;
use schemas::ipc::{Goal, Pose, PoseBox, Start as WireStart};
use schemas::ConfigRecord;

use gripper_bridge::bridge::ExecOptions;
use gripper_bridge::exec_ipc::{ExecutorClient, ProgressWatch};
use planner_render::{self as render, Scene};
use planner_server::client::PlannerClient;
use schemas::executor::{
    request_flags, ExecRequest, GoalKind, Outcome, ProgressKind, Reason, ReplyStatus, RequestKind,
    StartKind,
};

use super::format::duration;
use super::services;

/// Arguments of `planner demo`.
#[derive(Args, Debug, Clone)]
pub struct DemoArgs {
    /// Directory for the graph file, the logs and the pictures (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    pub out: PathBuf,
    /// The iceoryx2 service name of the demo's planner server (default: one of its own,
    /// `demo/planner-<pid>`, so that it never meets another server).
    #[arg(long, value_name = "NAME")]
    pub service: Option<String>,
    /// The longest plan the demo picks, in steps (execution time grows with it).
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    pub max_steps: u32,
    /// Keep `DIR/default.graph` if it is there and was built from the bundled inputs,
    /// instead of building it again.
    #[arg(long)]
    pub reuse_graph: bool,
    /// Real seconds the simulator takes per nominal second of motion (0: as fast as it
    /// computes, 1: real time).
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub time_scale: f64,
    /// Stop after drawing the pictures: do not execute the plan on the simulator.
    #[arg(long)]
    pub no_execute: bool,
}

/// The graph file's name inside the demo directory.
pub const GRAPH_FILE: &str = "default.graph";

/// Runs `planner demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    planner_server::transport::quiet_ipc_logs();
    let total = Instant::now();
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while the first is being handled ends the demo at once.
        signal_hook::flag::register_conditional_shutdown(sig, 130, interrupted.clone())
            .context("cannot install signal handler")?;
        signal_hook::flag::register(sig, interrupted.clone())
            .context("cannot install signal handler")?;
    }
    if !(args.time_scale >= 0.0 && args.time_scale.is_finite()) {
        bail!(
            "--time-scale must be a non-negative number of seconds, not {}",
            args.time_scale
        );
    }
    let dir = &args.out;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let service = args
        .service
        .clone()
        .unwrap_or_else(|| format!("demo/planner-{}", std::process::id()));
    let mut times: Vec<(String, Duration, String)> = Vec::new();
    let check = |what: &str| -> Result<()> {
        if interrupted.load(Ordering::SeqCst) {
            bail!("interrupted during {what}");
        }
        Ok(())
    };

    // 1. The graph.
    let graph_path = dir.join(GRAPH_FILE);
    let start = Instant::now();
    let reused = args.reuse_graph && bundled_graph_is(&graph_path);
    if reused {
        outln!("[1/5] reusing {}", graph_path.display());
        times.push(("graph (reused)".into(), start.elapsed(), String::new()));
    } else {
        outln!("[1/5] building the graph for the bundled tetrahedron on the 5×5 gripper");
        let poly = Polyhedron::bundled();
        let gripper = Gripper::bundled();
        let bars = Bars::new();
        let built = build(
            &poly,
            &gripper,
            ("bundled tetrahedron", "bundled 5x5 gripper"),
            EdgeMethod::Dominance,
            &bars,
        );
        drop(bars);
        let s = built.stats().clone();
        times.push((
            "enumerate configurations".into(),
            Duration::from_secs_f64(s.prototype_seconds + s.ics_seconds + s.shift_seconds),
            format!("{} configurations in {} layers", s.configurations, s.layers),
        ));
        times.push((
            "edges (3D dominance)".into(),
            Duration::from_secs_f64(built.edge_seconds),
            format!("{} edges", built.edges.len()),
        ));
        check("the graph build")?;
        let w = Instant::now();
        let data = GraphData {
            meta: &built.meta,
            configs: &built.enumeration.configs,
            edges: &built.edges,
        };
        let bars = Bars::new();
        let summary =
            write_graph_with_progress(&graph_path, &data, &WriteOptions::default(), &bars)
                .with_context(|| format!("writing {}", graph_path.display()))?;
        drop(bars);
        let label_time = Duration::from_millis(summary.label_millis);
        times.push((
            "distance labels".into(),
            label_time,
            match &summary.labels_skipped {
                None => format!(
                    "{} entries, {} bytes: plans without a search",
                    summary.label_entries, summary.label_bytes
                ),
                Some(why) => format!("none: {why}"),
            },
        ));
        times.push((
            "write graph file".into(),
            w.elapsed().saturating_sub(label_time),
            format!(
                "{} bytes, {} SCCs, largest {}",
                summary.bytes, summary.num_sccs, summary.largest_scc
            ),
        ));
    }
    let graph =
        Graph::open(&graph_path).with_context(|| format!("opening {}", graph_path.display()))?;
    outln!(
        "      {} configurations, {} edges -> {}",
        graph.num_configs(),
        graph.num_edges(),
        graph_path.display()
    );
    check("the graph build")?;

    // 2. The server.
    outln!("[2/5] starting the planner server on service `{service}`");
    let start = Instant::now();
    let server = services::planner(graph_path.clone(), service.clone())?;
    let mut client = PlannerClient::connect(&service, Duration::from_secs(5))
        .with_context(|| format!("cannot reach the demo's server on `{service}`"))?;
    let info = client.info().context("asking the server for its facts")?;
    if info.graph_hash != graph.graph_hash() {
        bail!(
            "the server on `{service}` serves another graph ({:016x}, expected {:016x})",
            info.graph_hash,
            graph.graph_hash()
        );
    }
    times.push(("start server".into(), start.elapsed(), "ready".into()));
    check("the server start")?;

    // 3. The cell's story: a dropped object, its observed box, a robust plan from it.
    let (near, to, steps) = planner_core::search::far_pair(&graph, args.max_steps)
        .context("the graph has no two configurations joined by a plan")?;
    let cap = if steps == args.max_steps {
        " (the --max-steps cap)"
    } else {
        ""
    };
    let near_rec = *graph
        .config(near)
        .with_context(|| format!("configuration {near} missing from the graph"))?;
    outln!(
        "[3/5] the object is dropped near configuration {near}'s pose; the goal is {to}, \
         {steps} steps from there{cap}"
    );
    let start = Instant::now();
    let (observed, captures) = observed_box(&mut client, &near_rec)?;
    let capture_time = start.elapsed();
    let p = observed.pose;
    outln!(
        "      the camera sees it at (face {}, x {:.3}, y {:.3}, θ {:.2}°) ± ({} mm, {} mm, \
         {:.2}°): {} configurations capture that box, the widest with margin {:.4} mm",
        p.base_face,
        p.x,
        p.y,
        p.theta.to_degrees(),
        observed.dx,
        observed.dy,
        observed.dtheta.to_degrees(),
        captures.configs.len(),
        captures.configs.first().map_or(f64::NAN, |c| c.margin)
    );
    let start = Instant::now();
    let ask = |client: &mut PlannerClient, robust: bool| {
        client
            .plan_from(
                WireStart::Observed(observed),
                Goal::Config(to),
                None,
                robust,
            )
            .with_context(|| format!("asking the server for a plan from the box to {to}"))
    };
    let reply = ask(&mut client, true)?;
    let plan_time = start.elapsed();
    let plain = ask(&mut client, false)?;
    drop(client);
    let least = |r: &planner_server::client::PlanReply| {
        r.configs
            .iter()
            .map(|s| s.margin)
            .fold(f64::INFINITY, f64::min)
    };
    let path_ids = reply.path();
    let capture_id = path_ids.first().copied().unwrap_or(near);
    outln!(
        "      robust plan: capture by {capture_id} (box margin {:.4} mm), then {} steps to \
         {to}; least margin {:.4} mm (a plain shortest plan keeps {:.4} mm)",
        reply.configs.first().map_or(f64::NAN, |c| c.margin),
        reply.num_steps(),
        least(&reply),
        least(&plain)
    );
    times.push((
        "captures (server round trip)".into(),
        capture_time,
        format!("{} configurations", captures.configs.len()),
    ));
    times.push((
        "robust plan (server round trip)".into(),
        plan_time,
        format!(
            "{} steps after the capture, robustness {:.4} mm",
            reply.num_steps(),
            least(&reply)
        ),
    ));
    let path: Vec<(u32, ConfigRecord)> = path_ids
        .iter()
        .map(|&id| {
            graph
                .config(id)
                .map(|c| (id, *c))
                .with_context(|| format!("the plan names configuration {id}, not in the graph"))
        })
        .collect::<Result<_>>()?;
    check("planning")?;

    // 4. The pictures.
    outln!("[4/5] drawing");
    let start = Instant::now();
    let captured = reply.configs.first().map(|s| s.margin).unwrap_or(f64::NAN);
    let pictures = draw(&graph, &path, (&observed, captured), dir)?;
    times.push((
        "render pictures".into(),
        start.elapsed(),
        format!("{} SVG files", pictures.len()),
    ));
    check("drawing")?;

    // 5. Execution on the simulated controller.
    if args.no_execute {
        outln!("[5/5] execution skipped (--no-execute)");
    } else {
        let truth = true_pose(&observed);
        outln!(
            "[5/5] executing on the simulated controller, the object truly at (x {:.3}, y {:.3}, \
             θ {:.2}°), inside the box but off its centre: capture, then the robust plan",
            truth.x,
            truth.y,
            truth.theta.to_degrees()
        );
        let start = Instant::now();
        let controller = format!("{service}/controller");
        let sim = services::simulator(
            &graph,
            controller.clone(),
            args.time_scale,
            dir.join("simulator.log"),
            Some(truth),
        )?;
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, sim.stop_flag())
                .context("cannot install signal handler")?;
        }
        // The goal goes to an executor, as a cell controller sends it: it plans through
        // the server, captures the object, runs the plan and reports its progress.
        let exec_name = format!("{service}/executor");
        let executor = services::executor(
            exec_name.clone(),
            service.clone(),
            controller,
            graph_path.clone(),
            ExecOptions {
                ack_timeout: Duration::from_millis(1000),
                heartbeat_timeout: Duration::from_millis(500),
                connect_timeout: Duration::from_secs(5),
                ..ExecOptions::default()
            },
        )?;
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, executor.stop_flag())
                .context("cannot install signal handler")?;
        }
        // Subscribed before the goal is sent, so that none of its messages is missed.
        let mut watch =
            ProgressWatch::open(&exec_name).context("cannot watch the demo's executor")?;
        let mut exec_client = ExecutorClient::connect(&exec_name, Duration::from_secs(5))
            .context("cannot reach the demo's executor")?;
        let mut goal = ExecRequest::new(RequestKind::Submit);
        goal.start_kind = StartKind::Observed as u32;
        goal.observed_base_face = observed.pose.base_face;
        goal.observed_x = observed.pose.x;
        goal.observed_y = observed.pose.y;
        goal.observed_theta = observed.pose.theta;
        goal.observed_dx = observed.dx;
        goal.observed_dy = observed.dy;
        goal.observed_dtheta = observed.dtheta;
        goal.goal_kind = GoalKind::Config as u32;
        goal.goal = to;
        goal.flags = request_flags::ROBUST;
        let steps = reply.num_steps();
        let accepted = exec_client
            .request(goal)
            .context("submitting the goal to the executor")?;
        if accepted.status != ReplyStatus::Ok as u32 {
            bail!(
                "the executor refused the goal: {}",
                ReplyStatus::from_u32(accepted.status).map_or("?", ReplyStatus::name)
            );
        }
        outln!(
            "  goal {} accepted by the executor `{exec_name}`",
            accepted.goal_id
        );
        let mut ran = Vec::new();
        let mut messages = 0usize;
        let finished = loop {
            check("the execution")?;
            let Some(p) = watch
                .next(Duration::from_millis(100))
                .context("watching the executor's progress")?
            else {
                continue;
            };
            if p.goal_id != accepted.goal_id {
                continue;
            }
            messages += 1;
            match ProgressKind::from_u32(p.kind) {
                Some(ProgressKind::CaptureStarted) => outln!(
                    "  capture by configuration {}: jaw open, pins out, jaw closing ...",
                    p.to_config
                ),
                Some(ProgressKind::Captured) => {
                    outln!(
                        "  capture: done, the object held at configuration {}'s pose",
                        p.to_config
                    );
                    ran.push(p.to_config);
                }
                Some(ProgressKind::StepStarted) => outln!(
                    "  step {}/{}: {} -> {} ...",
                    p.step,
                    p.steps,
                    p.from_config,
                    p.to_config
                ),
                Some(ProgressKind::StepDone) => {
                    outln!("  step {}/{}: done", p.step, p.steps);
                    ran.push(p.to_config);
                }
                Some(ProgressKind::Finished) => break p,
                _ => {}
            }
        };
        executor.stop()?;
        sim.stop()?;
        check("the execution")?;
        if Outcome::from_u32(finished.outcome) != Some(Outcome::Succeeded) {
            bail!(
                "the goal ended {} ({}) at step {} phase {}: {}; see the simulator's log {}",
                Outcome::from_u32(finished.outcome).map_or("?", Outcome::name),
                Reason::from_u32(finished.reason).map_or("no reason", Reason::name),
                finished.step,
                finished.phase,
                finished.text().unwrap_or(""),
                dir.join("simulator.log").display()
            );
        }
        if ran != path_ids {
            bail!("the executor ran {ran:?}, not the plan the demo asked for {path_ids:?}");
        }
        outln!(
            "success: the executor reports the object at configuration {to} ({messages} \
             progress messages)"
        );
        times.push((
            "execute (executor + simulator)".into(),
            start.elapsed(),
            format!("capture + {steps} steps, success"),
        ));
    }
    server.stop()?;

    outln!();
    outln!("{:<30} {:>10}  notes", "stage", "time");
    for (stage, t, note) in &times {
        outln!("{stage:<30} {:>10}  {note}", duration(*t));
    }
    outln!("{:<30} {:>10}", "total", duration(total.elapsed()));
    outln!();
    outln!("pictures (SVG; e.g. `rsvg-convert FILE.svg -o FILE.png` for PNG):");
    for (what, p) in &pictures {
        outln!("  {what:<28} {}", p.display());
    }
    Ok(())
}

/// Box sizes the demo tries, widest first: half-widths in x and y (mm) and θ (radians).
const BOX_SIZES: [(f64, f64); 5] = [
    (0.5, 0.02),
    (0.3, 0.01),
    (0.2, 0.005),
    (0.1, 0.002),
    (0.0, 0.0),
];

/// Where the camera sees the object dropped near `near`'s pose: off that pose by a fifth
/// of a millimetre and a tenth of a degree (the drop is not exact), within the widest box
/// of [`BOX_SIZES`] that some configuration captures; the box and its captures.
fn observed_box(
    client: &mut PlannerClient,
    near: &ConfigRecord,
) -> Result<(PoseBox, planner_server::client::PlanReply)> {
    let centre = Pose {
        base_face: near.base_face,
        x: near.x + 0.15,
        y: near.y - 0.1,
        theta: near.theta + 0.1f64.to_radians(),
    };
    for (d, dt) in BOX_SIZES {
        let observed = PoseBox {
            pose: centre,
            dx: d,
            dy: d,
            dtheta: dt,
        };
        let captures = client
            .captures(observed)
            .context("asking the server for the captures of the observed box")?;
        if !captures.configs.is_empty() {
            return Ok((observed, captures));
        }
    }
    bail!("no configuration captures even the exact pose near the start configuration")
}

/// The object's true pose inside `b`: most of the way to one corner, so that the capture
/// has something to correct.
fn true_pose(b: &PoseBox) -> Pose {
    Pose {
        x: b.pose.x + 0.8 * b.dx,
        y: b.pose.y - 0.7 * b.dy,
        theta: b.pose.theta + 0.9 * b.dtheta,
        ..b.pose
    }
}

/// Draws the demo's pictures into `dir`: (what, path) of each; `capture` is the observed
/// box and its margin for the plan's first configuration, which captures it.
fn draw(
    graph: &Graph,
    path: &[(u32, ConfigRecord)],
    capture: (&PoseBox, f64),
    dir: &Path,
) -> Result<Vec<(String, PathBuf)>> {
    let scene = Scene::from_meta(graph.meta()).context("rebuilding the object from the graph")?;
    let (Some(&(from, start)), Some(&(to, goal))) = (path.first(), path.last()) else {
        bail!("the plan is empty");
    };
    let mut out = Vec::new();
    let mut put = |what: String, name: String, svg: String| -> Result<()> {
        let p = dir.join(name);
        super::render::write_svg(&p, &svg)?;
        out.push((what, p));
        Ok(())
    };
    put(
        format!("capture by {from}"),
        "capture.svg".into(),
        render::capture_svg(&scene, from, &start, capture.0, capture.1)?,
    )?;
    put(
        format!("plan {from} → {to}"),
        "plan.svg".into(),
        render::plan_svg(&scene, path, 4)?,
    )?;
    put(
        format!("start configuration {from}"),
        format!("config-{from}.svg"),
        render::config_svg(&scene, from, &start)?,
    )?;
    put(
        format!("goal configuration {to}"),
        format!("config-{to}.svg"),
        render::config_svg(&scene, to, &goal)?,
    )?;
    put(
        format!("ICS region of {to}"),
        format!("ics-{to}.svg"),
        render::ics_svg(&scene, to, &goal, render::DEFAULT_SLICES)?,
    )?;
    put(
        "the graph at a glance".into(),
        "graph.svg".into(),
        render::graph_svg(&render::GraphSummary::of(graph)),
    )?;
    Ok(out)
}

/// Whether `path` is a graph file built from the bundled object and gripper.
fn bundled_graph_is(path: &Path) -> bool {
    let Ok(g) = Graph::open(path) else {
        return false;
    };
    let meta = g.meta();
    meta.object == planner_core::graph_file::ObjectMeta::of(&Polyhedron::bundled())
        && meta.gripper == Gripper::bundled()
}

// ---------------------------------------------------------------------------------------
// Progress
// ---------------------------------------------------------------------------------------

/// A progress bar per stage of the graph build, on stderr, after a spinner for the
/// enumeration (which reports no progress of its own).
struct Bars {
    bar: Mutex<Option<ProgressBar>>,
}

impl Bars {
    fn new() -> Bars {
        let spinner = ProgressBar::new_spinner();
        spinner.set_style(
            ProgressStyle::with_template("      {spinner} {msg} ({elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_spinner()),
        );
        spinner.set_message("enumerating configurations and their critical jaw separations");
        spinner.enable_steady_tick(Duration::from_millis(120));
        Bars {
            bar: Mutex::new(Some(spinner)),
        }
    }
}

impl Drop for Bars {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Progress for Bars {
    fn start(&self, stage: &str, total: u64) {
        self.finish();
        let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template("      {msg:<20} [{bar:40}] {pos}/{len} ({elapsed})")
                .unwrap_or_else(|_| ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar.set_message(stage.to_string());
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }

    fn advance(&self, n: u64) {
        if let Ok(b) = self.bar.lock() {
            if let Some(bar) = b.as_ref() {
                bar.inc(n);
            }
        }
    }

    fn set_total(&self, total: u64) {
        if let Ok(b) = self.bar.lock() {
            if let Some(bar) = b.as_ref() {
                bar.set_length(total);
            }
        }
    }

    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock() {
            if let Some(bar) = b.take() {
                bar.finish_and_clear();
            }
        }
    }
}
