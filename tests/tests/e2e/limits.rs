//! The inputs a user produces by accident, run as a user runs them: meshes with many faces,
//! grippers too large for the machine, a served file overwritten or truncated in place,
//! interrupted builds, a reader that closes the pipe, absurd poses, and the messages all of
//! these give.
//!
//! Every run here is bounded: it must end within its time limit (or the test kills it and
//! fails), with exit status 0, 1 or 2 — never a panic (101), an abort (134) or a kill by
//! the kernel (137) — and with one clear message. The builds that could exhaust the machine
//! run under an 8 GiB address-space limit (`ulimit -v 8388608`), as the repros did.
//!
//! The objects and grippers are written by the tests; the default graph is the cached one
//! ([`e2e_tests::default_graph`]).

use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use planner_core::capture::CaptureIndex;
use planner_core::graph_file::{write_graph, Graph, GraphData};
use planner_core::grasp::{check_limits, prototypes, Limits, TooLarge};
use planner_core::pipeline::Quiet;
use planner_core::search::Searcher;
use planner_core::{Gripper, Polyhedron};
use planner_server::client::{ClientError, PlannerClient};
use planner_server::server::plan_error_status;
use schemas::ipc::Goal;

use crate::server::{connect, start_server, unique_service};
use e2e_tests::serial;

/// The address-space limit of the repros: 8 GiB, in the KiB `ulimit -v` takes.
const ADDRESS_SPACE_KIB: u64 = 8 << 20;

// ---------------------------------------------------------------------------------------
// Bounded runs
// ---------------------------------------------------------------------------------------

/// A finished run of `planner`.
struct Ran {
    status: ExitStatus,
    stdout: String,
    stderr: String,
    elapsed: Duration,
    what: String,
}

impl Ran {
    /// The exit status is 0, 1 or 2: the process ended by itself, with a status of the
    /// command-line contract (not 101, a panic; not a signal: SIGABRT, SIGKILL, SIGBUS).
    fn assert_clean(&self) -> i32 {
        let code = self.status.code().unwrap_or_else(|| {
            panic!(
                "{}: ended by a signal ({}); stderr: {}",
                self.what, self.status, self.stderr
            )
        });
        assert!(
            matches!(code, 0..=2),
            "{}: exit status {code}; stderr: {}",
            self.what,
            self.stderr
        );
        code
    }

    /// Refused as bad input (2) with exactly one message on stderr; the message.
    fn assert_refused(&self) -> &str {
        assert_eq!(
            self.assert_clean(),
            2,
            "{}: stdout {}",
            self.what,
            self.stdout
        );
        assert_one_message(&self.what, &self.stderr)
    }
}

/// `stderr` is one `error: ...` line that says what it says once; the line.
fn assert_one_message<'a>(what: &str, stderr: &'a str) -> &'a str {
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{what}: one message expected:\n{stderr}");
    let line = lines[0];
    assert!(line.starts_with("error: "), "{what}: {line}");
    assert_eq!(
        line.matches("error:").count(),
        1,
        "{what}: 'error:' repeated: {line}"
    );
    for repeated in ["(os error", "No such file or directory"] {
        assert!(
            line.matches(repeated).count() <= 1,
            "{what}: `{repeated}` repeated: {line}"
        );
    }
    line
}

fn planner() -> PathBuf {
    e2e_tests::workspace_bin("planner", "PLANNER_BIN")
}

/// Runs `planner args` under the 8 GiB address-space limit, killing it (and failing the
/// test) if it runs past `limit`.
fn run_limited(args: &[&str], limit: Duration) -> Ran {
    let mut cmd = Command::new("sh");
    cmd.arg("-c")
        .arg(format!(
            "ulimit -v {ADDRESS_SPACE_KIB} && exec \"$0\" \"$@\""
        ))
        .arg(planner())
        .args(args);
    run(cmd, &format!("planner {}", args.join(" ")), limit)
}

/// Runs `planner args` (no memory limit), within `limit`.
fn run_planner(args: &[&str], limit: Duration) -> Ran {
    let mut cmd = Command::new(planner());
    cmd.args(args);
    run(cmd, &format!("planner {}", args.join(" ")), limit)
}

fn run(mut cmd: Command, what: &str, limit: Duration) -> Ran {
    let started = Instant::now();
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    let out = reader(child.stdout.take());
    let err = reader(child.stderr.take());
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for planner") {
            break status;
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!(
                "{what}: still running after {limit:?} (killed); stderr so far: {}",
                err.join().unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    let elapsed = started.elapsed();
    Ran {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
        elapsed,
        what: what.to_string(),
    }
}

/// Collects a child's pipe on a thread, so that a full pipe never blocks the child.
fn reader(pipe: Option<impl Read + Send + 'static>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut s = String::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_string(&mut s);
        }
        s
    })
}

// ---------------------------------------------------------------------------------------
// Objects and grippers
// ---------------------------------------------------------------------------------------

/// A UV sphere of `segments × rings` faces as OBJ text (the library's sample).
fn uv_sphere(segments: usize, rings: usize, radius: f64) -> String {
    planner_core::mesh::sample::uv_sphere_obj(segments, rings, radius)
}

/// The bundled gripper's TOML with the key `key` set to `value`.
fn bundled_gripper_with(key: &str, value: &str) -> String {
    gripper_with(&[(key, value)])
}

/// The bundled gripper's TOML with each `(key, value)` set.
fn gripper_with(changes: &[(&str, &str)]) -> String {
    let bundled = include_str!("../../../assets/gripper-5x5.toml");
    let mut found = 0;
    let mut text = String::new();
    for line in bundled.lines() {
        let key = line.split('=').next().map(str::trim);
        match changes.iter().find(|(k, _)| Some(*k) == key) {
            Some((k, v)) => {
                text.push_str(&format!("{k} = {v}\n"));
                found += 1;
            }
            None => {
                text.push_str(line);
                text.push('\n');
            }
        }
    }
    assert_eq!(
        found,
        changes.len(),
        "the bundled gripper lacks a key of {changes:?}"
    );
    text
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap_or_else(|e| panic!("writing {}: {e}", p.display()));
    p
}

fn s(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

// ---------------------------------------------------------------------------------------
// Build: meshes and grippers too large
// ---------------------------------------------------------------------------------------

/// Builds the mesh `text` (written as `NAME.obj` in `dir`) under the address-space limit
/// and asserts it is refused, with one message, within 20 s; the message and the output
/// path the build was given.
fn build_refused_within_20_s(dir: &Path, name: &str, text: &str) -> (String, PathBuf) {
    let mesh = write(dir, &format!("{name}.obj"), text);
    let out = dir.join(format!("{name}.graph"));
    let ran = run_limited(
        &["build", "--object", s(&mesh), "--out", s(&out)],
        Duration::from_secs(60),
    );
    let msg = ran.assert_refused().to_string();
    assert!(
        ran.elapsed < Duration::from_secs(20),
        "refused only after {:?}",
        ran.elapsed
    );
    (msg, out)
}

/// The first repro: a tessellated round part of 2,000 faces used to grow to 24 GB
/// until the kernel killed it. Under an 8 GiB address-space limit it is refused within
/// seconds, with the library's count of the work and what to do; the numbers in the
/// message are the library's.
#[test]
fn a_mesh_of_2000_faces_is_refused_within_seconds_with_the_estimate_and_advice() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let text = uv_sphere(50, 40, 20.0);
    let (msg, out) = build_refused_within_20_s(dir.path(), "sphere-2000", &text);
    let poly = Polyhedron::from_obj_str(&text, "sphere").expect("the sphere is a valid mesh");
    assert_eq!(
        poly.faces().len(),
        2000,
        "every face of the sphere is its own"
    );
    let Err(TooLarge::FaceTriples {
        faces,
        triples,
        suggested_faces,
        ..
    }) = check_limits(&poly, &Limits::DEFAULT)
    else {
        panic!("the library accepts the 2,000-face sphere")
    };
    assert_eq!(faces, 2000);
    for part in [
        "2000 faces".to_string(),
        format!("{triples:.3e} candidate face triples"),
        format!("simplify the mesh to at most about {suggested_faces} faces"),
    ] {
        assert!(msg.contains(&part), "`{part}` missing from: {msg}");
    }
    assert!(!out.exists(), "a refused build wrote {}", out.display());
    assert!(
        std::fs::read_dir(dir.path())
            .expect("read the directory")
            .flatten()
            .all(|e| !e.file_name().to_string_lossy().ends_with(".tmp")),
        "a refused build left a temporary file"
    );
}

/// A mesh of a few hundred faces (where the search for prototypes alone used to run for
/// minutes before any estimate) is refused within seconds: a survey of a sample of its
/// face triples estimates the configurations, and they alone do not fit. The estimate is
/// the library's.
#[test]
fn a_mesh_of_192_faces_is_refused_within_seconds_by_the_survey() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let text = uv_sphere(16, 12, 20.0);
    let (msg, out) = build_refused_within_20_s(dir.path(), "sphere-192", &text);
    let poly = Polyhedron::from_obj_str(&text, "sphere").expect("the sphere is a valid mesh");
    let survey = planner_core::grasp::survey::survey(&poly, &Gripper::bundled());
    assert!(!survey.exact);
    for part in [
        format!("about {} configurations", survey.configurations),
        format!("{} prototypes", survey.prototypes),
        "simplify the mesh".to_string(),
    ] {
        assert!(msg.contains(&part), "`{part}` missing from: {msg}");
    }
    assert!(!out.exists(), "a refused build wrote {}", out.display());
}

/// A mesh of a few dozen faces (the size that used to run for minutes in silence) builds
/// under the same limit, and the file holds what the library enumerates.
#[test]
fn a_small_round_mesh_builds_under_the_memory_limit() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    // 12 faces: four triangles at each pole, four trapezoids around the equator.
    let text = uv_sphere(4, 3, 15.0);
    let mesh = write(dir.path(), "sphere-12.obj", &text);
    let gripper = write(
        dir.path(),
        "g3.toml",
        &bundled_gripper_with("grid", "[3, 3]"),
    );
    let out = dir.path().join("sphere.graph");
    let ran = run_limited(
        &[
            "build",
            "--object",
            s(&mesh),
            "--gripper",
            s(&gripper),
            "--out",
            s(&out),
            "--no-labels",
            "--json",
        ],
        Duration::from_secs(120),
    );
    assert_eq!(ran.assert_clean(), 0, "{}", ran.stderr);
    let summary: serde_json::Value = serde_json::from_str(&ran.stdout).expect("JSON summary");
    let poly = Polyhedron::from_obj_str(&text, "sphere").expect("valid mesh");
    let grip = Gripper::load(&gripper).expect("valid gripper");
    let lib = planner_core::grasp::enumerate(&poly, &grip);
    let g = Graph::open(&out).expect("open the graph");
    assert_eq!(g.num_configs(), lib.configs.len());
    assert_eq!(
        summary["configurations"].as_u64(),
        Some(lib.configs.len() as u64)
    );
    assert_eq!(
        summary["face_triples"].as_u64(),
        Some(lib.stats.face_triples as u64)
    );
}

/// The second repro: a 100x100 grid aborted on a 12.9 GB allocation after 31 s,
/// a 1000x1000 one spun in silence. Both are refused up front under the 8 GiB limit with
/// the estimate (its configuration count is the library's, exact) and what to do. An
/// extension range of 10^8 steps builds the graph the library enumerates, in bounded time.
#[test]
fn grippers_too_large_are_refused_up_front_and_a_huge_extension_range_builds() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let poly = Polyhedron::bundled();
    for grid in [100, 1000] {
        let text = bundled_gripper_with("grid", &format!("[{grid}, {grid}]"));
        let gripper = write(dir.path(), &format!("g{grid}.toml"), &text);
        let out = dir.path().join(format!("g{grid}.graph"));
        let ran = run_limited(
            &["build", "--gripper", s(&gripper), "--out", s(&out)],
            Duration::from_secs(120),
        );
        let msg = ran.assert_refused();
        eprintln!("grid {grid}: refused in {:?}", ran.elapsed);
        let grip = Gripper::from_toml_str(&text, "gripper").expect("valid gripper");
        let configurations = prototypes(&poly, &grip, &Quiet).configurations(&grip);
        for part in [
            format!("would need {configurations} configurations"),
            "GiB of memory".to_string(),
            "but may use 8.0 GiB".to_string(),
            "a smaller gripper".to_string(),
            "--max-memory".to_string(),
            // The labels count (the build asks for them), so leaving them out is advice.
            "--no-labels".to_string(),
        ] {
            assert!(msg.contains(&part), "grid {grid}: `{part}` missing: {msg}");
        }
        assert!(!out.exists());
    }

    // Without labels asked for, leaving them out is no advice.
    let out = dir.path().join("small-limit.graph");
    let ran = run_limited(
        &[
            "build",
            "--out",
            s(&out),
            "--no-labels",
            "--max-memory",
            "1M",
        ],
        Duration::from_secs(60),
    );
    let msg = ran.assert_refused();
    assert!(msg.contains("may use 1 MiB"), "{msg}");
    assert!(!msg.contains("labels"), "{msg}");

    let text = bundled_gripper_with("max_extension", "100000000");
    let gripper = write(dir.path(), "long.toml", &text);
    let out = dir.path().join("long.graph");
    let ran = run_limited(
        &[
            "build",
            "--gripper",
            s(&gripper),
            "--out",
            s(&out),
            "--no-labels",
        ],
        Duration::from_secs(180),
    );
    assert_eq!(ran.assert_clean(), 0, "{}", ran.stderr);
    let grip = Gripper::from_toml_str(&text, "gripper").expect("valid gripper");
    let lib = planner_core::grasp::enumerate(&poly, &grip);
    let g = Graph::open(&out).expect("open");
    assert_eq!(g.num_configs(), lib.configs.len());
    assert!(g.num_configs() > 0);
}

/// A server refuses, before it allocates its copy, a graph file larger than the memory it
/// may use: under the 8 GiB limit a 9 GiB file (sparse: it takes no disk, and its content
/// is never read) is refused at once with one message naming it and both sizes, instead
/// of the kernel killing the server once the copy outgrows the machine.
#[test]
fn a_graph_larger_than_the_memory_available_is_refused_by_the_server() {
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = dir.path().join("huge.graph");
    std::fs::File::create(&graph)
        .and_then(|f| f.set_len(9 << 30))
        .expect("sparse file");
    let service = unique_service("too-large");
    let ran = run_limited(
        &["serve", "--graph", s(&graph), "--service", &service],
        Duration::from_secs(30),
    );
    let msg = ran.assert_refused();
    assert!(msg.contains(s(&graph)), "{msg}");
    // 9 GiB and a sixty-fourth for the index; available: at most the limit.
    assert!(
        msg.contains("cannot be read into memory: it needs about 9.1 GiB, and "),
        "{msg}"
    );
}

/// The zero-configuration message names the condition that failed: for a tetrahedron of
/// 1 mm no three pin cells of the grid reach three faces (the library agrees: face
/// triples but no layers), and nothing is said about vertical sides.
#[test]
fn zero_configurations_of_a_small_tetrahedron_name_the_pin_spacing() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let bundled = include_str!("../../../assets/tetrahedron.obj");
    let mut small = String::new();
    for line in bundled.lines() {
        match line.strip_prefix("v ") {
            Some(xyz) => {
                let v: Vec<f64> = xyz
                    .split_whitespace()
                    .map(|t| t.parse::<f64>().expect("a coordinate") / 35.0)
                    .collect();
                small.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
            }
            None => {
                small.push_str(line);
                small.push('\n');
            }
        }
    }
    let mesh = write(dir.path(), "tiny.obj", &small);
    let out = dir.path().join("tiny.graph");
    let ran = run_planner(
        &[
            "build",
            "--object",
            s(&mesh),
            "--out",
            s(&out),
            "--no-labels",
        ],
        Duration::from_secs(60),
    );
    assert_eq!(ran.assert_clean(), 0, "{}", ran.stderr);
    let poly = Polyhedron::from_obj_str(&small, "tiny").expect("valid mesh");
    let lib = planner_core::grasp::enumerate(&poly, &Gripper::bundled());
    assert!(lib.configs.is_empty() && lib.stats.face_triples > 0 && lib.stats.layers == 0);
    let line = ran
        .stdout
        .lines()
        .find(|l| l.starts_with("No immobilizing configuration"))
        .unwrap_or_else(|| panic!("no zero-configuration message:\n{}", ran.stdout));
    assert!(line.contains("pin cells"), "{line}");
    assert!(line.contains("pitch of 10"), "{line}");
    assert!(
        !line.contains("cube") && !line.contains("vertical"),
        "{line}"
    );
}

// ---------------------------------------------------------------------------------------
// Build: interrupted
// ---------------------------------------------------------------------------------------

/// The temporary files of writers of `out` in its directory.
fn temps_of(out: &Path) -> Vec<PathBuf> {
    let name = out
        .file_name()
        .expect("a file name")
        .to_string_lossy()
        .into_owned();
    let prefix = format!(".{name}.");
    let dir = out.parent().expect("a directory");
    std::fs::read_dir(dir)
        .expect("read the directory")
        .flatten()
        .filter(|e| {
            let f = e.file_name().to_string_lossy().into_owned();
            f.starts_with(&prefix) && f.ends_with(".tmp")
        })
        .map(|e| e.path())
        .collect()
}

/// Starts `planner build --no-labels --out out` (the default: a 51 MB file whose write
/// takes a few hundred milliseconds) and returns it once its temporary file exists, or
/// `None` if the build finished before one was seen.
fn build_caught_writing(out: &Path) -> Option<Child> {
    let mut child = Command::new(planner())
        .args(["build", "--no-labels", "--out", s(out)])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start planner build");
    let started = Instant::now();
    loop {
        if !temps_of(out).is_empty() {
            return Some(child);
        }
        if child.try_wait().expect("wait").is_some() {
            return None;
        }
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "the build did not reach its write in 2 minutes"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn send(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{sig}"))
        .arg(child.id().to_string())
        .status()
        .expect("run kill")
        .success();
    assert!(ok, "kill -{sig} {}", child.id());
}

/// The fourth repro: interrupted builds left a `.F.<pid>.0.tmp` of 10-27 MB.
/// SIGINT and SIGTERM during the write remove it (and end the build with 128 + the
/// signal); SIGKILL cannot, and the next build to the same file removes what the killed
/// one left. Each signal is sent while the temporary file is there (the test retries a
/// build that finished before it could).
#[test]
fn interrupted_builds_leave_no_temporary_file() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("d.graph");
    for (sig, number) in [("INT", 2), ("TERM", 15)] {
        let mut interrupted = false;
        for _attempt in 0..3 {
            let Some(mut child) = build_caught_writing(&out) else {
                continue;
            };
            send(&child, sig);
            let status = child.wait().expect("wait");
            // 0: the rename came first; the build was done, and its temporary file gone.
            assert!(
                status.code() == Some(128 + number) || status.success(),
                "SIG{sig}: {status}"
            );
            assert!(
                temps_of(&out).is_empty(),
                "SIG{sig} left {:?}",
                temps_of(&out)
            );
            if !status.success() {
                interrupted = true;
                break;
            }
        }
        assert!(interrupted, "SIG{sig} never reached a build while it wrote");
    }

    let mut left = Vec::new();
    for _attempt in 0..3 {
        let Some(mut child) = build_caught_writing(&out) else {
            continue;
        };
        child.kill().expect("SIGKILL");
        child.wait().expect("wait");
        left = temps_of(&out);
        if !left.is_empty() {
            break;
        }
    }
    assert!(
        !left.is_empty(),
        "SIGKILL never reached a build while it wrote"
    );
    // The next build to the same file (a small gripper, to be quick) removes it.
    let gripper = write(
        dir.path(),
        "g3.toml",
        &bundled_gripper_with("grid", "[3, 3]"),
    );
    let ran = run_planner(
        &[
            "build",
            "--gripper",
            s(&gripper),
            "--out",
            s(&out),
            "--no-labels",
        ],
        Duration::from_secs(60),
    );
    assert_eq!(ran.assert_clean(), 0, "{}", ran.stderr);
    assert!(
        temps_of(&out).is_empty(),
        "still there: {:?}",
        temps_of(&out)
    );
    for p in &left {
        assert!(!p.exists(), "{} not removed", p.display());
    }
    Graph::open(&out).expect("the new build's file");
}

// ---------------------------------------------------------------------------------------
// Closed pipes, absurd poses, messages
// ---------------------------------------------------------------------------------------

/// A pair of the default graph with a plan of at least `steps` steps.
fn plan_pair(graph: &Graph, steps: usize) -> (u32, u32) {
    let mut searcher = Searcher::new(graph);
    let n = graph.num_configs() as u32;
    for from in (0..n).step_by(97) {
        for to in (0..n).step_by(89) {
            if let Ok(p) = searcher.plan(from, to, None) {
                if p.path.len() > steps {
                    return (from, to);
                }
            }
        }
    }
    panic!("no plan of {steps} steps in the default graph")
}

/// The issue's fifth repro: `planner plan ... | head -1` panicked with "failed printing to
/// stdout: Broken pipe" (exit 101). Every printing command, its reader gone before it
/// writes, exits 0 and says nothing; and the shell pipeline itself.
#[test]
fn commands_exit_quietly_when_their_reader_closes_the_pipe() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let default = e2e_tests::default_graph();
    let graph = s(&default.path);
    let (from, to) = plan_pair(&default.graph, 3);
    let (from, to) = (from.to_string(), to.to_string());
    let export = dir.path().join("export");
    let built = dir.path().join("b.graph");
    let gripper = write(
        dir.path(),
        "g3.toml",
        &bundled_gripper_with("grid", "[3, 3]"),
    );
    let commands: Vec<Vec<&str>> = vec![
        vec!["plan", "--graph", graph, "--from", &from, "--to", &to],
        vec![
            "plan", "--graph", graph, "--from", &from, "--to", &to, "--json",
        ],
        vec!["capture", "--graph", graph, "--pose", "0,20,20,1"],
        vec![
            "build",
            "--gripper",
            s(&gripper),
            "--out",
            s(&built),
            "--no-labels",
        ],
        vec![
            "build",
            "--gripper",
            s(&gripper),
            "--out",
            s(&built),
            "--json",
        ],
        vec!["export", "--graph", graph, "--out", s(&export)],
        vec!["--help"],
        vec!["plan", "--help"],
    ];
    for args in &commands {
        let mut child = Command::new(planner())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start planner");
        // The reader is gone before the command prints anything.
        drop(child.stdout.take());
        let err = reader(child.stderr.take());
        let status = child.wait().expect("wait");
        let err = err.join().unwrap_or_default();
        assert!(status.code().is_some(), "{args:?}: killed by {status}");
        assert!(
            status.success() || status.code() == Some(1),
            "{args:?}: {status}: {err}"
        );
        assert!(
            !err.contains("Broken pipe") && !err.contains("panicked"),
            "{args:?}: {err}"
        );
        if status.success() {
            assert!(err.trim().is_empty(), "{args:?}: said {err}");
        }
    }

    // As typed in a shell: `planner plan ... | head -1`.
    let mut planner_child = Command::new(planner())
        .args(["plan", "--graph", graph, "--from", &from, "--to", &to])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start planner");
    let pipe = planner_child.stdout.take().expect("stdout");
    let head = Command::new("head")
        .arg("-1")
        .stdin(Stdio::from(pipe))
        .stdout(Stdio::piped())
        .output()
        .expect("run head");
    let err = reader(planner_child.stderr.take());
    let status = planner_child.wait().expect("wait");
    let err = err.join().unwrap_or_default();
    assert!(status.success(), "planner plan | head -1: {status}: {err}");
    assert!(err.trim().is_empty(), "{err}");
    assert_eq!(String::from_utf8_lossy(&head.stdout).lines().count(), 1);
}

/// The sixth repro: `--goal-pose 0,1e100,1e100,0` planned to configuration 0.
/// Absurd and non-finite coordinates are refused (exit 2) naming the field, in process
/// and by a server.
#[test]
fn absurd_poses_are_refused_naming_the_field() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let default = e2e_tests::default_graph();
    let graph = s(&default.path);
    let cases: [(&[&str], &str); 5] = [
        (
            &["--from", "0", "--goal-pose", "0,1e100,1e100,0"],
            "x 1e100",
        ),
        (&["--from", "0", "--goal-pose", "0,1,-1e300,0"], "y -1e300"),
        (&["--from-pose", "0,1e100,0,0", "--to", "1"], "x 1e100"),
        (
            &["--from", "0", "--goal-pose", "0,nan,1,0"],
            "X must be finite",
        ),
        (
            &["--from", "0", "--goal-pose", "0,1,inf,0"],
            "Y must be finite",
        ),
    ];
    for (args, field) in cases {
        let mut all = vec!["plan", "--graph", graph];
        all.extend_from_slice(args);
        let ran = run_planner(&all, Duration::from_secs(60));
        assert_eq!(ran.assert_clean(), 2, "{args:?}: {}", ran.stdout);
        assert!(ran.stderr.contains(field), "{args:?}: {}", ran.stderr);
        assert!(
            ran.stdout.trim().is_empty(),
            "{args:?}: printed {}",
            ran.stdout
        );
    }

    // The same question asked of a server.
    let service = unique_service("absurd-pose");
    let _server = start_server(&default.path, &service, dir.path());
    let ran = run_planner(
        &[
            "query",
            "--service",
            &service,
            "--from",
            "0",
            "--goal-pose",
            "0,1e100,1e100,0",
        ],
        Duration::from_secs(60),
    );
    let msg = ran.assert_refused();
    assert!(
        msg.contains("1e100") && msg.contains("off the plate"),
        "{msg}"
    );
}

/// The seventh repro: errors that repeated themselves. A missing file gives one
/// line naming it once, from every command, `serve` included.
#[test]
fn every_error_is_one_message() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let p = |name: &str| dir.path().join(name).display().to_string();
    let (graph, obj, toml, out) = (
        p("missing.graph"),
        p("missing.obj"),
        p("missing.toml"),
        p("out.graph"),
    );
    let cases: Vec<Vec<&str>> = vec![
        vec!["plan", "--graph", &graph, "--from", "0", "--to", "1"],
        vec!["export", "--graph", &graph, "--out", s(dir.path())],
        vec!["serve", "--graph", &graph, "--service", "e2e/never/served"],
        vec!["build", "--gripper", &toml, "--out", &out],
        vec!["build", "--object", &obj, "--out", &out],
    ];
    for args in cases {
        let ran = run_planner(&args, Duration::from_secs(60));
        let code = ran.assert_clean();
        assert_ne!(code, 0, "{args:?} succeeded");
        let line = assert_one_message(&ran.what, &ran.stderr);
        assert!(
            line.contains("No such file or directory"),
            "{args:?}: says why: {line}"
        );
        assert_eq!(
            line.matches("missing.").count(),
            1,
            "{args:?}: the file named once: {line}"
        );
    }

    // A directory that cannot be made: the reason once, not once per cause.
    let file = write(dir.path(), "a-file", "");
    let default = e2e_tests::default_graph();
    let under = file.join("export");
    let ran = run_planner(
        &["export", "--graph", s(&default.path), "--out", s(&under)],
        Duration::from_secs(60),
    );
    let line = ran.assert_refused();
    assert_eq!(line.matches("Not a directory").count(), 1, "{line}");

    // A graph whose records the capture index cannot read (a face the object lacks).
    let bad = dir.path().join("unindexable.graph");
    let grip = Gripper::from_toml_str(&bundled_gripper_with("grid", "[3, 3]"), "g3")
        .expect("valid gripper");
    let built = planner_core::pipeline::build(
        &Polyhedron::bundled(),
        &grip,
        ("bundled tetrahedron", "g3"),
        planner_core::pipeline::EdgeMethod::Dominance,
        &Quiet,
    );
    let mut configs = built.enumeration.configs.clone();
    configs[0].faces[2] = 9;
    let data = GraphData {
        meta: &built.meta,
        configs: &configs,
        edges: &built.edges,
    };
    write_graph(&bad, &data).expect("write the damaged graph");
    assert!(CaptureIndex::new(&Graph::open(&bad).expect("open")).is_err());
    for args in [
        vec!["plan", "--graph", s(&bad), "--from", "0", "--to", "1"],
        vec!["serve", "--graph", s(&bad), "--service", "e2e/never/served"],
    ] {
        let ran = run_planner(&args, Duration::from_secs(60));
        let line = ran.assert_refused();
        assert!(line.contains("cannot index its configurations"), "{line}");
        assert_eq!(line.matches("names face").count(), 1, "{line}");
    }
}

// ---------------------------------------------------------------------------------------
// Serve: the file changed under the server
// ---------------------------------------------------------------------------------------

/// Builds the bundled tetrahedron on the bundled gripper with `changes`, in process,
/// into `path`; the graph.
fn build_graph(path: &Path, changes: &[(&str, &str)]) -> Graph {
    let text = gripper_with(changes);
    let grip = Gripper::from_toml_str(&text, "gripper").expect("valid gripper");
    let built = planner_core::pipeline::build(
        &Polyhedron::bundled(),
        &grip,
        ("bundled tetrahedron", "test gripper"),
        planner_core::pipeline::EdgeMethod::Dominance,
        &Quiet,
    );
    let data = GraphData {
        meta: &built.meta,
        configs: &built.enumeration.configs,
        edges: &built.edges,
    };
    write_graph(path, &data).expect("write the graph");
    Graph::open(path).expect("open the graph")
}

/// The graphs a reply may come from, by hash.
struct Known {
    graphs: Vec<Graph>,
}

impl Known {
    /// Asks `from -> to` and checks the reply against the library on the graph whose hash
    /// it carries, which must be one of `allowed`; a refusal must be the library's refusal
    /// on one of them. Returns the hash (0 for a refusal).
    fn check(&self, client: &mut PlannerClient, allowed: &[u64], from: u32, to: u32) -> u64 {
        let reply = client.plan(from, Goal::Config(to), None);
        let graphs: Vec<&Graph> = self
            .graphs
            .iter()
            .filter(|g| allowed.contains(&g.graph_hash()))
            .collect();
        match reply {
            Ok(reply) => {
                let g = graphs
                    .iter()
                    .find(|g| g.graph_hash() == reply.graph_hash)
                    .unwrap_or_else(|| {
                        panic!(
                            "{from} -> {to}: answered from graph {:016x}, not one of {allowed:x?}",
                            reply.graph_hash
                        )
                    });
                let lib = Searcher::new(g)
                    .plan(from, to, None)
                    .unwrap_or_else(|e| panic!("{from} -> {to}: served a plan, library: {e}"));
                // As long as the library's (ties may pick another plan), and a path of
                // that graph's edges from `from` to `to`.
                let path = reply.path();
                assert_eq!(path.len(), lib.path.len(), "{from} -> {to}");
                assert_eq!(path.first(), Some(&from));
                assert_eq!(path.last(), Some(&to));
                for w in path.windows(2) {
                    assert!(
                        g.successors(w[0]).contains(&w[1]),
                        "{from} -> {to}: {} -> {} is no edge of {:016x}",
                        w[0],
                        w[1],
                        reply.graph_hash
                    );
                }
                reply.graph_hash
            }
            Err(ClientError::Rejected(r)) => {
                let agrees = graphs
                    .iter()
                    .any(|g| match Searcher::new(g).plan(from, to, None) {
                        Err(e) => plan_error_status(&e, u32::MAX) == (r.status, r.detail),
                        Ok(_) => false,
                    });
                assert!(
                    agrees,
                    "{from} -> {to}: refused {r:?}, no allowed graph does"
                );
                0
            }
            Err(e) => panic!("{from} -> {to}: the server did not answer: {e}"),
        }
    }

    /// Many pairs, all answered from `hash`.
    fn all_from(&self, client: &mut PlannerClient, hash: u64, n: u32) {
        for i in 0..200u32 {
            let (from, to) = (i * 7 % n, (i * 31 + 3) % n);
            let got = self.check(client, &[hash], from, to);
            assert!(got == hash || got == 0, "{from} -> {to}: from {got:016x}");
        }
    }
}

/// Waits until the server answers Info with `hash`.
fn wait_for_hash(client: &mut PlannerClient, hash: u64, what: &str) {
    let t0 = Instant::now();
    loop {
        match client.info() {
            Ok(info) if info.graph_hash == hash => return,
            Ok(_) => {}
            Err(e) => panic!("{what}: the server did not answer: {e}"),
        }
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "{what}: the new graph was not served within 15 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until the server's log has more than `before` failed reloads; the count.
fn wait_for_failed_reload(server: &crate::server::Proc, before: usize, what: &str) -> usize {
    let t0 = Instant::now();
    loop {
        let n = server
            .stderr()
            .matches("still serving the old graph")
            .count();
        if n > before {
            return n;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "{what}: the server never looked at the changed file: {}",
            server.stderr()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The third repro: `cp other.graph served.graph` or `: > served.graph` killed
/// `planner serve` with SIGBUS, and a same-size overwrite made it answer wrongly. Here the
/// served file is overwritten in place by a copy of another graph, truncated to nothing,
/// copied back, damaged in place at the same size and overwritten in place by another
/// graph of the same size, while a second client asks all along. Every answer is the
/// library's on the graph it says it came from, which is the one validated before or the
/// new one once validated; content that does not validate is never served.
#[test]
fn a_served_file_overwritten_or_truncated_in_place_keeps_the_server_answering_rightly() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let (a_path, b_path, c_path) = (
        dir.path().join("a.graph"),
        dir.path().join("b.graph"),
        dir.path().join("c.graph"),
    );
    let a = build_graph(&a_path, &[("grid", "[3, 3]")]);
    let b = build_graph(&b_path, &[("grid", "[4, 4]")]);
    // The same configurations and edges as a, another jaw speed in the metadata: another
    // graph of a's size.
    let c = build_graph(&c_path, &[("grid", "[3, 3]"), ("jaw_speed", "25.0")]);
    let (na, nb) = (a.num_configs() as u32, b.num_configs() as u32);
    assert!(na > 10 && nb > na);
    let (ha, hb, hc) = (a.graph_hash(), b.graph_hash(), c.graph_hash());
    assert!(ha != hb && ha != hc && hb != hc);
    let a_bytes = std::fs::read(&a_path).expect("read a");
    let c_bytes = std::fs::read(&c_path).expect("read c");
    assert_eq!(a_bytes.len(), c_bytes.len(), "c must be the size of a");
    let known = Arc::new(Known {
        graphs: vec![a, b, c],
    });

    let live = dir.path().join("served.graph");
    std::fs::copy(&a_path, &live).expect("install a");
    let service = unique_service("in-place");
    let server = start_server(&live, &service, dir.path());
    let mut client = connect(&service);
    wait_for_hash(&mut client, ha, "start");

    // A second client asks all along; any graph that is ever installed may answer it.
    let stop = Arc::new(AtomicBool::new(false));
    let answered = Arc::new(AtomicU64::new(0));
    let background = {
        let (stop, answered, known, service) = (
            stop.clone(),
            answered.clone(),
            known.clone(),
            service.clone(),
        );
        std::thread::spawn(move || {
            let mut c = connect(&service);
            let mut i = 0u32;
            while !stop.load(Ordering::Relaxed) {
                let (from, to) = (i * 13 % na, (i * 17 + 1) % na);
                known.check(&mut c, &[ha, hb, hc], from, to);
                answered.fetch_add(1, Ordering::Relaxed);
                i = i.wrapping_add(1);
            }
        })
    };

    // `cp b.graph served.graph`: copied over in place (same inode, truncated, rewritten).
    std::fs::copy(&b_path, &live).expect("cp b over the served file");
    wait_for_hash(&mut client, hb, "cp over the file");
    known.all_from(&mut client, hb, nb);

    // `: > served.graph`: truncated to nothing. b keeps answering.
    let failed = server
        .stderr()
        .matches("still serving the old graph")
        .count();
    std::fs::OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(&live)
        .expect("truncate the served file");
    let failed = wait_for_failed_reload(&server, failed, "truncation");
    known.all_from(&mut client, hb, nb);
    assert_eq!(client.info().expect("info").graph_hash, hb);

    // Copied back: a once it validates.
    std::fs::copy(&a_path, &live).expect("cp a over the served file");
    wait_for_hash(&mut client, ha, "cp back");

    // Damaged in place at the same size (one byte in the middle): still a.
    let file = std::fs::OpenOptions::new()
        .write(true)
        .open(&live)
        .expect("open the served file for writing");
    let mid = a_bytes.len() / 2;
    file.write_all_at(&[a_bytes[mid] ^ 0x5a], mid as u64)
        .expect("damage the served file");
    wait_for_failed_reload(&server, failed, "same-size damage");
    known.all_from(&mut client, ha, na);

    // Overwritten in place by another graph of the same size: c once it validates.
    file.write_all_at(&c_bytes, 0).expect("overwrite in place");
    drop(file);
    wait_for_hash(&mut client, hc, "same-size overwrite");
    known.all_from(&mut client, hc, na);

    stop.store(true, Ordering::Relaxed);
    background
        .join()
        .expect("the background client's answers were right");
    assert!(answered.load(Ordering::Relaxed) > 0);
    let mut server = server;
    assert!(
        server.wait_exit(Duration::ZERO).is_none(),
        "the server died: {}",
        server.stderr()
    );
    let log = server.stderr();
    assert!(log.contains("changed on disk"), "{log}");
}
