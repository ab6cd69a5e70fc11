//! `planner demo`: the whole pipeline on the bundled tetrahedron and 5×5 gripper, as the
//! first command a newcomer runs.
//!
//! Stages, each timed and reported at the end:
//!
//! 1. build the transition graph (enumeration, δ*, edges by 3D dominance) and write it to
//!    `DIR/default.graph`;
//! 2. start `planner serve` on it as a child process and wait until it answers;
//! 3. pick two configurations far apart (the rule is [`pick_pair`]'s) and ask the server
//!    for the plan;
//! 4. draw the plan, both ends, the goal's ICS region and the graph into `DIR/*.svg`;
//! 5. execute the plan through the bridge on the simulated controller (child processes
//!    `gripper-bridge sim` and `gripper-bridge run`).
//!
//! The pictures come before the execution so that they exist even when the bridge fails.
//! Every child is ended on the way out — on success, on failure and on Ctrl-C or SIGTERM
//! (a [`Children`] guard stops them in `Drop`), and, should the demo itself be killed,
//! by the kernel (`PR_SET_PDEATHSIG`).

use std::collections::VecDeque;
use std::fs::File;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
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

use crate::client::PlannerClient;
use crate::render::{self, Scene};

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

/// How long the server may take to answer its first request.
const SERVER_READY: Duration = Duration::from_secs(30);

/// How long a child has to exit after SIGTERM before it is killed.
const GRACE: Duration = Duration::from_secs(3);

/// Runs `planner demo`.
pub fn run(args: &DemoArgs) -> Result<()> {
    crate::transport::quiet_ipc_logs();
    let total = Instant::now();
    let interrupted = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while the first is being handled ends the demo at once (the
        // children then still go, by PR_SET_PDEATHSIG).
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
    let bridge = bridge_binary()?;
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
        println!("[1/5] reusing {}", graph_path.display());
        times.push(("graph (reused)".into(), start.elapsed(), String::new()));
    } else {
        println!("[1/5] building the graph for the bundled tetrahedron on the 5×5 gripper");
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
    println!(
        "      {} configurations, {} edges -> {}",
        graph.num_configs(),
        graph.num_edges(),
        graph_path.display()
    );
    check("the graph build")?;

    let children = Children::new(dir);

    // 2. The server.
    println!("[2/5] starting the planner server on service `{service}`");
    let start = Instant::now();
    let planner = std::env::current_exe().context("cannot find the planner's own executable")?;
    let mut cmd = Command::new(&planner);
    cmd.arg("serve")
        .arg("--graph")
        .arg(&graph_path)
        .arg("--service")
        .arg(&service);
    let server_pid = children.spawn("server", cmd)?;
    let mut client = wait_for_server(&service, &children, server_pid, &interrupted)?;
    let info = client.info().context("asking the server for its facts")?;
    if info.graph_hash != graph.graph_hash() {
        bail!(
            "the server on `{service}` serves another graph ({:016x}, expected {:016x})",
            info.graph_hash,
            graph.graph_hash()
        );
    }
    times.push((
        "start server".into(),
        start.elapsed(),
        format!("pid {server_pid}, ready"),
    ));
    check("the server start")?;

    // 3. The plan.
    let (from, to, steps) = pick_pair(&graph, args.max_steps)
        .context("the graph has no two configurations joined by a plan")?;
    let cap = if steps == args.max_steps {
        " (the --max-steps cap)"
    } else {
        ""
    };
    println!(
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
    println!("[4/5] drawing");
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
        println!("[5/5] execution skipped (--no-execute)");
    } else {
        println!("[5/5] executing the plan through the bridge on the simulated controller");
        let bridge = bridge.as_deref().with_context(missing_bridge)?;
        let start = Instant::now();
        let controller = format!("{service}/controller");
        let mut sim = Command::new(bridge);
        sim.args(sim_args(&graph_path, &controller, args.time_scale));
        let sim_pid = children.spawn("simulator", sim)?;
        let mut run = Command::new(bridge);
        run.args(run_args(from, to, &service, &controller, &graph_path));
        let run_pid = children.spawn_inherit("bridge", run)?;
        let status = children.wait(run_pid, &interrupted, None)?;
        if !status.success() {
            bail!(
                "the bridge failed ({status}); see its output above and the simulator's log {}",
                children.log_path("simulator").display()
            );
        }
        children.stop(sim_pid);
        times.push((
            "execute (bridge + simulator)".into(),
            start.elapsed(),
            format!("{} steps, success", reply.num_steps()),
        ));
    }
    children.stop(server_pid);
    drop(children);

    println!();
    println!("{:<30} {:>10}  notes", "stage", "time");
    for (stage, t, note) in &times {
        println!("{stage:<30} {:>10}  {note}", duration(*t));
    }
    println!("{:<30} {:>10}", "total", duration(total.elapsed()));
    println!();
    println!("pictures (SVG; e.g. `rsvg-convert FILE.svg -o FILE.png` for PNG):");
    for (what, p) in &pictures {
        println!("  {what:<28} {}", p.display());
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
        crate::cli_render::write_svg(&p, &svg)?;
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

/// The demo's pair of configurations, and the steps between them.
///
/// The rule: take the largest strongly connected component (ties: the smallest SCC id),
/// its member with the smallest id as the start, run a breadth-first search from it within
/// the component, and take as the goal the member farthest from it without going over
/// `max_steps` (ties: the smallest id). Inside one SCC a plan exists both ways, so the pair
/// is always plannable; the cap keeps the execution short.
pub fn pick_pair(g: &Graph, max_steps: u32) -> Option<(u32, u32, u32)> {
    let n = g.num_configs() as u32;
    let mut size = std::collections::BTreeMap::<u32, usize>::new();
    for i in 0..n {
        *size.entry(g.scc(i)?).or_default() += 1;
    }
    let (&scc, _) = size.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0)))?;
    let start = (0..n).find(|&i| g.scc(i) == Some(scc))?;
    let mut dist = vec![u32::MAX; n as usize];
    dist[start as usize] = 0;
    let mut queue = VecDeque::from([start]);
    let mut best = (0u32, start);
    while let Some(u) = queue.pop_front() {
        let d = dist[u as usize];
        if d > best.0 || (d == best.0 && u < best.1 && d > 0) {
            best = (d, u);
        }
        if d >= max_steps {
            continue;
        }
        for &v in g.successors(u) {
            if g.scc(v) == Some(scc) && dist[v as usize] == u32::MAX {
                dist[v as usize] = d + 1;
                queue.push_back(v);
            }
        }
    }
    (best.0 > 0).then_some((start, best.1, best.0))
}

/// Whether `path` is a graph file built from the bundled object and gripper.
fn bundled_graph_is(path: &Path) -> bool {
    let Ok(g) = Graph::open(path) else {
        return false;
    };
    let meta = g.meta();
    meta.object == planner_core::pipeline::object_meta(&Polyhedron::bundled())
        && meta.gripper == Gripper::bundled()
}

/// Waits until the server on `service` answers, failing early if it exits.
fn wait_for_server(
    service: &str,
    children: &Children,
    pid: u32,
    interrupted: &AtomicBool,
) -> Result<PlannerClient> {
    let start = Instant::now();
    loop {
        if interrupted.load(Ordering::SeqCst) {
            bail!("interrupted while the server was starting");
        }
        if let Some(status) = children.exited(pid) {
            bail!(
                "the planner server exited during start-up ({status}); its log: {}",
                children.log_path("server").display()
            );
        }
        match PlannerClient::connect(service, Duration::from_millis(500)) {
            Ok(c) => return Ok(c),
            Err(e) if start.elapsed() > SERVER_READY => {
                return Err(e).with_context(|| {
                    format!("the planner server did not come up within {SERVER_READY:?}")
                })
            }
            Err(_) => {}
        }
    }
}

/// The gripper bridge binary: `GRIPPER_BRIDGE_BIN`, or `gripper-bridge` next to this
/// executable (cargo puts both in `target/<profile>/`). `None` when it is not there, so
/// that the demo can build, serve and draw before failing with [`missing_bridge`].
fn bridge_binary() -> Result<Option<PathBuf>> {
    if let Some(p) = std::env::var_os("GRIPPER_BRIDGE_BIN") {
        return Ok(Some(PathBuf::from(p)).filter(|p| p.is_file()));
    }
    let exe = std::env::current_exe().context("cannot find the planner's own executable")?;
    Ok(exe
        .parent()
        .map(|d| d.join("gripper-bridge"))
        .filter(|p| p.is_file()))
}

fn missing_bridge() -> String {
    let here = std::env::current_exe()
        .ok()
        .and_then(|e| e.parent().map(Path::to_path_buf))
        .map_or_else(
            || "the planner's directory".to_string(),
            |d| d.display().to_string(),
        );
    format!(
        "the gripper bridge is not built: no `gripper-bridge` in {here}. Build it with \
         `cargo build --release -p gripper-bridge` (or set GRIPPER_BRIDGE_BIN), or pass \
         --no-execute to stop after the pictures"
    )
}

/// `gripper-bridge sim` for the demo: the simulated controller of the graph's gripper and
/// object, moving `time_scale` real seconds per nominal second.
fn sim_args(graph: &Path, controller: &str, time_scale: f64) -> Vec<std::ffi::OsString> {
    vec![
        "sim".into(),
        "--graph".into(),
        graph.into(),
        "--controller".into(),
        controller.into(),
        "--time-scale".into(),
        time_scale.to_string().into(),
    ]
}

/// `gripper-bridge run` for the demo: the plan from `from` to `to`, asked of the demo's
/// server, executed on the demo's simulator with the object placed at the start first.
fn run_args(
    from: u32,
    to: u32,
    service: &str,
    controller: &str,
    graph: &Path,
) -> Vec<std::ffi::OsString> {
    vec![
        "run".into(),
        "--from".into(),
        from.to_string().into(),
        "--to".into(),
        to.to_string().into(),
        "--service".into(),
        service.into(),
        "--controller".into(),
        controller.into(),
        "--graph".into(),
        graph.into(),
        "--place".into(),
    ]
}

// ---------------------------------------------------------------------------------------
// Children
// ---------------------------------------------------------------------------------------

/// The processes the demo started. Dropping it stops every one still running (SIGTERM,
/// then SIGKILL after a grace period) and reaps it, so that no path out of the demo —
/// error, panic, signal — leaves a process behind.
pub struct Children {
    dir: PathBuf,
    list: Mutex<Vec<(String, Child)>>,
}

impl Children {
    /// A guard whose children log to `dir/<name>.log`.
    pub fn new(dir: &Path) -> Children {
        Children {
            dir: dir.to_path_buf(),
            list: Mutex::new(Vec::new()),
        }
    }

    /// Where child `name`'s output goes.
    pub fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.log"))
    }

    /// Starts `cmd` with its output in its log file; returns its pid.
    pub fn spawn(&self, name: &str, mut cmd: Command) -> Result<u32> {
        let log = File::create(self.log_path(name))
            .with_context(|| format!("creating {}", self.log_path(name).display()))?;
        let err = log.try_clone().context("duplicating a log file handle")?;
        cmd.stdin(Stdio::null()).stdout(log).stderr(err);
        self.start(name, cmd)
    }

    /// Starts `cmd` with the demo's own stdout and stderr (the bridge's progress is part of
    /// the demo's output); returns its pid.
    pub fn spawn_inherit(&self, name: &str, mut cmd: Command) -> Result<u32> {
        cmd.stdin(Stdio::null());
        self.start(name, cmd)
    }

    fn start(&self, name: &str, mut cmd: Command) -> Result<u32> {
        // SAFETY: the closure runs in the forked child before exec and only calls prctl,
        // which is async-signal-safe; it allocates nothing and takes no lock.
        unsafe {
            cmd.pre_exec(|| {
                // If the demo dies without cleaning up (SIGKILL), the kernel sends the
                // child SIGTERM.
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .with_context(|| format!("starting the {name} ({:?})", cmd.get_program()))?;
        let pid = child.id();
        self.lock().push((name.to_string(), child));
        Ok(pid)
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(String, Child)>> {
        self.list.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The exit status of child `pid` if it has exited (it is then reaped and forgotten).
    pub fn exited(&self, pid: u32) -> Option<ExitStatus> {
        let mut list = self.lock();
        let i = list.iter().position(|(_, c)| c.id() == pid)?;
        match list[i].1.try_wait() {
            Ok(Some(status)) => {
                list.remove(i);
                Some(status)
            }
            _ => None,
        }
    }

    /// Waits for child `pid` to exit, up to `timeout`; gives up when `interrupted` is set.
    pub fn wait(
        &self,
        pid: u32,
        interrupted: &AtomicBool,
        timeout: Option<Duration>,
    ) -> Result<ExitStatus> {
        let start = Instant::now();
        loop {
            // The signal first: Ctrl-C in a terminal reaches the children too, and a child
            // dying of it is the interruption, not a failure of its own.
            if interrupted.load(Ordering::SeqCst) {
                bail!("interrupted");
            }
            if let Some(status) = self.exited(pid) {
                return Ok(status);
            }
            if timeout.is_some_and(|t| start.elapsed() > t) {
                bail!("child {pid} did not finish within {timeout:?}");
            }
            if !self.lock().iter().any(|(_, c)| c.id() == pid) {
                bail!("no child {pid}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Stops child `pid`: SIGTERM (so that it can remove its IPC resources), SIGKILL after
    /// the grace period, and reaps it.
    pub fn stop(&self, pid: u32) {
        let mut list = self.lock();
        if let Some(i) = list.iter().position(|(_, c)| c.id() == pid) {
            let one = vec![list.remove(i)];
            drop(list);
            terminate(one);
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        // The most recently started first: the bridge before the simulator and the server
        // it talks to.
        let mut list = std::mem::take(&mut *self.lock());
        list.reverse();
        terminate(list);
    }
}

/// SIGTERM to each, one grace period for all, then SIGKILL to those still running; every
/// child is reaped. Children that needed SIGKILL are named on stderr: they may have left
/// IPC resources behind.
fn terminate(mut children: Vec<(String, Child)>) {
    children.retain_mut(|(_, c)| !matches!(c.try_wait(), Ok(Some(_))));
    for (_, child) in &children {
        if let Ok(pid) = libc::pid_t::try_from(child.id()) {
            // SAFETY: kill(2) with the pid of our own unreaped child, which cannot have
            // been reused by another process while we have not waited for it.
            unsafe {
                libc::kill(pid, libc::SIGTERM);
            }
        }
    }
    let start = Instant::now();
    while !children.is_empty() && start.elapsed() < GRACE {
        children.retain_mut(|(_, c)| !matches!(c.try_wait(), Ok(Some(_))));
        std::thread::sleep(Duration::from_millis(20));
    }
    for (name, mut child) in children {
        eprintln!(
            "planner demo: the {name} (pid {}) did not stop within {GRACE:?} of SIGTERM; killed",
            child.id()
        );
        let _ = child.kill();
        let _ = child.wait();
    }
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
