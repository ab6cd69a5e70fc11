//! End-to-end tests of the gripper bridge: the planner server, the bridge and the
//! simulated controller as three real processes talking over iceoryx2.
//!
//! `planner` and `gripper-bridge` are found as the crate docs say;
//! `cargo test --profile ci --workspace --test e2e -- bridge::` runs these alone.
//!
//! The default graph (bundled tetrahedron, bundled 5x5 gripper) is the file
//! `planner build --no-labels` writes, cached across runs ([`e2e_tests::default_graph`]):
//! the server plans on it by search, the same plans as with labels. Every test uses its
//! own service and controller names, kills every process it started on the way out (also
//! on panic: [`Proc`] kills in `Drop`), and the tests run one at a time.

use std::collections::VecDeque;
use std::io::Read;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use e2e_tests::serial;
use planner_core::graph_file::Graph;
use planner_core::pose;
use planner_core::Polyhedron;
use planner_server::client::PlannerClient;
use serde_json::Value;

// ---------------------------------------------------------------------------------------
// Harness
// ---------------------------------------------------------------------------------------

/// A child process, killed (SIGKILL) and reaped when dropped; a planner server's doorbell
/// is removed after it.
pub(crate) struct Proc {
    pub(crate) child: Option<Child>,
    pub(crate) stderr_path: PathBuf,
    served: Option<String>,
}

impl Proc {
    pub(crate) fn spawn(program: &Path, args: &[String], dir: &Path, tag: &str) -> Proc {
        let stderr_path = dir.join(format!("{tag}.stderr"));
        let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|e| panic!("spawn {}: {e}", program.display()));
        Proc {
            child: Some(child),
            stderr_path,
            served: e2e_tests::served_service(args),
        }
    }

    pub(crate) fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }

    pub(crate) fn try_exit(&mut self) -> Option<ExitStatus> {
        let status = self.child.as_mut()?.try_wait().ok()??;
        Some(status)
    }

    /// Waits for exit; returns the status and stdout. Panics (killing it) on timeout.
    pub(crate) fn finish(mut self, timeout: Duration) -> (ExitStatus, String) {
        let start = Instant::now();
        loop {
            if let Some(status) = self.try_exit() {
                let mut out = String::new();
                if let Some(mut s) = self.child.as_mut().and_then(|c| c.stdout.take()) {
                    let _ = s.read_to_string(&mut out);
                }
                self.child = None;
                return (status, out);
            }
            assert!(
                start.elapsed() < timeout,
                "process did not finish within {timeout:?}: {}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    pub(crate) fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(s) = self.try_exit() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        if let Some(service) = &self.served {
            e2e_tests::remove_doorbell(service);
        }
    }
}

/// The default graph file and graph (see [`e2e_tests::default_graph`]).
pub(crate) fn default_graph() -> &'static e2e_tests::DefaultGraph {
    e2e_tests::default_graph()
}

/// The bundled tetrahedron's size: the scale of pose errors.
fn object_size() -> f64 {
    Polyhedron::bundled().size()
}

/// One test's processes and names.
pub(crate) struct Rig {
    pub(crate) dir: tempfile::TempDir,
    pub(crate) service: String,
    pub(crate) controller: String,
    _server: Proc,
    sims: usize,
}

impl Rig {
    pub(crate) fn new(tag: &str) -> Rig {
        let g = default_graph();
        let dir = tempfile::tempdir().expect("temp dir");
        let service = unique(&format!("{tag}/plan"));
        let controller = unique(&format!("{tag}/ctl"));
        let args = vec![
            "serve".to_string(),
            "--graph".into(),
            g.path.display().to_string(),
            "--service".into(),
            service.clone(),
        ];
        let mut server = Proc::spawn(&bin("planner", "PLANNER_BIN"), &args, dir.path(), "server");
        let start = Instant::now();
        loop {
            if let Ok(mut c) = PlannerClient::connect(&service, Duration::from_millis(200)) {
                if c.info().is_ok() {
                    break;
                }
            }
            if let Some(s) = server.try_exit() {
                panic!("server exited early ({s}): {}", server.stderr());
            }
            assert!(
                start.elapsed() < Duration::from_secs(20),
                "server did not come up"
            );
        }
        Rig {
            dir,
            service,
            controller,
            _server: server,
            sims: 0,
        }
    }

    fn log_path(&self, n: usize) -> PathBuf {
        self.dir.path().join(format!("sim-{n}.log"))
    }

    /// Starts a simulator with `faults`; returns it and its log file.
    fn sim(&mut self, faults: &[&str]) -> (Proc, PathBuf) {
        self.sim_scaled(faults, 0.0)
    }

    /// Starts a simulator with `faults` that plays motions at `time_scale`.
    pub(crate) fn sim_scaled(&mut self, faults: &[&str], time_scale: f64) -> (Proc, PathBuf) {
        self.sim_with(faults, time_scale, &[])
    }

    /// Starts a simulator with `faults`, at `time_scale`, with `extra` arguments.
    fn sim_with(&mut self, faults: &[&str], time_scale: f64, extra: &[String]) -> (Proc, PathBuf) {
        self.sims += 1;
        let log = self.log_path(self.sims);
        let mut args = vec![
            "sim".to_string(),
            "--graph".into(),
            default_graph().path.display().to_string(),
            "--controller".into(),
            self.controller.clone(),
            "--log".into(),
            log.display().to_string(),
            "--time-scale".into(),
            time_scale.to_string(),
        ];
        for f in faults {
            args.push("--fault".into());
            args.push(f.to_string());
        }
        args.extend_from_slice(extra);
        let mut p = Proc::spawn(
            &bin("gripper-bridge", "GRIPPER_BRIDGE_BIN"),
            &args,
            self.dir.path(),
            &format!("sim-{}", self.sims),
        );
        let start = Instant::now();
        while !p.stderr().contains("ready") {
            if let Some(s) = p.try_exit() {
                panic!("sim exited early ({s}): {}", p.stderr());
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "sim did not come up"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        (p, log)
    }

    /// Runs the bridge to the end; returns its exit status and parsed JSON outcome.
    fn run(&self, extra: &[String]) -> (ExitStatus, Value, String) {
        self.start_run(extra).wait()
    }

    /// Starts the bridge.
    fn start_run(&self, extra: &[String]) -> BridgeRun {
        let mut args = vec![
            "run".to_string(),
            "--service".into(),
            self.service.clone(),
            "--controller".into(),
            self.controller.clone(),
            "--ack-timeout-ms".into(),
            "300".into(),
            "--heartbeat-timeout-ms".into(),
            "300".into(),
            "--json".into(),
        ];
        args.extend_from_slice(extra);
        BridgeRun(Proc::spawn(
            &bin("gripper-bridge", "GRIPPER_BRIDGE_BIN"),
            &args,
            self.dir.path(),
            "bridge",
        ))
    }
}

/// A running `gripper-bridge run`.
struct BridgeRun(Proc);

impl BridgeRun {
    /// Waits for the bridge; returns its exit status, JSON outcome and stderr.
    fn wait(self) -> (ExitStatus, Value, String) {
        let stderr_path = self.0.stderr_path.clone();
        let (status, out) = self.0.finish(Duration::from_secs(60));
        let stderr = std::fs::read_to_string(stderr_path).unwrap_or_default();
        let v: Value = serde_json::from_str(out.trim())
            .unwrap_or_else(|e| panic!("bridge output is not JSON ({e}): {out}\n{stderr}"));
        (status, v, stderr)
    }
}

fn ids(from: u32, to: u32) -> Vec<String> {
    vec![
        "--from".into(),
        from.to_string(),
        "--to".into(),
        to.to_string(),
    ]
}

/// The simulator's log: one JSON object per line.
pub(crate) fn read_log(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("log line is JSON"))
        .collect()
}

pub(crate) fn sched(v: &Value) -> u64 {
    v["schedule_seq"].as_u64().unwrap_or(u64::MAX)
}

pub(crate) const PLACE: u64 = u32::MAX as u64;

/// Schedule numbers of the distinct commands the simulator took in, in order: executed,
/// dropped, refused or crashed on (a repeat it recognised as such is not counted).
fn received(log: &[Value]) -> Vec<u64> {
    log.iter()
        .filter(|l| {
            matches!(
                l["action"].as_str(),
                Some("executing" | "dropped" | "refused" | "crash")
            )
        })
        .map(sched)
        .collect()
}

/// Schedule numbers the bridge reports having sent.
fn sent(out: &Value) -> Vec<u64> {
    out["report"]["sent"]
        .as_array()
        .map(|a| a.iter().map(sched).collect())
        .unwrap_or_default()
}

fn place_then(range: std::ops::RangeInclusive<u64>) -> Vec<u64> {
    std::iter::once(PLACE).chain(range).collect()
}

/// The pose error of the simulator's last logged pose from configuration `id`.
fn final_error(log: &[Value], id: u32) -> f64 {
    let g = default_graph();
    let c = g.graph.config(id).expect("config");
    let p = &log
        .iter()
        .rev()
        .find(|l| l["action"] == "done")
        .expect("a done line")["pose"];
    assert_eq!(p["base_face"].as_u64(), Some(c.base_face as u64));
    let (x, y, t) = (
        p["x"].as_f64().expect("x"),
        p["y"].as_f64().expect("y"),
        p["theta"].as_f64().expect("theta"),
    );
    let l = pose::lever(object_size());
    ((x - c.x).powi(2) + (y - c.y).powi(2) + (l * pose::wrap_angle(t - c.theta)).powi(2)).sqrt()
}

fn tolerance() -> f64 {
    1e-4 * object_size()
}

/// Distances from `from` by BFS over the successor lists.
pub(crate) fn bfs(g: &Graph, from: u32) -> Vec<u32> {
    let mut dist = vec![u32::MAX; g.num_configs()];
    let mut q = VecDeque::from([from]);
    dist[from as usize] = 0;
    while let Some(u) = q.pop_front() {
        for &w in g.successors(u) {
            if dist[w as usize] == u32::MAX {
                dist[w as usize] = dist[u as usize] + 1;
                q.push_back(w);
            }
        }
    }
    dist
}

/// A pair whose shortest plan has exactly `steps` steps (BFS from configuration 0 on).
pub(crate) fn pair_at(steps: u32) -> (u32, u32) {
    let g = &default_graph().graph;
    for from in 0..g.num_configs() as u32 {
        let d = bfs(g, from);
        if let Some(to) = d.iter().position(|&x| x == steps) {
            return (from, to as u32);
        }
    }
    panic!("no pair {steps} steps apart");
}

/// The longest plan of the default graph: 24 steps, from 2851 to 17412, found by a BFS
/// from every one of its 81,888 configurations
/// (`longest_plan_of_the_default_graph_is_24_steps`, ignored: 40-75 s on 2 cores).
const LONGEST: (u32, u32, usize) = (2851, 17412, 24);

// ---------------------------------------------------------------------------------------
// Plans that succeed
// ---------------------------------------------------------------------------------------

#[test]
fn plans_of_one_several_and_the_longest_step_run_to_success() {
    let _guard = serial();
    let g = &default_graph().graph;
    // The recorded longest plan is still what the graph gives (else recompute LONGEST).
    let d = bfs(g, LONGEST.0);
    assert_eq!(d[LONGEST.1 as usize] as usize, LONGEST.2);
    assert_eq!(
        d.iter().filter(|&&x| x != u32::MAX).max().copied(),
        Some(LONGEST.2 as u32)
    );

    let mut rig = Rig::new("success");
    let one = g.edges().next().expect("an edge");
    let several = pair_at(6);
    for (from, to, steps) in [
        (one.0, one.1, 1usize),
        (several.0, several.1, 6),
        (LONGEST.0, LONGEST.1, LONGEST.2),
    ] {
        let (sim, log) = rig.sim(&[]);
        let (status, out, stderr) = rig.run(&ids(from, to));
        assert!(status.success(), "{from} -> {to}: {status}\n{stderr}");
        assert_eq!(out["outcome"], "succeeded", "{stderr}");
        assert_eq!(out["report"]["total_steps"].as_u64(), Some(steps as u64));
        assert_eq!(
            out["report"]["completed_steps"].as_u64(),
            Some(steps as u64)
        );
        let log = read_log(&log);
        // The simulator's own final pose (not the bridge's report) is the goal's.
        let err = final_error(&log, to);
        assert!(
            err <= tolerance(),
            "{from} -> {to}: final pose error {err:e}"
        );
        let n = (steps * 5) as u64;
        assert_eq!(
            received(&log),
            place_then(0..=n - 1),
            "every command once, in order"
        );
        assert_eq!(sent(&out), place_then(0..=n - 1));
        assert_eq!(
            log.iter().filter(|l| l["action"] == "done").count() as u64,
            n + 1
        );
        // The progress display shows every step.
        assert!(
            stderr.contains(&format!("step {steps}/{steps}: done")),
            "{stderr}"
        );
        eprintln!(
            "{from} -> {to} ({steps} steps): final error {err:.2e}, request to first command {:.0} µs",
            out["request_to_first_command_us"].as_f64().unwrap_or(f64::NAN)
        );
        drop(sim);
    }
}

#[test]
#[ignore = "a BFS from each of the 81,888 configurations: 40-75 s on 2 cores"]
fn longest_plan_of_the_default_graph_is_24_steps() {
    let g = &default_graph().graph;
    let n = g.num_configs() as u32;
    let best = std::thread::scope(|s| {
        let workers: Vec<_> = (0..2u32)
            .map(|k| {
                s.spawn(move || {
                    let mut best = (0u32, u32::MAX);
                    let mut from = k;
                    while from < n {
                        let d = bfs(g, from);
                        let ecc = d
                            .iter()
                            .filter(|&&x| x != u32::MAX)
                            .max()
                            .copied()
                            .unwrap_or(0);
                        if ecc > best.0 || (ecc == best.0 && from < best.1) {
                            best = (ecc, from);
                        }
                        from += 2;
                    }
                    best
                })
            })
            .collect();
        workers
            .into_iter()
            .map(|w| w.join().expect("worker"))
            .max_by(|a, b| a.0.cmp(&b.0).then(b.1.cmp(&a.1)))
    })
    .expect("a result");
    assert_eq!(best, (LONGEST.2 as u32, LONGEST.0));
}

// ---------------------------------------------------------------------------------------
// Faults
// ---------------------------------------------------------------------------------------

/// The plan the fault tests run: 4 steps, 20 commands.
fn fault_plan() -> (u32, u32) {
    static P: OnceLock<(u32, u32)> = OnceLock::new();
    *P.get_or_init(|| pair_at(4))
}

/// Asserts a failure at schedule number `at` (step `at / 5 + 1`) of kind `kind`, and that
/// neither side saw any command after it.
fn assert_failed_at(status: ExitStatus, out: &Value, log: &[Value], at: u64, kind: &str) {
    assert_eq!(status.code(), Some(1), "exit status of a failed run");
    assert_eq!(out["outcome"], "failed");
    let f = &out["report"]["failure"];
    assert_eq!(f["fault"]["kind"], kind, "{f}");
    assert_eq!(f["step"].as_u64(), Some(at / 5 + 1), "{f}");
    assert_eq!(f["completed_steps"].as_u64(), Some(at / 5));
    assert_eq!(f["schedule_seq"].as_u64(), Some(at));
    assert_eq!(
        sent(out),
        place_then(0..=at),
        "the bridge sent nothing after the failure"
    );
    assert_eq!(
        received(log),
        place_then(0..=at),
        "the simulator saw nothing after it"
    );
}

#[test]
fn dropped_and_rejected_commands_stop_the_run_at_that_command() {
    let _guard = serial();
    let mut rig = Rig::new("drop-reject");
    let (from, to) = fault_plan();
    let at = 7; // step 2, phase 3 (extend)
    let (sim, log) = rig.sim(&[&format!("drop@{at}")]);
    let (status, out, _) = rig.run(&ids(from, to));
    let log = read_log(&log);
    assert_failed_at(status, &out, &log, at, "timeout");
    assert!(log
        .iter()
        .any(|l| l["action"] == "dropped" && sched(l) == at));
    drop(sim);

    let (_sim, log) = rig.sim(&[&format!("reject@{at}")]);
    let (status, out, stderr) = rig.run(&ids(from, to));
    let log = read_log(&log);
    assert_failed_at(status, &out, &log, at, "refused");
    assert_eq!(out["report"]["failure"]["fault"]["code"], "injected");
    assert!(stderr.contains("FAILED at step 2"), "{stderr}");
}

#[test]
fn delayed_acks_within_the_deadline_succeed_and_beyond_it_time_out() {
    let _guard = serial();
    let mut rig = Rig::new("delay");
    let (from, to) = fault_plan();
    let (sim, log) = rig.sim(&["delay@7:100"]);
    let (status, out, stderr) = rig.run(&ids(from, to));
    assert!(status.success(), "{stderr}");
    assert_eq!(received(&read_log(&log)), place_then(0..=19));
    // A round trip of at least the delay shows the bridge really waited.
    let rtt = out["report"]["sent"][8]["round_trip_us"]
        .as_f64()
        .expect("rtt");
    assert!(rtt >= 100_000.0, "round trip {rtt} µs");
    drop(sim);

    let (_sim, log_path) = rig.sim(&["delay@7:900"]);
    let (status, out, _) = rig.run(&ids(from, to));
    // The late ack arrives after the bridge gave up: still nothing more is sent.
    std::thread::sleep(Duration::from_millis(900));
    let log = read_log(&log_path);
    assert_failed_at(status, &out, &log, 7, "timeout");
    assert!(log.iter().any(|l| l["action"] == "done" && sched(l) == 7));
}

#[test]
fn duplicated_commands_execute_once() {
    let _guard = serial();
    let mut rig = Rig::new("duplicate");
    let (from, to) = fault_plan();
    let (_sim, log) = rig.sim(&["duplicate@7", "duplicate@13"]);
    let (status, out, stderr) = rig.run(&ids(from, to));
    assert!(status.success(), "{stderr}");
    let log = read_log(&log);
    assert_eq!(received(&log), place_then(0..=19), "executed once each");
    assert_eq!(log.iter().filter(|l| l["action"] == "duplicate").count(), 2);
    assert!(out["report"]["ignored_acks"].as_u64() >= Some(2));
    assert!(final_error(&log, to) <= tolerance());
}

#[test]
fn an_estop_stops_the_run_and_a_new_session_resumes_after_the_last_step() {
    let _guard = serial();
    let mut rig = Rig::new("estop");
    let (from, to) = fault_plan();
    let at = 14; // the approach of step 3: the object is partly pushed when it stops
    let (_sim, log_path) = rig.sim(&[&format!("estop@{at}:50")]);
    let state = rig.dir.path().join("run.json");
    let mut args = ids(from, to);
    args.extend(["--state-file".to_string(), state.display().to_string()]);
    let (status, out, stderr) = rig.run(&args);
    assert_failed_at(status, &out, &read_log(&log_path), at, "e_stop");
    assert!(stderr.contains("--resume-from 2"), "{stderr}");
    let rec: Value =
        serde_json::from_str(&std::fs::read_to_string(&state).expect("state file")).expect("json");
    assert_eq!(rec["status"], "failed");
    assert_eq!(rec["completed_steps"].as_u64(), Some(2));
    // Once the e-stop is released, resume from the state file: a new session redoes step
    // 3 from its first command on the same simulator (no Place: it still holds the object).
    std::thread::sleep(Duration::from_millis(100));
    let (status, out, stderr) = rig.run(&["--resume".to_string(), state.display().to_string()]);
    assert!(status.success(), "{stderr}");
    assert_eq!(sent(&out), (10..=19).collect::<Vec<u64>>());
    let log = read_log(&log_path);
    assert!(final_error(&log, to) <= tolerance());
    let rec: Value =
        serde_json::from_str(&std::fs::read_to_string(&state).expect("state file")).expect("json");
    assert_eq!(rec["status"], "succeeded");
}

#[test]
fn a_crashed_simulator_is_reported_and_a_restarted_one_resumes() {
    let _guard = serial();
    let mut rig = Rig::new("crash");
    let (from, to) = fault_plan();
    let at = 12; // step 3, phase 3
    let (mut sim, log_path) = rig.sim(&[&format!("crash@{at}")]);
    let (status, out, _) = rig.run(&ids(from, to));
    let exit = sim
        .wait_exit(Duration::from_secs(5))
        .expect("the simulator died");
    assert_eq!(exit.signal(), Some(6), "SIGABRT");
    let log = read_log(&log_path);
    let kind = out["report"]["failure"]["fault"]["kind"]
        .as_str()
        .unwrap_or("")
        .to_string();
    assert!(kind == "controller_lost" || kind == "timeout", "{kind}");
    assert_failed_at(status, &out, &log, at, &kind);
    // A new simulator under the same name (after the dead one's resources are cleaned
    // up) is empty: the bridge places the object at configuration s2 and goes on.
    let (_sim2, log2) = rig.sim(&[]);
    let mut args = ids(from, to);
    args.extend(["--resume-from".to_string(), "2".to_string()]);
    let (status, out, stderr) = rig.run(&args);
    assert!(status.success(), "{stderr}");
    assert_eq!(sent(&out), place_then(10..=19));
    assert!(stderr.contains("placed the object"), "{stderr}");
    assert!(final_error(&read_log(&log2), to) <= tolerance());
}

#[test]
fn a_knocked_object_is_a_pose_mismatch_at_the_end_of_its_step() {
    let _guard = serial();
    let mut rig = Rig::new("nudge");
    let (from, to) = fault_plan();
    // Step 3's approach done, then a knock: the cage of the next step would correct a
    // knock before its approach, but after it nothing does.
    let (_sim, log) = rig.sim(&["nudge@14:0.5"]);
    let (status, out, _) = rig.run(&ids(from, to));
    assert_eq!(status.code(), Some(1));
    let f = &out["report"]["failure"];
    assert_eq!(f["fault"]["kind"], "pose_mismatch", "{f}");
    assert_eq!(f["step"].as_u64(), Some(3));
    assert!(f["fault"]["error"].as_f64() > Some(tolerance()));
    // The step ran to its end (the mismatch is found after it), then nothing more.
    assert_eq!(received(&read_log(&log)), place_then(0..=14));
    assert_eq!(sent(&out), place_then(0..=14));
}

#[test]
fn an_operator_estop_mid_motion_halts_the_run_in_place() {
    let _guard = serial();
    let mut rig = Rig::new("sigusr1");
    let (from, to) = fault_plan();
    // 2% of real time: the 4-step plan takes about a second, so a stop lands mid-plan.
    let (sim, log_path) = rig.sim_scaled(&[], 0.02);
    let run = rig.start_run(&ids(from, to));
    // The stop lands once the plan is under way: right after the simulator began its
    // first command after the Place. (A fixed 300 ms was too short on a loaded machine:
    // the stop came before the bridge had reached the controller, which it then refused
    // to drive.) Only whole lines are read: the simulator may be writing the last.
    let plan_started = || {
        std::fs::read_to_string(&log_path)
            .unwrap_or_default()
            .split_inclusive('\n')
            .filter(|l| l.ends_with('\n'))
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .any(|l| l["action"] == "executing" && sched(&l) != PLACE)
    };
    let started = Instant::now();
    while !plan_started() {
        assert!(
            started.elapsed() < Duration::from_secs(30),
            "the run never reached the simulator"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = sim.child.as_ref().map_or(0, Child::id);
    let ok = Command::new("kill")
        .args(["-USR1", &pid.to_string()])
        .status()
        .expect("run kill");
    assert!(ok.success());
    let (status, out, stderr) = run.wait();
    assert_eq!(status.code(), Some(1), "{stderr}");
    let f = &out["report"]["failure"];
    assert_eq!(f["fault"]["kind"], "e_stop", "{f}");
    let at = f["schedule_seq"].as_u64().expect("a command failed");
    assert_eq!(f["step"].as_u64(), Some(at / 5 + 1));
    assert_eq!(sent(&out), place_then(0..=at));
    // The simulator halted in that command and took nothing after it. The stop usually
    // lands while a command moves ("estopped"); when it lands in the gap between two
    // commands, the next one is refused for it instead (seen once under load): either way
    // that command is where the run halted.
    let log = read_log(&log_path);
    assert_eq!(received(&log), place_then(0..=at));
    let halted = |l: &Value| {
        l["action"] == "estopped"
            || (l["action"] == "refused"
                && l["detail"].as_str().is_some_and(|d| d.contains("e-stop")))
    };
    assert!(log.iter().any(|l| halted(l) && sched(l) == at), "{log:?}");
}

pub(crate) fn bin(name: &str, env: &str) -> PathBuf {
    e2e_tests::workspace_bin(name, env)
}

fn unique(tag: &str) -> String {
    e2e_tests::unique_service("e2e-bridge", tag)
}

// ---------------------------------------------------------------------------------------
// Plans from an observed pose
// ---------------------------------------------------------------------------------------

/// `gripper-bridge sim --object-pose` at true poses inside an observed box (two corners
/// and the centre), then `gripper-bridge run --from-pose --uncertainty --to --robust`:
/// the plan is the library's robust plan from the box, the capture is executed first
/// (four commands before the plan's own numbering, no Place), and the simulator's own
/// final pose is the goal's. A box no configuration captures is refused with exit 1.
#[test]
fn a_run_from_an_observed_pose_captures_the_object_then_follows_the_robust_plan() {
    use planner_core::capture::{CaptureIndex, PoseBox};
    use planner_core::query::{Destination, Origin, Planner, Question};
    let _guard = serial();
    let g = &default_graph().graph;
    let index = CaptureIndex::new(g).expect("index");
    let mut planner = Planner::new(g, &index);
    // A box of 0.3 mm and 0.01 rad around a configuration's pose, and a goal 3 to 6
    // steps away from its capture.
    let (observed, answer) = (0..g.num_configs() as u32)
        .step_by(97)
        .find_map(|id| {
            let c = g.config(id)?;
            let p = schemas::ipc::Pose {
                base_face: c.base_face,
                x: c.x + 0.1,
                y: c.y - 0.1,
                theta: c.theta,
            };
            let b = PoseBox::new(p, 0.3, 0.3, 0.01).ok()?;
            let d = bfs(g, index.captures(&b).first()?.id);
            let goal = d.iter().position(|&x| (3..=6).contains(&x))? as u32;
            let q = Question {
                from: Origin::Observed(b),
                to: Destination::Config(goal),
                max_steps: None,
                robust: true,
            };
            Some((b, planner.plan(&q).ok()?))
        })
        .expect("a capturable box with a goal a few steps away");
    let goal = *answer.path.last().expect("goal");
    let c = observed.pose();
    let box_args = |p: &str| {
        vec![
            "--from-pose".to_string(),
            p.to_string(),
            "--uncertainty".into(),
            format!("{},{},{}", observed.dx(), observed.dy(), observed.dtheta()),
            "--to".into(),
            goal.to_string(),
            "--robust".into(),
        ]
    };
    let centre = format!("{},{},{},{}", c.base_face, c.x, c.y, c.theta);
    let mut rig = Rig::new("capture");
    let corners = [
        (
            c.x - observed.dx(),
            c.y - observed.dy(),
            c.theta + observed.dtheta(),
        ),
        (
            c.x + observed.dx(),
            c.y + observed.dy(),
            c.theta - observed.dtheta(),
        ),
        (c.x, c.y, c.theta),
    ];
    for (x, y, t) in corners {
        let truth = format!("{},{x},{y},{t}", c.base_face);
        let (sim, log) = rig.sim_with(&[], 0.0, &["--object-pose".into(), truth.clone()]);
        let (status, out, stderr) = rig.run(&box_args(&centre));
        assert!(status.success(), "true pose {truth}: {status}\n{stderr}");
        assert_eq!(out["outcome"], "succeeded", "{stderr}");
        assert_eq!(out["capture"].as_u64(), Some(answer.path[0] as u64));
        let path: Vec<u32> = out["path"]
            .as_array()
            .expect("path")
            .iter()
            .filter_map(|v| v.as_u64().map(|x| x as u32))
            .collect();
        assert_eq!(path, answer.path, "the library's robust plan");
        let margins: Vec<f64> = out["margins"]
            .as_array()
            .expect("margins")
            .iter()
            .filter_map(Value::as_f64)
            .collect();
        // JSON numbers come back within a unit in the last place (serde_json's parser
        // is not correctly rounded without its `float_roundtrip` feature).
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
        assert_eq!(margins.len(), answer.margins.len());
        for (got, want) in margins.iter().zip(&answer.margins) {
            assert!(
                close(*got, *want),
                "margins {margins:?}, library {:?}",
                answer.margins
            );
        }
        let r = out["robustness"].as_f64().expect("robustness");
        assert!(
            close(r, answer.robustness),
            "{r} against {}",
            answer.robustness
        );
        let log = read_log(&log);
        let n = (answer.steps() * 5) as u64;
        let mut want = vec![PLACE; 4];
        want.extend(0..n);
        assert_eq!(
            received(&log),
            want,
            "the capture's four commands, then the plan"
        );
        let err = final_error(&log, goal);
        assert!(err <= tolerance(), "true pose {truth}: final error {err:e}");
        assert!(stderr.contains("capture: done"), "{stderr}");
        drop(sim);
    }
    // A box far wider than any inescapable region: nothing captures it.
    let (_sim, log) = rig.sim_with(&[], 0.0, &["--object-pose".into(), centre.clone()]);
    let mut args = box_args(&centre);
    args[3] = "5,5,0.5".into();
    let (status, out, stderr) = rig.run(&args);
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert_eq!(out["status"], "no_capture", "{out}");
    assert!(received(&read_log(&log)).is_empty(), "nothing sent");
}
