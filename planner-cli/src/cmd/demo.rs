//! `planner demo`: the whole pipeline on the bundled tetrahedron and 5×5 gripper, as the
//! first command a newcomer runs.
//!
//! Stages, each timed and reported at the end:
//!
//! 1. build the transition graph (enumeration, δ*, edges by 3D dominance) and write it to
//!    `DIR/default.graph`;
//! 2. start the planner server on it (on a thread of this process, over iceoryx2 as
//!    `planner serve` would) and wait until it answers;
//! 3. pick two configurations far apart (the rule is [`planner_core::search::far_pair`]'s)
//!    and ask the server for the plan;
//! 4. draw the plan, both ends, the goal's ICS region and the graph into `DIR/*.svg`;
//! 5. execute the plan through the bridge on the simulated controller (the simulator on a
//!    thread, as `gripper-bridge sim` would serve it; the bridge's run as
//!    `gripper-bridge run` does it).
//!
//! The pictures come before the execution so that they exist even when the bridge fails.
//! The server and the simulator stop on the way out, on success and on failure (their
//! guards stop them in `Drop`); Ctrl-C or SIGTERM stops the simulator, which ends a run in
//! progress as a lost controller.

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
use schemas::ipc::Goal;
use schemas::ConfigRecord;

use gripper_bridge::run::{event_line, Progress as RunProgress, RunOptions, Start};
use planner_render::{self as render, Scene};
use planner_server::client::PlannerClient;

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

    // 3. The plan.
    let (from, to, steps) = planner_core::search::far_pair(&graph, args.max_steps)
        .context("the graph has no two configurations joined by a plan")?;
    let cap = if steps == args.max_steps {
        " (the --max-steps cap)"
    } else {
        ""
    };
    outln!(
        "[3/5] planning {from} → {to}: {steps} steps{cap}, the farthest from the first \
         configuration of the largest strongly connected component"
    );
    let start = Instant::now();
    let reply = client
        .plan(from, Goal::Config(to), None)
        .with_context(|| format!("asking the server for a plan {from} → {to}"))?;
    let plan_time = start.elapsed();
    drop(client);
    let path_ids = reply.path();
    times.push((
        "plan (server round trip)".into(),
        plan_time,
        format!("{} steps", reply.num_steps()),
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
    let pictures = draw(&graph, &path, dir)?;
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
        outln!("[5/5] executing the plan through the bridge on the simulated controller");
        let start = Instant::now();
        let controller = format!("{service}/controller");
        let sim = services::simulator(
            &graph,
            controller.clone(),
            args.time_scale,
            dir.join("simulator.log"),
        )?;
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, sim.stop_flag())
                .context("cannot install signal handler")?;
        }
        let opts = RunOptions {
            service: service.clone(),
            controller,
            graph: Some(graph_path.clone()),
            state_file: None,
            place: true,
            ack_timeout: Duration::from_millis(1000),
            heartbeat_timeout: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(5),
            cancel: None,
        };
        let total = reply.num_steps();
        let outcome = gripper_bridge::run::run(
            &Start::Plan {
                from,
                to,
                completed: 0,
            },
            &opts,
            &mut |p| {
                if let Some(line) = match p {
                    RunProgress::Event(e) => event_line(e, total),
                    RunProgress::Planned { .. } => None,
                } {
                    outln!("{line}");
                }
            },
        )
        .context("the bridge could not run the plan")?;
        sim.stop()?;
        check("the execution")?;
        if let Some(f) = &outcome.report.failure {
            bail!(
                "the run failed at step {} of {}: {}; see the simulator's log {}",
                f.step,
                total,
                f.fault,
                dir.join("simulator.log").display()
            );
        }
        if let Some(err) = outcome.report.final_pose_error {
            outln!(
                "success: the object is at configuration {to}'s pose (error {err:.2e}, \
                 tolerance {:.2e})",
                outcome.report.pose_tolerance
            );
        }
        times.push((
            "execute (bridge + simulator)".into(),
            start.elapsed(),
            format!("{total} steps, success"),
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

/// A duration for the stage table: microseconds below a millisecond, milliseconds below a
/// second, else seconds.
fn duration(t: Duration) -> String {
    let s = t.as_secs_f64();
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.1} ms", s * 1e3)
    } else {
        format!("{s:.2} s")
    }
}

/// Draws the demo's pictures into `dir`: (what, path) of each.
fn draw(graph: &Graph, path: &[(u32, ConfigRecord)], dir: &Path) -> Result<Vec<(String, PathBuf)>> {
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

    fn finish(&self) {
        if let Ok(mut b) = self.bar.lock() {
            if let Some(bar) = b.take() {
                bar.finish_and_clear();
            }
        }
    }
}
