//! `planner demo` end to end: it builds the default graph, serves it, plans, executes the
//! plan on the simulated controller and draws it — within a few minutes — and leaves no
//! process behind, whether it succeeds or is interrupted.
//!
//! Both runs start from a copy of the cached default graph ([`e2e_tests::default_graph`])
//! with `--reuse-graph`: building it again (with distance labels, the slowest stage) is
//! the library's and `planner build`'s, tested elsewhere; what these tests check is the
//! rest of the run. The binaries are found as the crate docs say.
//!
//! A process is "left behind" when, after the demo has exited, any process's command line
//! still names the demo's output directory or its service: every child of the demo gets one
//! of the two on its command line.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use e2e_tests::serial;

/// The demo must finish well within this (it takes seconds on the CI machine).
const DEMO_TIMEOUT: Duration = Duration::from_secs(240);

/// A running demo: its stdout lines arrive on a channel (so that a test can react to a
/// stage starting), its stderr is collected; killed and reaped if the test panics.
struct Demo {
    child: Option<Child>,
    service: String,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
    stderr: std::thread::JoinHandle<String>,
}

impl Demo {
    fn start(out: &Path, service: &str, extra: &[&str]) -> Demo {
        let mut child = Command::new(planner_bin())
            .arg("demo")
            .arg("--out")
            .arg(out)
            .arg("--service")
            .arg(service)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn planner demo");
        let stdout = child.stdout.take().expect("stdout pipe");
        let mut stderr = child.stderr.take().expect("stderr pipe");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        let stderr = std::thread::spawn(move || {
            let mut s = String::new();
            let _ = stderr.read_to_string(&mut s);
            s
        });
        Demo {
            child: Some(child),
            service: service.to_string(),
            lines,
            seen: Vec::new(),
            stderr,
        }
    }

    fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    /// Waits for a stdout line starting with `prefix`; false if the demo ends first or the
    /// timeout passes.
    fn wait_line(&mut self, prefix: &str, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(l) => {
                    let hit = l.starts_with(prefix);
                    self.seen.push(l);
                    if hit {
                        return true;
                    }
                }
                Err(_) => return false,
            }
        }
    }

    /// Waits for the demo to exit; returns its status, stdout and stderr.
    fn finish(mut self, timeout: Duration) -> (ExitStatus, String, String) {
        let start = Instant::now();
        let mut child = self.child.take().expect("child");
        let status = loop {
            if let Ok(Some(s)) = child.try_wait() {
                break s;
            }
            if start.elapsed() > timeout {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "planner demo did not finish within {timeout:?}; output so far:\n{}",
                    self.seen.join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        // The pipe closes once the demo (and every child that inherited its stdout) is
        // gone; a child left holding it would block here, so bound the wait.
        let drain_until = Instant::now() + Duration::from_secs(10);
        while let Ok(l) = self
            .lines
            .recv_timeout(drain_until.saturating_duration_since(Instant::now()))
        {
            self.seen.push(l);
        }
        let stdout = self.seen.join("\n");
        let stderr = std::mem::replace(&mut self.stderr, std::thread::spawn(String::new))
            .join()
            .unwrap_or_default();
        (status, stdout, stderr)
    }
}

impl Drop for Demo {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        e2e_tests::remove_doorbell(&self.service);
    }
}

/// Processes (pid, command line) whose command line contains any of `markers`, other
/// than this test.
fn processes_naming(markers: &[&str]) -> Vec<(u32, String)> {
    let me = std::process::id();
    let mut found = Vec::new();
    // Without /proc nothing would ever be found, and every check would pass.
    let entries = std::fs::read_dir("/proc").expect("/proc lists the processes");
    for e in entries.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if pid == me {
            continue;
        }
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let cmd = String::from_utf8_lossy(&raw).replace('\0', " ");
        if markers.iter().any(|m| cmd.contains(m)) {
            found.push((pid, cmd));
        }
    }
    found
}

/// Children may take a moment to disappear after the demo has reaped them.
fn assert_nothing_left(markers: &[&str]) {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let left = processes_naming(markers);
        if left.is_empty() {
            return;
        }
        if Instant::now() > deadline {
            for (pid, _) in &left {
                let _ = Command::new("kill").arg("-9").arg(pid.to_string()).status();
            }
            panic!("processes left behind by the demo: {left:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn demo_runs_to_success_and_leaves_nothing_behind() {
    let _guard = serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let out = demo_dir_with_graph(dir.path());
    let service = unique_service("demo");
    let started = Instant::now();
    let demo = Demo::start(&out, &service, &["--reuse-graph"]);
    let (status, stdout, stderr) = demo.finish(DEMO_TIMEOUT);
    assert!(
        status.success(),
        "planner demo failed ({status}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}"
    );
    assert!(started.elapsed() < DEMO_TIMEOUT);
    for stage in ["[1/5]", "[2/5]", "[3/5]", "[4/5]", "[5/5]"] {
        assert!(stdout.contains(stage), "stage {stage} missing:\n{stdout}");
    }
    assert!(stdout.contains("total"), "no timing table:\n{stdout}");
    assert!(
        stdout.contains("[1/5] reusing"),
        "the demo did not reuse the graph:\n{stdout}"
    );
    // The cell's story: the capture of the observed box, then the robust plan.
    assert!(
        stdout.contains("capture: done") && stdout.contains("robust plan: capture by"),
        "no capture in the demo:\n{stdout}"
    );
    // The goal goes through the executor, whose progress the demo prints.
    assert!(
        stdout.contains("accepted by the executor") && stdout.contains("progress messages)"),
        "the demo did not run its goal through the executor:\n{stdout}"
    );
    for name in ["capture.svg", "plan.svg", "graph.svg"] {
        let p = out.join(name);
        let svg = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
        assert!(
            stdout.contains(&p.display().to_string()),
            "{name} not reported"
        );
    }
    let graph = planner_core::graph_file::Graph::open(&out.join("default.graph"))
        .expect("the demo's graph file opens");
    assert_eq!(
        graph.graph_hash(),
        e2e_tests::default_graph().graph.graph_hash()
    );
    let out_s = out.display().to_string();
    assert_nothing_left(&[&out_s, &service]);
}

#[test]
fn an_interrupted_demo_leaves_nothing_behind() {
    let _guard = serial();
    let dir = tempfile::tempdir().expect("temp dir");
    let out = demo_dir_with_graph(dir.path());
    let service = unique_service("demo-int");
    // In real time the execution takes seconds, so the signal lands while the server, the
    // simulator and the bridge all run.
    let mut demo = Demo::start(
        &out,
        &service,
        &["--reuse-graph", "--time-scale", "1", "--max-steps", "3"],
    );
    let reached = demo.wait_line("[5/5]", DEMO_TIMEOUT);
    assert!(
        reached,
        "the demo never reached execution:\n{}",
        demo.seen.join("\n")
    );
    assert!(
        demo.seen.iter().any(|l| l.starts_with("[1/5] reusing")),
        "the demo did not reuse the graph:\n{}",
        demo.seen.join("\n")
    );
    std::thread::sleep(Duration::from_millis(500));
    // The check that nothing is left finds what runs: here, at least the demo itself.
    let out_s = out.display().to_string();
    let running = processes_naming(&[&out_s, &service]);
    assert!(
        running.iter().any(|(pid, _)| *pid == demo.pid()),
        "the demo (pid {}) is not among the processes naming it: {running:?}",
        demo.pid()
    );
    let interrupted_at = Instant::now();
    let status = Command::new("kill")
        .arg("-INT")
        .arg(demo.pid().to_string())
        .status()
        .expect("run kill");
    assert!(status.success());
    let (status, stdout, stderr) = demo.finish(Duration::from_secs(60));
    assert!(
        !status.success() && stderr.contains("interrupted"),
        "the demo should stop on SIGINT ({status}):\n--- stdout\n{stdout}\n--- stderr\n{stderr}"
    );
    // Each child gets a grace period of a few seconds before SIGKILL.
    assert!(interrupted_at.elapsed() < Duration::from_secs(20));
    assert_nothing_left(&[&out_s, &service]);
}

/// `dir/demo`, holding a copy of the cached default graph where the demo looks for it.
fn demo_dir_with_graph(dir: &Path) -> PathBuf {
    let out = dir.join("demo");
    std::fs::create_dir_all(&out).expect("create the demo directory");
    std::fs::copy(&e2e_tests::default_graph().path, out.join("default.graph"))
        .expect("copy the default graph");
    out
}

fn planner_bin() -> PathBuf {
    e2e_tests::workspace_bin("planner", "PLANNER_BIN")
}

fn unique_service(tag: &str) -> String {
    e2e_tests::unique_service("e2e", tag)
}
