//! The contract with integrators (`docs/api.md`): the C client library and its example
//! against a real server, and what the command lines promise scripts — exit statuses
//! 0/1/2/3, one status vocabulary, `schema_version` in every JSON document, one shape of
//! a configuration, graph hashes as hex, angles wrapped, a quiet end on a closed pipe.
//!
//! The C example is compiled here with the system's `cc` against the header under
//! `clients/c/include` and the library the test command builds
//! (`target/<profile>/libplanner_client.{so,a}`), then run as a process.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use planner_core::search::far_pair;
use planner_server::client::PlannerClient;
use serde_json::Value;

use e2e_tests::{default_graph, profile_dir, serial, unique_service, workspace_bin};

/// The default service of a server this file starts.
fn service(tag: &str) -> String {
    unique_service("e2e/contract", tag)
}

fn planner() -> PathBuf {
    workspace_bin("planner", "PLANNER_BIN")
}

fn bridge() -> PathBuf {
    workspace_bin("gripper-bridge", "GRIPPER_BRIDGE_BIN")
}

/// A server process and its service, killed and reaped when dropped (also when a test
/// panics), and its doorbell removed.
struct Server(Child, String);

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
        e2e_tests::remove_doorbell(&self.1);
    }
}

fn start_server(graph: &Path, service: &str) -> Server {
    let child = Command::new(planner())
        .args(["serve", "--service", service, "--graph"])
        .arg(graph)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn planner serve");
    let mut server = Server(child, service.to_string());
    let start = Instant::now();
    loop {
        if let Ok(mut c) = PlannerClient::connect(service, Duration::from_millis(200)) {
            if c.info().is_ok() {
                return server;
            }
        }
        if let Ok(Some(status)) = server.0.try_wait() {
            panic!("planner serve exited early: {status}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "planner serve did not come up"
        );
    }
}

fn run(program: &Path, args: &[&str]) -> Output {
    Command::new(program)
        .args(args)
        .stdin(Stdio::null())
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", program.display()))
}

/// The exit status and the JSON document on standard output, checked for what every
/// document carries: `schema_version` 1 and a `status` name.
fn json_run(program: &Path, args: &[&str]) -> (i32, Value) {
    let out = run(program, args);
    let code = out.status.code().expect("exited, not killed by a signal");
    let text = String::from_utf8_lossy(&out.stdout);
    let doc: Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| {
        panic!(
            "{} {args:?}: stdout is not one JSON document ({e}): {text:?}; stderr: {}",
            program.display(),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert_eq!(doc["schema_version"], 1, "{args:?}: {doc}");
    assert!(doc["status"].is_string(), "{args:?}: {doc}");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    (code, doc)
}

fn status(doc: &Value) -> &str {
    doc["status"].as_str().unwrap_or("")
}

/// A configuration in another base face's part of the graph than `id`'s: no plan can
/// reach it (edges never change the base face).
fn on_another_base_face(id: u32) -> u32 {
    let g = &default_graph().graph;
    let base = g.config(id).expect("a configuration").base_face;
    (0..g.num_configs() as u32)
        .find(|&i| g.config(i).is_some_and(|c| c.base_face != base))
        .expect("the default graph has several base faces")
}

// ---------------------------------------------------------------------------------------
// The C client
// ---------------------------------------------------------------------------------------

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ lies in the workspace")
        .to_path_buf()
}

/// Compiles `clients/c/examples/plan.c` into `out`, linked against the shared library
/// (`static_link` false) or the static one.
fn compile_example(out: &Path, static_link: bool) {
    let lib_dir = profile_dir();
    let lib = lib_dir.join(if static_link {
        "libplanner_client.a"
    } else {
        "libplanner_client.so"
    });
    assert!(
        lib.is_file(),
        "{} not found: build it with the test command (cargo build --profile ci \
         --workspace --lib --bins --tests)",
        lib.display()
    );
    let root = repo_root();
    let mut cc = Command::new("cc");
    cc.args(["-std=c11", "-O2", "-Wall", "-Wextra", "-Werror"])
        .arg("-I")
        .arg(root.join("clients/c/include"))
        .arg(root.join("clients/c/examples/plan.c"))
        .arg("-o")
        .arg(out);
    if static_link {
        // The system libraries a Rust static library needs (`rustc --print
        // native-static-libs`).
        cc.arg(&lib).args([
            "-lgcc_s",
            "-lutil",
            "-lrt",
            "-lpthread",
            "-lm",
            "-ldl",
            "-lc",
        ]);
    } else {
        cc.arg("-L")
            .arg(&lib_dir)
            .arg("-lplanner_client")
            .arg(format!("-Wl,-rpath,{}", lib_dir.display()));
    }
    let result = cc.output().expect("run cc (a C compiler is needed)");
    assert!(
        result.status.success(),
        "cc failed: {}",
        String::from_utf8_lossy(&result.stderr)
    );
}

#[test]
fn the_c_example_plans_exactly_as_planner_plan_does() {
    let _guard = serial();
    let dg = default_graph();
    let graph = dg.path.to_str().expect("UTF-8 path");
    let (from, to, steps) = far_pair(&dg.graph, 30).expect("a plannable pair");
    assert!(steps >= 2, "a pair worth planning");
    let dir = tempfile::tempdir().expect("temporary directory");
    let shared = dir.path().join("plan");
    let fixed = dir.path().join("plan-static");
    compile_example(&shared, false);
    compile_example(&fixed, true);

    let svc = service("c");
    let _server = start_server(&dg.path, &svc);
    let (from_s, to_s) = (from.to_string(), to.to_string());
    let (code, reference) = json_run(
        &planner(),
        &[
            "plan", "--graph", graph, "--from", &from_s, "--to", &to_s, "--json",
        ],
    );
    assert_eq!((code, status(&reference)), (0, "ok"), "{reference}");
    assert_eq!(reference["steps"], steps);

    for program in [&shared, &fixed] {
        let out = run(program, &[&svc, &from_s, &to_s]);
        assert!(
            out.status.success(),
            "{}: {}",
            program.display(),
            String::from_utf8_lossy(&out.stderr)
        );
        let doc: Value = serde_json::from_slice(&out.stdout).expect("the example prints JSON");
        assert_eq!(doc["status"], "ok");
        assert_eq!(doc["steps"], reference["steps"]);
        assert_eq!(doc["path"], reference["path"]);
        assert_eq!(doc["graph_hash"], reference["graph_hash"]);
        // Every field of every configuration (the example prints doubles with 17
        // significant digits, enough to name each double).
        let mine = doc["configurations"].as_array().expect("configurations");
        let theirs = reference["configurations"]
            .as_array()
            .expect("configurations");
        assert_eq!(mine.len(), theirs.len());
        for (m, t) in mine.iter().zip(theirs) {
            for (key, value) in m.as_object().expect("an object") {
                // Numbers as doubles: C prints 20 where serde_json prints 20.0. Both print
                // enough digits to name one double, but serde_json's default parser (without
                // its `float_roundtrip` feature) may land one unit in the last place off.
                match (value.as_f64(), t[key].as_f64()) {
                    (Some(a), Some(b)) => assert!(
                        a.to_bits().abs_diff(b.to_bits()) <= 1,
                        "configuration {} field {key}: {a} against {b}",
                        t["id"]
                    ),
                    _ => assert_eq!(value, &t[key], "configuration {} field {key}", t["id"]),
                }
                if key == "theta" {
                    let th = value.as_f64().expect("a number");
                    assert!(th > -std::f64::consts::PI && th <= std::f64::consts::PI);
                }
            }
        }
    }

    // Refusals: the status name and the command line's exit status, from the C side.
    let other = on_another_base_face(from).to_string();
    for (args, code, name) in [
        (
            vec![svc.as_str(), &from_s, &other],
            1,
            "unreachable_other_base_face",
        ),
        (
            vec![svc.as_str(), &from_s, "4000000000"],
            2,
            "unknown_config",
        ),
        (
            vec!["e2e/contract/nobody-here", &from_s, &to_s],
            3,
            "no_server",
        ),
    ] {
        let out = run(&shared, &args);
        let doc: Value = serde_json::from_slice(&out.stdout).expect("the example prints JSON");
        assert_eq!(doc["status"], name, "{args:?}");
        assert_eq!(out.status.code(), Some(code), "{args:?}: {doc}");
        assert!(!out.stderr.is_empty(), "the reason is on standard error");
    }
}

// ---------------------------------------------------------------------------------------
// The command lines
// ---------------------------------------------------------------------------------------

#[test]
fn exit_statuses_and_status_names_follow_the_contract() {
    let _guard = serial();
    let dg = default_graph();
    let graph = dg.path.to_str().expect("UTF-8 path");
    let (from, to, steps) = far_pair(&dg.graph, 30).expect("a plannable pair");
    let (from_s, to_s) = (from.to_string(), to.to_string());
    let other = on_another_base_face(from).to_string();
    let short = (steps - 1).to_string();
    let dir = tempfile::tempdir().expect("temporary directory");
    let garbage = dir.path().join("garbage.graph");
    std::fs::write(&garbage, b"not a graph").expect("write");
    let garbage = garbage.to_str().expect("UTF-8");
    let svc = service("exit");
    let _server = start_server(&dg.path, &svc);

    let p = planner();
    let b = bridge();
    let cases: Vec<(&Path, Vec<&str>, i32, &str)> = vec![
        // 0: a plan, in process and from the server.
        (
            &p,
            vec!["plan", "--graph", graph, "--from", &from_s, "--to", &to_s],
            0,
            "ok",
        ),
        (
            &p,
            vec!["query", "--service", &svc, "--from", &from_s, "--to", &to_s],
            0,
            "ok",
        ),
        (&p, vec!["query", "--service", &svc, "--info"], 0, "ok"),
        (
            &b,
            vec![
                "schedule", "--graph", graph, "--from", &from_s, "--to", &to_s,
            ],
            0,
            "ok",
        ),
        // 1: a valid question without a plan.
        (
            &p,
            vec!["plan", "--graph", graph, "--from", &from_s, "--to", &other],
            1,
            "unreachable_other_base_face",
        ),
        (
            &p,
            vec![
                "query",
                "--service",
                &svc,
                "--from",
                &from_s,
                "--to",
                &other,
            ],
            1,
            "unreachable_other_base_face",
        ),
        (
            &p,
            vec![
                "plan",
                "--graph",
                graph,
                "--from",
                &from_s,
                "--to",
                &to_s,
                "--max-steps",
                &short,
            ],
            1,
            "step_limit_exceeded",
        ),
        (
            &p,
            vec![
                "query",
                "--service",
                &svc,
                "--from",
                &from_s,
                "--to",
                &to_s,
                "--max-steps",
                &short,
            ],
            1,
            "step_limit_exceeded",
        ),
        (
            &b,
            vec![
                "schedule", "--graph", graph, "--from", &from_s, "--to", &other,
            ],
            1,
            "unreachable_other_base_face",
        ),
        // 2: a bad request or input.
        (
            &p,
            vec![
                "plan",
                "--graph",
                graph,
                "--from",
                &from_s,
                "--to",
                "4000000000",
            ],
            2,
            "unknown_config",
        ),
        (
            &p,
            vec![
                "query",
                "--service",
                &svc,
                "--from",
                &from_s,
                "--to",
                "4000000000",
            ],
            2,
            "unknown_config",
        ),
        (
            &p,
            vec!["query", "--service", &svc, "--describe", "4000000000"],
            2,
            "unknown_config",
        ),
        (
            &p,
            vec![
                "plan",
                "--graph",
                "/nonexistent/g.graph",
                "--from",
                "0",
                "--to",
                "1",
            ],
            2,
            "bad_input",
        ),
        (
            &p,
            vec!["plan", "--graph", garbage, "--from", "0", "--to", "1"],
            2,
            "bad_input",
        ),
        (
            &b,
            vec!["schedule", "--graph", garbage, "--from", "0", "--to", "1"],
            2,
            "bad_input",
        ),
        (
            &b,
            vec![
                "schedule",
                "--graph",
                graph,
                "--from",
                "4000000000",
                "--to",
                "1",
            ],
            2,
            "unknown_config",
        ),
        // 3: the service cannot be reached.
        (
            &p,
            vec![
                "query",
                "--service",
                "e2e/contract/nobody",
                "--timeout-ms",
                "200",
                "--from",
                "0",
                "--to",
                "1",
            ],
            3,
            "no_server",
        ),
        (
            &p,
            vec![
                "query",
                "--service",
                "e2e/contract/nobody",
                "--timeout-ms",
                "200",
                "--info",
            ],
            3,
            "no_server",
        ),
        (
            &b,
            vec![
                "run",
                "--service",
                "e2e/contract/nobody",
                "--connect-timeout-ms",
                "200",
                "--from",
                "0",
                "--to",
                "1",
            ],
            3,
            "no_server",
        ),
    ];
    for (program, mut args, code, name) in cases {
        args.push("--json");
        if args[0] == "schedule" {
            // `schedule` always prints JSON and has no --json.
            args.pop();
        }
        let (got, doc) = json_run(program, &args);
        assert_eq!(
            (got, status(&doc)),
            (code, name),
            "{} {args:?}: {doc}",
            program.display()
        );
        if code != 0 {
            assert!(doc["error"].is_string(), "{args:?}: the reason: {doc}");
        }
    }

    // Usage errors are 2 too, with clap's message and no JSON; help and version are 0.
    for args in [
        vec!["plan", "--graph", graph, "--from", "0"],
        vec!["plan", "--graph", graph, "--from", "x", "--to", "1"],
        vec![
            "plan",
            "--graph",
            graph,
            "--from",
            "0",
            "--to",
            "1",
            "--max-steps",
            "0",
        ],
        vec!["query", "--from", "0", "--to", "1", "--max-steps", "0"],
        vec!["no-such-command"],
    ] {
        let out = run(&p, &args);
        assert_eq!(out.status.code(), Some(2), "planner {args:?}");
        assert!(!out.stderr.is_empty(), "planner {args:?} says why");
    }
    for args in [vec!["--help"], vec!["--version"], vec!["plan", "--help"]] {
        assert_eq!(run(&p, &args).status.code(), Some(0), "planner {args:?}");
    }
    // Completions and the manual page name every subcommand.
    for (args, marker) in [
        (vec!["completions", "bash"], "complete -F"),
        (vec!["man"], ".TH"),
    ] {
        let out = run(&p, &args);
        assert_eq!(out.status.code(), Some(0), "planner {args:?}");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(marker), "planner {args:?}");
        for sub in ["build", "plan", "serve", "query", "capture"] {
            assert!(text.contains(sub), "planner {args:?} mentions {sub}");
        }
    }
    assert_eq!(
        run(&p, &["completions", "no-such-shell"]).status.code(),
        Some(2)
    );
    let out = run(
        &b,
        &[
            "schedule",
            "--graph",
            graph,
            "--from",
            "0",
            "--to",
            "1",
            "--max-steps",
            "0",
        ],
    );
    assert_eq!(out.status.code(), Some(2), "gripper-bridge --max-steps 0");
}

#[test]
fn json_documents_share_one_shape_of_a_configuration_hash_and_angle() {
    let _guard = serial();
    let dg = default_graph();
    let graph = dg.path.to_str().expect("UTF-8 path");
    let (from, to, _) = far_pair(&dg.graph, 30).expect("a plannable pair");
    let (from_s, to_s) = (from.to_string(), to.to_string());
    let svc = service("shape");
    let _server = start_server(&dg.path, &svc);
    let p = planner();

    let (_, plan) = json_run(
        &p,
        &[
            "plan", "--graph", graph, "--from", &from_s, "--to", &to_s, "--json",
        ],
    );
    let (_, query) = json_run(
        &p,
        &[
            "query",
            "--service",
            &svc,
            "--from",
            &from_s,
            "--to",
            &to_s,
            "--json",
        ],
    );
    let (_, describe) = json_run(
        &p,
        &["query", "--service", &svc, "--describe", &to_s, "--json"],
    );
    let (_, info) = json_run(&p, &["query", "--service", &svc, "--info", "--json"]);
    // A capture asked of the server lists what `planner capture` lists in process.
    let last = &plan["configurations"].as_array().expect("configurations")[0];
    let pose = format!(
        "{},{},{},{}",
        last["base_face"], last["x"], last["y"], last["theta"]
    );
    let (code, captured) = json_run(
        &p,
        &[
            "query",
            "--service",
            &svc,
            "--capture",
            "--from-pose",
            &pose,
            "--uncertainty",
            "0.01,0.01,0.001",
            "--json",
        ],
    );
    let (_, local) = json_run(
        &p,
        &[
            "capture",
            "--graph",
            graph,
            "--pose",
            &pose,
            "--uncertainty",
            "0.01,0.01,0.001",
            "--json",
        ],
    );
    assert_eq!(code, 0, "{captured}");
    assert!(
        !local["captures"].as_array().expect("a list").is_empty(),
        "{local}"
    );
    assert_eq!(captured["captures"], local["captures"]);
    let (_, schedule) = json_run(
        &bridge(),
        &[
            "schedule", "--graph", graph, "--from", &from_s, "--to", &to_s,
        ],
    );

    // The in-process plan and the server's are the same document (but for the timing).
    let mut a = plan.clone();
    a.as_object_mut().expect("object").remove("micros");
    assert_eq!(a, query);

    // One shape of a configuration: the same keys in plans and descriptions, and the
    // values of the server's description equal the plan's last configuration.
    let keys = |v: &Value| -> BTreeSet<String> {
        v.as_object().expect("an object").keys().cloned().collect()
    };
    let configs = plan["configurations"].as_array().expect("configurations");
    let shape = keys(&configs[0]);
    for k in [
        "id",
        "base_face",
        "faces",
        "pins",
        "jaw",
        "jaw_critical",
        "jaw_usable",
        "x",
        "y",
        "theta",
    ] {
        assert!(shape.contains(k), "a configuration has `{k}`");
    }
    assert_eq!(keys(&describe["configuration"]), shape);
    assert_eq!(
        &describe["configuration"],
        configs.last().expect("the goal")
    );
    for c in configs {
        assert_eq!(keys(c), shape);
        let th = c["theta"].as_f64().expect("θ");
        assert!(
            th > -std::f64::consts::PI && th <= std::f64::consts::PI,
            "θ {th} wrapped"
        );
        let id = c["id"].as_u64().expect("id") as u32;
        let rec = dg.graph.config(id).expect("in the graph");
        assert!(
            (th.sin() - rec.theta.sin()).abs() < 1e-12
                && (th.cos() - rec.theta.cos()).abs() < 1e-12
        );
    }

    // One format of the graph hash: 16 lower-case hex digits, the file's own.
    let expected = format!("{:016x}", dg.graph.graph_hash());
    for doc in [&plan, &query, &info, &schedule] {
        assert_eq!(doc["graph_hash"], expected.as_str(), "{doc}");
    }
}

#[test]
fn a_closed_pipe_ends_a_command_quietly() {
    let _guard = serial();
    let dg = default_graph();
    let graph = dg.path.to_str().expect("UTF-8 path");
    let (from, to, _) = far_pair(&dg.graph, 30).expect("a plannable pair");
    let (from, to) = (from.to_string(), to.to_string());
    for (program, args) in [
        (
            planner(),
            ["plan", "--graph", graph, "--from", &from, "--to", &to],
        ),
        (
            bridge(),
            ["schedule", "--graph", graph, "--from", &from, "--to", &to],
        ),
    ] {
        let mut child = Command::new(&program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        // Close the reading end before the command writes (it opens the graph first).
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("wait");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        assert!(
            stderr.is_empty(),
            "{args:?}: nothing on standard error: {stderr}"
        );
    }
}
