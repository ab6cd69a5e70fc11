//! End-to-end tests of the executor service: the planner server, the simulated
//! controller and `gripper-bridge executor` as real processes, driven by the command-line
//! clients (`submit`, `cancel`, `status`, `watch`) and, where a cancel must land inside a
//! given motion, by the library client in this process (a process start takes longer than
//! the shortest motions).
//!
//! `cargo test --profile ci --workspace --test e2e -- executor::` runs these alone;
//! `-- executor::a_whole_plan --nocapture` also prints the measured figures.

use std::path::PathBuf;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

use e2e_tests::serial;
use gripper_bridge::exec_ipc::{ExecutorClient, ProgressWatch};
use schemas::executor::{
    ExecProgress, ExecRequest, GoalKind, Outcome, ProgressKind, ReplyStatus, RequestKind, StartKind,
};
use serde_json::Value;

use super::bridge::{bfs, bin, default_graph, pair_at, read_log, sched, Proc, Rig, PLACE};

/// A server, a simulator and an executor.
struct Cell {
    rig: Rig,
    _sim: Proc,
    log: PathBuf,
    _exec: Proc,
    name: String,
}

impl Cell {
    fn new(tag: &str, faults: &[&str], time_scale: f64) -> Cell {
        let mut rig = Rig::new(tag);
        let (sim, log) = rig.sim_scaled(faults, time_scale);
        let name = e2e_tests::unique_service("e2e-exec", tag);
        let args: Vec<String> = [
            "executor",
            "--service",
            &rig.service,
            "--controller",
            &rig.controller,
            "--name",
            &name,
            "--ack-timeout-ms",
            "300",
            "--heartbeat-timeout-ms",
            "300",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut exec = Proc::spawn(&bridge_bin(), &args, rig.dir.path(), "executor");
        let start = Instant::now();
        while !exec.stderr().contains("ready") {
            if let Some(s) = exec.try_exit() {
                panic!("executor exited early ({s}): {}", exec.stderr());
            }
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "executor did not come up"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        Cell {
            rig,
            _sim: sim,
            log,
            _exec: exec,
            name,
        }
    }

    /// Starts `gripper-bridge ARGS --executor NAME`.
    fn spawn(&self, args: &[&str], tag: &str) -> Proc {
        let mut a: Vec<String> = args.iter().map(|s| s.to_string()).collect();
        a.push("--executor".into());
        a.push(self.name.clone());
        Proc::spawn(&bridge_bin(), &a, self.rig.dir.path(), tag)
    }

    /// Runs a client to its end: exit status, its JSON lines, its stderr.
    fn cli(&self, args: &[&str]) -> (ExitStatus, Vec<Value>, String) {
        finish(self.spawn(args, "client"))
    }

    fn status(&self) -> Value {
        let (st, lines, err) = self.cli(&["status", "--json"]);
        assert!(st.success(), "status: {err}");
        assert_eq!(lines.len(), 1);
        lines.into_iter().next().unwrap_or_default()
    }

    /// Waits until the executor is idle; returns its status.
    fn idle(&self, timeout: Duration) -> Value {
        let start = Instant::now();
        loop {
            let s = self.status();
            if s["state"] == "idle" {
                return s;
            }
            assert!(start.elapsed() < timeout, "still {}", s["state"]);
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn client(&self) -> ExecutorClient {
        ExecutorClient::connect(&self.name, Duration::from_secs(5)).expect("executor client")
    }
}

fn bridge_bin() -> PathBuf {
    bin("gripper-bridge", "GRIPPER_BRIDGE_BIN")
}

fn finish(p: Proc) -> (ExitStatus, Vec<Value>, String) {
    let path = p.stderr_path.clone();
    let (st, out) = p.finish(Duration::from_secs(60));
    let err = std::fs::read_to_string(path).unwrap_or_default();
    let lines = out
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}\n{err}")))
        .collect();
    (st, lines, err)
}

fn s(v: impl ToString) -> String {
    v.to_string()
}

fn kinds(lines: &[Value]) -> Vec<String> {
    lines
        .iter()
        .map(|l| l["kind"].as_str().unwrap_or("?").to_string())
        .collect()
}

/// The messages of one goal are numbered without gaps and come in the order of the plan:
/// accepted, planned, (placed,) then per step its start, the five commands of its four
/// phases sent and done in schedule order, its end; finished last. Returns the schedule
/// numbers of the commands sent.
fn assert_goal_sequence(lines: &[Value], steps: u64, placed: bool) -> Vec<u64> {
    let first = lines[0]["msg_seq"].as_u64().expect("msg_seq");
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(
            l["msg_seq"].as_u64(),
            Some(first + i as u64),
            "a gap before {l}"
        );
        assert_eq!(l["goal_id"], lines[0]["goal_id"]);
    }
    let mut want = vec!["accepted", "planned"];
    if placed {
        want.push("placed");
    }
    for _ in 0..steps {
        want.push("step_started");
        for _ in 0..5 {
            want.extend(["command_sent", "command_done"]);
        }
        want.push("step_done");
    }
    want.push("finished");
    assert_eq!(kinds(lines), want);
    assert_eq!(lines[1]["steps"].as_u64(), Some(steps));
    let sent: Vec<&Value> = lines
        .iter()
        .filter(|l| l["kind"] == "command_sent")
        .collect();
    let phases: Vec<u64> = sent
        .iter()
        .map(|l| l["phase"].as_u64().unwrap_or(0))
        .collect();
    let per_step = [1, 2, 3, 4, 4];
    assert_eq!(
        phases,
        per_step.repeat(steps as usize),
        "one message per phase, in order"
    );
    let seqs: Vec<u64> = sent.iter().map(|l| sched(l)).collect();
    assert_eq!(seqs, (0..5 * steps).collect::<Vec<_>>());
    let cmd: Vec<u64> = sent
        .iter()
        .map(|l| l["command_seq"].as_u64().unwrap_or(0))
        .collect();
    assert!(cmd.windows(2).all(|w| w[1] == w[0] + 1), "{cmd:?}");
    for l in lines.iter().filter(|l| l["kind"] == "command_done") {
        assert!(l["pose"].is_object(), "the simulator reports the pose: {l}");
    }
    seqs
}

/// Schedule numbers of the motions the simulator started, in order.
fn executed(log: &[Value]) -> Vec<u64> {
    log.iter()
        .filter(|l| l["action"] == "executing")
        .map(sched)
        .collect()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn a_whole_plan_reports_every_phase_in_order_and_a_second_goal_starts_where_the_first_left() {
    let _guard = serial();
    let (from, to) = pair_at(3);
    let cell = Cell::new("whole", &[], 0.0);
    // An independent watcher sees the same messages as the submitting client.
    let watcher = cell.spawn(&["watch", "--json", "--until-finished"], "watch");
    let start = Instant::now();
    while !watcher.stderr().contains("watching") {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "watch did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let (st, lines, err) = cell.cli(&[
        "submit",
        "--from",
        &s(from),
        "--to",
        &s(to),
        "--wait",
        "--json",
    ]);
    assert!(st.success(), "{err}");
    let last = lines.last().expect("lines");
    assert_eq!(last["outcome"], "succeeded", "{last}");
    assert_eq!(last["configuration"].as_u64(), Some(to as u64));
    let seqs = assert_goal_sequence(&lines, 3, true);
    // The simulator executed exactly those commands, after the Place.
    let log = read_log(&cell.log);
    let mut want = vec![PLACE];
    want.extend(&seqs);
    assert_eq!(executed(&log), want);
    let (wst, watched, _) = finish(watcher);
    assert!(wst.success());
    let ids = |v: &[Value]| v.iter().map(|l| l["msg_seq"].clone()).collect::<Vec<_>>();
    assert_eq!(
        ids(&watched),
        ids(&lines),
        "the watcher lost or reordered nothing"
    );
    let status = cell.status();
    assert_eq!(status["outcome"], "succeeded");
    assert_eq!(status["configuration"].as_u64(), Some(to as u64));

    // A second goal without a start: from where the first left the object, no Place.
    let g = &default_graph().graph;
    let d = bfs(g, to);
    let next = d
        .iter()
        .position(|&x| x == 2)
        .expect("a configuration 2 steps on") as u32;
    let (st, lines2, err) = cell.cli(&["submit", "--to", &s(next), "--wait", "--json"]);
    assert!(st.success(), "{err}");
    assert_eq!(
        lines2[1]["from"].as_u64(),
        Some(to as u64),
        "planned from the first goal"
    );
    assert_goal_sequence(&lines2, 2, false);
    assert_eq!(
        lines2[0]["msg_seq"].as_u64(),
        lines
            .last()
            .and_then(|l| l["msg_seq"].as_u64())
            .map(|n| n + 1),
        "the executor numbers its messages across goals"
    );
    let log = read_log(&cell.log);
    assert_eq!(executed(&log).iter().filter(|&&s| s == PLACE).count(), 1);
    assert_eq!(cell.status()["configuration"].as_u64(), Some(next as u64));

    // The figures of the README.
    let first_cmd = lines2
        .iter()
        .find(|l| l["kind"] == "command_sent")
        .and_then(|l| l["since_request_us"].as_f64())
        .expect("first command");
    let lat: Vec<f64> = lines
        .iter()
        .chain(&lines2)
        .filter_map(|l| l["latency_us"].as_f64())
        .collect();
    let n = lat.len();
    let (med, max) = (median(lat.clone()), lat.iter().copied().fold(0.0, f64::max));
    eprintln!(
        "executor figures: request to first command {first_cmd:.0} µs (2-step goal, no Place); \
         progress latency over {n} messages: median {med:.0} µs, max {max:.0} µs"
    );
}

/// Waits for a message of `goal` that `pred` accepts.
fn wait_for(
    w: &mut ProgressWatch,
    goal: u64,
    timeout: Duration,
    pred: impl Fn(&ExecProgress) -> bool,
) -> ExecProgress {
    let start = Instant::now();
    loop {
        let left = timeout.saturating_sub(start.elapsed());
        assert!(
            !left.is_zero(),
            "no such message of goal {goal} within {timeout:?}"
        );
        if let Some(p) = w.next(left).expect("progress") {
            if p.goal_id == goal && pred(&p) {
                return p;
            }
        }
    }
}

/// The schedule number of a command of `gripper-bridge schedule`.
fn seq_of(c: &Value) -> u64 {
    c["seq"].as_u64().unwrap_or(u64::MAX)
}

fn finished(p: &ExecProgress) -> bool {
    p.kind == ProgressKind::Finished as u32
}

#[test]
fn a_cancel_in_each_phase_holds_still_and_a_resume_runs_to_success() {
    let _guard = serial();
    let (from, to) = pair_at(2);
    let g = default_graph();
    let out = std::process::Command::new(bridge_bin())
        .args(["schedule", "--graph", &g.path.display().to_string()])
        .args(["--from", &s(from), "--to", &s(to)])
        .output()
        .expect("schedule");
    let schedule: Value = serde_json::from_slice(&out.stdout).expect("schedule JSON");
    let commands = schedule["commands"].as_array().expect("commands").clone();
    // In each phase, the longest command after the previous target (a zero-length one
    // cannot be caught moving).
    let mut targets: Vec<Value> = Vec::new();
    for phase in 1..=4u64 {
        let after = targets.last().map_or(-1, |c| seq_of(c) as i64);
        let c = commands
            .iter()
            .filter(|c| c["phase_number"].as_u64() == Some(phase) && seq_of(c) as i64 > after)
            .max_by(|a, b| {
                a["duration"]
                    .as_f64()
                    .unwrap_or(0.0)
                    .total_cmp(&b["duration"].as_f64().unwrap_or(0.0))
            })
            .filter(|c| c["duration"].as_f64() > Some(0.0))
            .unwrap_or_else(|| panic!("no moving command in phase {phase}: {commands:?}"))
            .clone();
        targets.push(c);
    }
    // Slow enough that the shortest target moves for at least 60 ms.
    let shortest = targets
        .iter()
        .filter_map(|c| c["duration"].as_f64())
        .fold(f64::INFINITY, f64::min);
    let scale = (0.06 / shortest).clamp(0.1, 1.0);
    eprintln!(
        "cancel targets (schedule seq, nominal s): {:?} at time scale {scale:.3}",
        targets
            .iter()
            .map(|c| (seq_of(c), c["duration"].as_f64().unwrap_or(0.0)))
            .collect::<Vec<_>>()
    );
    let cell = Cell::new("cancel", &[], scale);
    let mut client = cell.client();
    let mut watch = ProgressWatch::open(&cell.name).expect("watch");
    let mut r = ExecRequest::new(RequestKind::Submit);
    r.start_kind = StartKind::Config as u32;
    r.start = from;
    r.goal_kind = GoalKind::Config as u32;
    r.goal = to;
    let mut reply = client.request(r).expect("submit");
    for (i, target) in targets.iter().enumerate() {
        if i > 0 {
            reply = client.simple(RequestKind::Resume).expect("resume");
        }
        assert_eq!(reply.status, ReplyStatus::Ok as u32, "{:?}", reply.text());
        let goal = reply.goal_id;
        let at = seq_of(target) as u32;
        wait_for(&mut watch, goal, Duration::from_secs(20), |p| {
            p.kind == ProgressKind::CommandSent as u32 && p.schedule_seq == at
        });
        // Into the motion by about a third of it, so that it has moved and has not ended.
        let real = target["duration"].as_f64().unwrap_or(0.0) * scale;
        std::thread::sleep(Duration::from_secs_f64(real * 0.35));
        let c = client.simple(RequestKind::Cancel).expect("cancel");
        assert_eq!(c.status, ReplyStatus::Ok as u32);
        let end = wait_for(&mut watch, goal, Duration::from_secs(5), finished);
        let phase = target["phase_number"].as_u64().unwrap_or(0) as u32;
        assert_eq!(end.outcome, Outcome::Cancelled as u32);
        assert_eq!(end.reason, 0);
        assert_eq!(
            (end.step, end.phase, end.schedule_seq),
            (target["step"].as_u64().unwrap_or(0) as u32, phase, at)
        );
        assert!(
            end.text().unwrap_or("").contains("halted"),
            "{:?}",
            end.text()
        );

        // The safe state: held where the Halt stopped it, and nothing moves after.
        let s1 = cell.status();
        assert_eq!(s1["outcome"], "cancelled");
        assert_eq!(s1["phase"].as_u64(), Some(phase as u64));
        assert_eq!(s1["resumable"], true);
        assert_eq!(s1["interrupted"], true);
        std::thread::sleep(Duration::from_millis(150));
        let s2 = cell.status();
        assert_eq!(s1["controller_pose"], s2["controller_pose"]);
        assert_eq!(s1["controller_jaw"], s2["controller_jaw"]);
        let log = read_log(&cell.log);
        let h = log
            .iter()
            .rposition(|l| l["action"] == "halted" && sched(l) == at as u64)
            .expect("the simulator halted the target command");
        let after: Vec<&str> = log[h + 1..]
            .iter()
            .filter_map(|l| l["action"].as_str())
            .collect();
        assert_eq!(
            after,
            ["halt"],
            "nothing but the Halt after the halted command"
        );
        assert_eq!(log[h]["jaw"], s2["controller_jaw"], "held where it stopped");
        assert_eq!(log[h]["pose"], s2["controller_pose"]);
        if target["kind"] == "jaw" {
            // Stopped inside the motion: neither where it began nor at its target.
            let began = log[..h]
                .iter()
                .rev()
                .find(|l| l["action"] == "executing" && sched(l) == at as u64)
                .expect("its start");
            let j = log[h]["jaw"].as_f64().unwrap_or(f64::NAN);
            let (a, b) = (
                began["jaw"].as_f64().unwrap_or(f64::NAN),
                target["to"].as_f64().unwrap_or(f64::NAN),
            );
            assert!(
                (j - a) * (j - b) < 0.0,
                "jaw {j} not strictly between {a} and {b}"
            );
        }
    }
    let reply = client.simple(RequestKind::Resume).expect("resume");
    assert_eq!(reply.status, ReplyStatus::Ok as u32);
    let end = wait_for(&mut watch, reply.goal_id, Duration::from_secs(30), finished);
    assert_eq!(end.outcome, Outcome::Succeeded as u32, "{:?}", end.text());
    let status = cell.status();
    assert_eq!(status["configuration"].as_u64(), Some(to as u64));
    assert_eq!(status["resumable"], false);
    let (st, lines, _) = cell.cli(&["submit", "--resume", "--json"]);
    assert_eq!(st.code(), Some(1));
    assert_eq!(lines[0]["status"], "nothing_to_resume");
}

/// Runs `args` with `--wait --json`; returns the exit status and the last line.
fn run_goal(cell: &Cell, args: &[&str]) -> (Option<i32>, Value) {
    let mut a = args.to_vec();
    a.extend(["--wait", "--json"]);
    let (st, lines, err) = cell.cli(&a);
    let last = lines
        .last()
        .cloned()
        .unwrap_or_else(|| panic!("no output: {err}"));
    (st.code(), last)
}

#[test]
fn faults_in_the_simulator_reach_the_result_with_their_reason() {
    let _guard = serial();
    let (from, to) = pair_at(4);
    // Each fault fires once; a resume redoes the failed step from its phase 1.
    let cell = Cell::new(
        "faults",
        &["reject@2", "drop@6", "estop@8:100", "nudge@14:0.5"],
        0.0,
    );
    let (code, last) = run_goal(&cell, &["submit", "--from", &s(from), "--to", &s(to)]);
    assert_eq!(code, Some(1));
    assert_eq!(
        (&last["outcome"], &last["reason"]),
        (&"failed".into(), &"rejected_command".into()),
        "{last}"
    );
    assert_eq!(
        (last["step"].as_u64(), last["phase"].as_u64()),
        (Some(1), Some(3))
    );
    for (reason, step, seq) in [
        ("controller_timeout", 2, 6),
        ("e_stop", 2, 8),
        ("pose_mismatch", 3, 14),
    ] {
        if reason == "pose_mismatch" {
            // The injected e-stop stays pressed for 100 ms.
            std::thread::sleep(Duration::from_millis(200));
        }
        let (code, last) = run_goal(&cell, &["submit", "--resume"]);
        assert_eq!(code, Some(1));
        assert_eq!(last["outcome"], "failed");
        assert_eq!(last["reason"], reason, "{last}");
        assert_eq!(last["step"].as_u64(), Some(step));
        if reason != "pose_mismatch" {
            // A mismatch is found after the step's last command.
            assert_eq!(sched(&last), seq);
        }
    }
    // After a mismatch the object is nowhere the plan knows.
    let status = cell.status();
    assert_eq!(status["reason"], "pose_mismatch");
    assert!(status["configuration"].is_null(), "{status}");
    let (st, lines, _) = cell.cli(&["submit", "--to", &s(to), "--json"]);
    assert_eq!(st.code(), Some(2));
    assert_eq!(lines[0]["status"], "start_unknown");
    // No plan: the planner's reason.
    let g = &default_graph().graph;
    let d = bfs(g, from);
    let unreachable = d
        .iter()
        .position(|&x| x == u32::MAX)
        .expect("an unreachable one") as u32;
    let (code, last) = run_goal(
        &cell,
        &["submit", "--from", &s(from), "--to", &s(unreachable)],
    );
    assert_eq!(code, Some(1));
    assert_eq!(
        (&last["outcome"], &last["reason"]),
        (&"failed".into(), &"planner".into()),
        "{last}"
    );
}

#[test]
fn a_client_that_goes_away_does_not_stop_the_run_and_concurrent_submits_get_one_answer_each() {
    let _guard = serial();
    let (from, to) = pair_at(2);
    // A twentieth of real time: a 2-step plan runs for about 0.7 s.
    let cell = Cell::new("clients", &[], 0.05);
    let waiting = cell.spawn(
        &[
            "submit",
            "--from",
            &s(from),
            "--to",
            &s(to),
            "--wait",
            "--json",
        ],
        "waiting",
    );
    let start = Instant::now();
    while cell.status()["state"] != "running" {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "the goal did not start"
        );
    }
    drop(waiting); // SIGKILL, mid-run
    let status = cell.idle(Duration::from_secs(20));
    assert_eq!(status["outcome"], "succeeded", "{status}");
    assert_eq!(status["configuration"].as_u64(), Some(to as u64));

    // Two submits at once: one accepted, the other told the executor is busy.
    let g = &default_graph().graph;
    let d = bfs(g, to);
    let next = d
        .iter()
        .position(|&x| x == 2)
        .expect("a configuration 2 steps on") as u32;
    let args = ["submit", "--to", &s(next), "--json"];
    let (a, b) = (cell.spawn(&args, "a"), cell.spawn(&args, "b"));
    let (ra, rb) = (finish(a), finish(b));
    let mut answers: Vec<(Option<i32>, String)> = [ra, rb]
        .iter()
        .map(|(st, lines, _)| {
            (
                st.code(),
                lines[0]["status"].as_str().unwrap_or("?").to_string(),
            )
        })
        .collect();
    answers.sort();
    assert_eq!(
        answers,
        [(Some(0), "ok".to_string()), (Some(1), "busy".to_string())]
    );
    // The command-line cancel says where it stopped; a resume finishes the goal.
    let (st, lines, err) = cell.cli(&["cancel", "--json"]);
    assert!(st.success(), "{err}");
    assert_eq!(lines[0]["outcome"], "cancelled", "{}", lines[0]);
    assert!(lines[0]["step"].as_u64() >= Some(1));
    assert!(lines[0]["phase"].as_u64() >= Some(1));
    let (code, last) = run_goal(&cell, &["submit", "--resume"]);
    assert_eq!(code, Some(0), "{last}");
    assert_eq!(last["outcome"], "succeeded");
    assert_eq!(last["configuration"].as_u64(), Some(next as u64));
    let (st, lines, _) = cell.cli(&["cancel", "--json"]);
    assert_eq!(st.code(), Some(1));
    assert_eq!(lines[0]["status"], "not_running");
}
