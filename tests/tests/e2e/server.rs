//! End-to-end tests of `planner serve`: a real server process, real clients, real signals.
//!
//! Cargo only sets `CARGO_BIN_EXE_<name>` for the package that defines the binary, and
//! this crate (`e2e-tests`) is another one: the tests find `planner` next to their own
//! executable (see the crate docs): `cargo test --profile ci --workspace --test e2e --
//! server::` runs these alone.
//!
//! Every test uses its own service name, kills every process it started on the way out
//! (also when it panics: [`Proc`] kills in `Drop`), and the tests run one at a time (they
//! share two cores and measure timeouts).

use std::collections::HashSet;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use planner_core::graph_file::{write_graph, Graph, GraphData, GraphMeta};
use planner_core::search::Searcher;
use planner_core::Gripper;
use planner_server::client::{ClientError, PlannerClient};
use planner_server::server::plan_error_status;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use schemas::ipc::{goal_kind, kind, Goal, Pose, Start, Status, WireRequest, PROTOCOL_VERSION};
use schemas::ConfigRecord;

use e2e_tests::serial;

// ---------------------------------------------------------------------------------------
// Harness
// ---------------------------------------------------------------------------------------

/// A child process that is killed (SIGKILL) and reaped when dropped; a planner server's
/// doorbell is removed after it (not on an explicit [`Proc::kill9`]: a test may start the
/// next server of the service on it).
pub(crate) struct Proc {
    child: Option<Child>,
    stderr_path: PathBuf,
    served: Option<String>,
}

impl Proc {
    pub(crate) fn pid(&self) -> u32 {
        self.child.as_ref().map_or(0, Child::id)
    }

    pub(crate) fn signal(&self, sig: &str) {
        let status = Command::new("kill")
            .arg(format!("-{sig}"))
            .arg(self.pid().to_string())
            .status()
            .expect("run kill");
        assert!(status.success(), "kill -{sig} {} failed", self.pid());
    }

    fn kill9(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }

    /// Waits for the process to exit by itself.
    pub(crate) fn wait_exit(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            if let Some(c) = self.child.as_mut() {
                if let Ok(Some(status)) = c.try_wait() {
                    self.child = None;
                    return Some(status);
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        None
    }

    pub(crate) fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr_path).unwrap_or_default()
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        self.kill9();
        if let Some(service) = &self.served {
            e2e_tests::remove_doorbell(service);
        }
    }
}

fn spawn(args: &[&str], dir: &Path, tag: &str) -> Proc {
    let stderr_path = dir.join(format!("{tag}-{}.stderr", std::process::id()));
    let stderr = std::fs::File::create(&stderr_path).expect("stderr file");
    let child = Command::new(planner_bin())
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .expect("spawn planner");
    Proc {
        child: Some(child),
        stderr_path,
        served: e2e_tests::served_service(args),
    }
}

pub(crate) fn start_server(graph: &Path, service: &str, dir: &Path) -> Proc {
    start_server_with(graph, service, dir, &[], "server")
}

/// [`start_server`] with more arguments, its standard error in a file named by `tag`.
fn start_server_with(graph: &Path, service: &str, dir: &Path, more: &[&str], tag: &str) -> Proc {
    let graph = graph.to_str().expect("utf-8 path");
    let mut args = vec!["serve", "--graph", graph, "--service", service];
    args.extend(more);
    let mut p = spawn(&args, dir, tag);
    // Ready once a client can connect (the server creates its port after mapping the file).
    let start = Instant::now();
    loop {
        if let Ok(mut c) = PlannerClient::connect(service, Duration::from_millis(200)) {
            if c.info().is_ok() {
                return p;
            }
        }
        if let Some(status) = p.wait_exit(Duration::ZERO) {
            panic!("server exited early ({status}): {}", p.stderr());
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "server did not come up: {}",
            p.stderr()
        );
    }
}

pub(crate) fn connect(service: &str) -> PlannerClient {
    PlannerClient::connect(service, Duration::from_secs(5)).expect("connect")
}

// ---------------------------------------------------------------------------------------
// Synthetic graphs
// ---------------------------------------------------------------------------------------

/// Half the bounding-box diagonal of the cube ([`e2e_tests::cube_meta`]; its 6 faces
/// let base faces 4 and 5 be left without configurations): the server's Locate scale.
fn cube_scale() -> f64 {
    0.5 * (300.0f64).sqrt()
}

struct Synth {
    configs: Vec<ConfigRecord>,
    edges: Vec<(u32, u32)>,
    meta: GraphMeta,
}

/// Random configurations on base faces 0..4 in clusters (weak components). Inside a
/// cluster, a random out-tree (so some pairs are reachable only one way) plus a few random
/// extra edges (so there are cycles and several SCCs).
fn synth(seed: u64, n: usize, jaw_max: f64) -> Synth {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut gripper = Gripper::bundled();
    gripper.jaw_max = jaw_max;
    let mut configs = Vec::with_capacity(n);
    let mut edges = Vec::new();
    let mut next_face = 0u32;
    while configs.len() < n {
        let size = match rng.gen_range(0..10) {
            0 => 1,
            1..=3 => rng.gen_range(2..8),
            _ => rng.gen_range(8..60),
        }
        .min(n - configs.len());
        let face = next_face % 4;
        next_face += 1;
        let first = configs.len() as u32;
        for _ in 0..size {
            let mut c: ConfigRecord = bytemuck_zeroed();
            c.base_face = face;
            let mut faces = [0u32; 3];
            let mut k = 0;
            for f in 0..6u32 {
                if f != face && k < 3 && rng.gen_bool(0.6) {
                    faces[k] = f;
                    k += 1;
                }
            }
            // Filled up with the first faces not yet taken, never the base face nor a
            // seventh face of the cube (the server's capture index refuses both).
            for f in 0..6u32 {
                if k < 3 && f != face && !faces[..k].contains(&f) {
                    faces[k] = f;
                    k += 1;
                }
            }
            faces.sort_unstable();
            c.faces = faces;
            for p in 0..3 {
                c.pins[p] = [
                    rng.gen_range(0..5),
                    rng.gen_range(0..5),
                    rng.gen_range(1..10),
                ];
            }
            c.layer = rng.gen_range(0..4);
            c.jaw = rng.gen_range(10.0..30.0);
            c.jaw_critical = c.jaw + rng.gen_range(0.0..80.0);
            c.x = rng.gen_range(0.0..40.0);
            c.y = rng.gen_range(0.0..40.0);
            c.theta = rng.gen_range(-std::f64::consts::PI..std::f64::consts::PI);
            c.rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
            c.translation = [c.x, c.y, 0.0];
            configs.push(c);
        }
        for i in 1..size as u32 {
            let parent = rng.gen_range(0..i);
            edges.push((first + parent, first + i));
        }
        for _ in 0..size / 3 {
            let (a, b) = (rng.gen_range(0..size as u32), rng.gen_range(0..size as u32));
            if a != b {
                edges.push((first + a, first + b));
            }
        }
    }
    edges.sort_unstable();
    edges.dedup();
    let meta = GraphMeta {
        object: e2e_tests::cube_meta(),
        gripper,
        object_source: "e2e synthetic cube".into(),
        gripper_source: "bundled".into(),
        method: "synthetic".into(),
        layers: 4,
    };
    Synth {
        configs,
        edges,
        meta,
    }
}

fn bytemuck_zeroed() -> ConfigRecord {
    ConfigRecord {
        base_face: 0,
        faces: [0; 3],
        pins: [[0; 3]; 3],
        layer: 0,
        jaw: 0.0,
        jaw_critical: 0.0,
        x: 0.0,
        y: 0.0,
        theta: 0.0,
        rotation: [[0.0; 3]; 3],
        translation: [0.0; 3],
    }
}

pub(crate) fn write_synth(path: &Path, seed: u64, n: usize, jaw_max: f64) -> Graph {
    let s = synth(seed, n, jaw_max);
    let data = GraphData {
        meta: &s.meta,
        configs: &s.configs,
        edges: &s.edges,
    };
    write_graph(path, &data).expect("write synthetic graph");
    Graph::open(path).expect("open synthetic graph")
}

// ---------------------------------------------------------------------------------------
// Checks
// ---------------------------------------------------------------------------------------

/// Asks the server and the library the same plan question and compares the answers;
/// returns the status.
fn compare_plan(
    client: &mut PlannerClient,
    searcher: &mut Searcher,
    start: u32,
    goal: u32,
    max_steps: Option<u32>,
) -> Status {
    let lib = searcher.plan(start, goal, max_steps);
    let got = client.plan(start, Goal::Config(goal), max_steps);
    match (lib, got) {
        (Ok(plan), Ok(reply)) => {
            assert_eq!(reply.path(), plan.path, "{start} -> {goal} ({max_steps:?})");
            Status::Ok
        }
        (Err(e), Err(ClientError::Rejected(r))) => {
            let (status, detail) = plan_error_status(&e, max_steps.unwrap_or(u32::MAX));
            assert_eq!(r.status, status, "{start} -> {goal} ({max_steps:?}): {e}");
            assert_eq!(r.detail, detail, "{start} -> {goal} ({max_steps:?})");
            status
        }
        (lib, got) => panic!("{start} -> {goal} ({max_steps:?}): library {lib:?}, server {got:?}"),
    }
}

fn rejected_status(r: Result<impl std::fmt::Debug, ClientError>) -> Status {
    match r {
        Err(ClientError::Rejected(r)) => r.status,
        other => panic!("expected an error reply, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------

#[test]
fn answers_equal_the_library_including_every_error_status() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 7, 1500, 100.0);
    // Served with its distance labels: the end-to-end path of a labelled graph.
    assert!(
        graph.has_labels(),
        "the synthetic graph has distance labels"
    );
    let service = unique_service("answers");
    let _server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    let n = graph.num_configs() as u32;
    let mut rng = StdRng::seed_from_u64(11);
    let mut seen: HashSet<Status> = HashSet::new();

    let info = client.info().expect("info");
    assert_eq!(info.graph_hash, graph.graph_hash());
    assert_eq!(info.num_configs, graph.num_configs() as u64);
    assert_eq!(info.num_edges, graph.num_edges() as u64);
    assert_eq!(info.protocol_version, PROTOCOL_VERSION);
    assert_eq!(
        info.graph_path
            .as_deref()
            .map(std::fs::canonicalize)
            .and_then(Result::ok),
        std::fs::canonicalize(&path).ok()
    );

    let mut by_face: Vec<Vec<u32>> = vec![Vec::new(); 6];
    for (id, c) in graph.configs().iter().enumerate() {
        by_face[c.base_face as usize].push(id as u32);
    }
    for i in 0..6000 {
        let start = rng.gen_range(0..n);
        let goal = if i % 2 == 0 {
            rng.gen_range(0..n)
        } else {
            let face = &by_face[graph.configs()[start as usize].base_face as usize];
            face[rng.gen_range(0..face.len())]
        };
        let max_steps = match i % 5 {
            0 => Some(rng.gen_range(1..4)),
            1 => Some(u32::MAX - 1),
            _ => None,
        };
        seen.insert(compare_plan(
            &mut client,
            &mut searcher,
            start,
            goal,
            max_steps,
        ));
    }
    // Out-of-range ids, on either end.
    for (s, g) in [
        (n, 0),
        (0, n),
        (u32::MAX, 1),
        (n + 5, n + 6),
        (u32::MAX - 1, u32::MAX),
    ] {
        seen.insert(compare_plan(&mut client, &mut searcher, s, g, None));
    }

    // Describe every 7th id, and out-of-range ids.
    let jaw_max = graph.meta().gripper.jaw_max;
    for id in (0..n).step_by(7) {
        let step = client.describe(id).expect("describe");
        let rec = graph.config(id).expect("record");
        assert_eq!(step.id, id);
        assert_eq!(step.base_face, rec.base_face);
        assert_eq!(step.faces, rec.faces);
        assert_eq!(step.pins, rec.pins);
        assert_eq!(step.jaw, rec.jaw);
        assert_eq!(step.jaw_usable, rec.jaw_usable(jaw_max));
        assert_eq!((step.x, step.y, step.theta), (rec.x, rec.y, rec.theta));
    }
    assert_eq!(rejected_status(client.describe(n)), Status::UnknownConfig);

    // Locate and pose goals agree with the library's nearest.
    for _ in 0..300 {
        let pose = Pose {
            base_face: rng.gen_range(0..4),
            x: rng.gen_range(-5.0..45.0),
            y: rng.gen_range(-5.0..45.0),
            theta: rng.gen_range(-7.0..7.0),
        };
        let want = searcher
            .nearest(pose.base_face, pose.x, pose.y, pose.theta, cube_scale())
            .expect("configs on faces 0..4");
        assert_eq!(client.locate(pose).expect("locate").id, want);
        let start = rng.gen_range(0..n);
        let lib = searcher.plan(start, want, None);
        match (lib, client.plan(start, Goal::Pose(pose), None)) {
            (Ok(plan), Ok(reply)) => assert_eq!(reply.path(), plan.path),
            (Err(e), Err(ClientError::Rejected(r))) => {
                assert_eq!(r.status, plan_error_status(&e, u32::MAX).0)
            }
            (lib, got) => panic!("pose goal: library {lib:?}, server {got:?}"),
        }
    }
    let empty_face = Pose {
        base_face: 5,
        x: 1.0,
        y: 1.0,
        theta: 0.0,
    };
    seen.insert(rejected_status(client.locate(empty_face)));
    let no_face = Pose {
        base_face: 6,
        ..empty_face
    };
    seen.insert(rejected_status(client.locate(no_face)));
    seen.insert(rejected_status(client.plan(
        0,
        Goal::Pose(empty_face),
        None,
    )));
    seen.insert(rejected_status(client.plan(0, Goal::Config(1), Some(0))));

    // Protocol-level errors.
    let mut w = WireRequest::encode(&schemas::ipc::Request::Info, 0);
    w.kind = 77;
    seen.insert(client.send_raw(w).expect("reply").status);
    w.kind = kind::INFO;
    w.version = PROTOCOL_VERSION + 1;
    seen.insert(client.send_raw(w).expect("reply").status);

    // A reload of a file that has become garbage fails and keeps the graph.
    let good = std::fs::read(&path).expect("read graph");
    let tmp = dir.path().join("garbage.tmp");
    std::fs::write(&tmp, b"not a graph at all").expect("write");
    std::fs::rename(&tmp, &path).expect("rename");
    match client.reload() {
        Err(ClientError::Rejected(r)) => {
            assert_eq!(r.status, Status::ReloadFailed);
            assert!(r.text.as_deref().unwrap_or("").contains("g.graph"), "{r:?}");
            seen.insert(r.status);
        }
        other => panic!("reload of garbage: {other:?}"),
    }
    std::fs::write(&tmp, good).expect("write");
    std::fs::rename(&tmp, &path).expect("rename");
    assert_eq!(client.info().expect("info").graph_hash, graph.graph_hash());
    compare_plan(&mut client, &mut searcher, 0, 1, None);

    for want in [
        Status::Ok,
        Status::UnknownKind,
        Status::BadVersion,
        Status::BadField,
        Status::UnknownConfig,
        Status::StepLimitZero,
        Status::UnreachableOtherBaseFace,
        Status::UnreachableOtherComponent,
        Status::NotReachable,
        Status::StepLimitExceeded,
        Status::ReloadFailed,
        Status::NoConfigNearPose,
    ] {
        assert!(
            seen.contains(&want),
            "status {want:?} never seen; saw {seen:?}"
        );
    }
}

#[test]
fn garbage_requests_get_error_replies_and_the_server_keeps_serving() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 3, 400, 100.0);
    let service = unique_service("garbage");
    let mut server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    let n = graph.num_configs() as u32;
    let mut rng = StdRng::seed_from_u64(5);

    let valid = WireRequest::encode(
        &schemas::ipc::Request::Plan {
            start: Start::Config(0),
            goal: Goal::Config(1),
            max_steps: 10,
            offset: 0,
            robust: false,
        },
        0,
    );
    // Garbage in every field, one field at a time, then everywhere at once.
    let mut statuses = Vec::new();
    for round in 0..3000 {
        let mut w = valid;
        let r: u64 = rng.gen();
        let f = rng.gen_range(0..15);
        match f {
            0 => w.version = r as u32,
            1 => w.kind = r as u32,
            2 => w.start = r as u32 | 0x8000_0000,
            3 => w.goal_kind = 3 + (r as u32 % 1000),
            4 => w.goal = n + (r as u32 % 1000),
            5 => w.max_steps = 0,
            6 => w.observed_base_face = 1 + r as u32 % 10,
            7 => w.echo_len = 1 + r as u32 % 1000,
            8 => w.observed_x = f64::from_bits(r | 1),
            9 => w.goal_y = f64::NAN,
            10 => w.observed_dtheta = f64::INFINITY,
            11 => w.offset = 1 + r as u32 % 100_000,
            12 => w.flags = 2 + r as u32 % 1000,
            13 => w.start_kind = 2 + r as u32 % 5,
            _ => {
                let mut bytes = [0u8; std::mem::size_of::<WireRequest>()];
                rng.fill(&mut bytes[..]);
                w = bytemuck::cast(bytes);
            }
        }
        let reply = client
            .send_raw(w)
            .unwrap_or_else(|e| panic!("round {round}: {e}"));
        // Only a change that happens to leave the request valid may succeed.
        if reply.status == Status::Ok {
            assert!(w.decode().is_ok(), "round {round}: garbage accepted: {w:?}");
        }
        statuses.push(reply.status);
        if round % 500 == 0 {
            compare_plan(&mut client, &mut searcher, 0, 1, None);
        }
    }
    let distinct: HashSet<Status> = statuses.iter().copied().collect();
    for want in [
        Status::BadVersion,
        Status::UnknownKind,
        Status::UnknownConfig,
        Status::BadField,
        Status::StepLimitZero,
    ] {
        assert!(
            distinct.contains(&want),
            "{want:?} not produced; got {distinct:?}"
        );
    }
    // Pose-goal with an out-of-range base face is a field error, not a crash.
    let mut w = valid;
    w.goal_kind = goal_kind::POSE;
    w.goal = 0;
    w.goal_base_face = 1000;
    assert_eq!(client.send_raw(w).expect("reply").status, Status::BadField);

    // Still serving, still right.
    for _ in 0..200 {
        let (s, g) = (rng.gen_range(0..n), rng.gen_range(0..n));
        compare_plan(&mut client, &mut searcher, s, g, None);
    }
    assert!(server.wait_exit(Duration::ZERO).is_none(), "server died");
}

#[test]
fn plans_longer_than_one_reply_come_whole() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("chain.graph");
    // One base face, a single chain 0 -> 1 -> ... -> n-1: the plan from 0 to k has k steps.
    let n = 1000usize;
    let mut s = synth(5, n, 100.0);
    for c in &mut s.configs {
        c.base_face = 0;
    }
    s.edges = (0..n as u32 - 1).map(|i| (i, i + 1)).collect();
    let data = GraphData {
        meta: &s.meta,
        configs: &s.configs,
        edges: &s.edges,
    };
    write_graph(&path, &data).expect("write chain");
    let graph = Graph::open(&path).expect("open chain");
    let service = unique_service("long");
    let _server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    let max = schemas::ipc::MAX_REPLY_CONFIGS as u32;
    for goal in [
        1,
        max - 2,
        max - 1,
        max,
        max + 1,
        2 * max,
        3 * max + 7,
        n as u32 - 1,
    ] {
        let plan = client.plan(0, Goal::Config(goal), None).expect("long plan");
        assert_eq!(plan.num_steps(), goal as usize);
        assert_eq!(plan.path(), (0..=goal).collect::<Vec<u32>>());
        compare_plan(&mut client, &mut searcher, 0, goal, None);
        compare_plan(&mut client, &mut searcher, 0, goal, Some(goal));
        compare_plan(
            &mut client,
            &mut searcher,
            0,
            goal,
            Some(goal - 1).filter(|&l| l > 0),
        );
    }
    // Asking past the end of an answer is a field error.
    let mut w = WireRequest::encode(
        &schemas::ipc::Request::Plan {
            start: Start::Config(0),
            goal: Goal::Config(10),
            max_steps: u32::MAX,
            offset: 11,
            robust: false,
        },
        0,
    );
    assert_eq!(client.send_raw(w).expect("reply").status, Status::BadField);
    w.offset = 10;
    let reply = client.send_raw(w).expect("reply");
    assert_eq!((reply.status, reply.steps.len()), (Status::Ok, 1));
    assert_eq!((reply.header.total, reply.header.offset), (11, 10));
}

#[test]
fn a_client_killed_mid_request_does_not_disturb_others() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 9, 800, 100.0);
    let service = unique_service("killclient");
    let mut server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    let n = graph.num_configs() as u32;
    let mut rng = StdRng::seed_from_u64(1);
    let graph_arg = path.to_str().expect("utf-8");

    for round in 0..4 {
        // A load-test process hammering the server, killed while its requests are in
        // flight.
        let mut victim = spawn(
            &[
                "loadtest",
                "--service",
                &service,
                "--graph",
                graph_arg,
                "--clients",
                "3",
                "--queries",
                "100000000",
                "--warmup",
                "0",
                "--no-echo",
                // Without the yield after each reply: the hardest-hitting clients.
                "--no-yield",
            ],
            dir.path(),
            "victim",
        );
        let until = Instant::now() + Duration::from_millis(400 + 200 * round);
        while Instant::now() < until {
            let (s, g) = (rng.gen_range(0..n), rng.gen_range(0..n));
            compare_plan(&mut client, &mut searcher, s, g, None);
        }
        assert!(
            victim.wait_exit(Duration::ZERO).is_none(),
            "load test ended early: {}",
            victim.stderr()
        );
        victim.kill9();
        for _ in 0..2000 {
            let (s, g) = (rng.gen_range(0..n), rng.gen_range(0..n));
            compare_plan(&mut client, &mut searcher, s, g, None);
        }
    }
    // The dead clients' slots come back (the server cleans up dead nodes while idle), so
    // new clients can still connect, many times over.
    std::thread::sleep(Duration::from_secs(3));
    for _ in 0..80 {
        let mut c = connect(&service);
        compare_plan(&mut c, &mut searcher, 0, 1, None);
    }
    assert!(server.wait_exit(Duration::ZERO).is_none(), "server died");
}

#[test]
fn a_killed_server_gives_clear_errors_and_a_restarted_one_serves_again() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 21, 600, 100.0);
    let service = unique_service("killserver");
    let mut server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    compare_plan(&mut client, &mut searcher, 0, 1, None);

    for _ in 0..3 {
        server.kill9();
        client.set_timeout(Duration::from_millis(300));
        let t0 = Instant::now();
        match client.plan(0, Goal::Config(1), None) {
            Err(ClientError::Timeout { .. })
            | Err(ClientError::NoServer { .. })
            | Err(ClientError::Dropped { .. }) => {}
            other => panic!("dead server: expected a timeout or no-server error, got {other:?}"),
        }
        assert!(
            t0.elapsed() < Duration::from_secs(2),
            "the error took too long"
        );
        // A new client sees no server instead of hanging.
        match PlannerClient::connect(&service, Duration::from_millis(300)) {
            Err(_) => {}
            Ok(mut c) => assert!(c.info().is_err(), "a dead server answered"),
        }

        server = start_server(&path, &service, dir.path());
        // The old client reconnects by itself on its next request.
        client.set_timeout(Duration::from_secs(5));
        let t0 = Instant::now();
        loop {
            match client.info() {
                Ok(info) => {
                    assert_eq!(info.graph_hash, graph.graph_hash());
                    break;
                }
                Err(e) => assert!(
                    t0.elapsed() < Duration::from_secs(10),
                    "old client never recovered: {e}"
                ),
            }
        }
        for i in 0..200u32 {
            let n = graph.num_configs() as u32;
            compare_plan(&mut client, &mut searcher, i % n, (i * 7 + 3) % n, None);
        }
        let mut fresh = connect(&service);
        compare_plan(&mut fresh, &mut searcher, 1, 0, None);
    }
}

#[test]
fn a_missing_or_corrupt_graph_file_is_refused_with_the_reason() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("good.graph");
    write_synth(&path, 4, 300, 100.0);
    let good = std::fs::read(&path).expect("read");

    let mut cases: Vec<(&str, Option<Vec<u8>>)> = vec![
        ("missing", None),
        ("empty", Some(Vec::new())),
        ("text", Some(b"hello, this is not a graph file\n".to_vec())),
        ("truncated", Some(good[..good.len() / 2].to_vec())),
    ];
    let mut flipped = good.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x5a;
    cases.push(("flipped", Some(flipped)));
    let mut bad_magic = good.clone();
    bad_magic[0] ^= 0xff;
    cases.push(("magic", Some(bad_magic)));

    for (name, content) in cases {
        let file = dir.path().join(format!("{name}.graph"));
        if let Some(bytes) = &content {
            std::fs::write(&file, bytes).expect("write case");
        }
        let service = unique_service(name);
        let mut p = spawn(
            &[
                "serve",
                "--graph",
                file.to_str().expect("utf-8"),
                "--service",
                &service,
            ],
            dir.path(),
            name,
        );
        let status = p
            .wait_exit(Duration::from_secs(20))
            .unwrap_or_else(|| panic!("{name}: server did not refuse to start"));
        assert!(!status.success(), "{name}: exit status {status}");
        let mut err = p.stderr();
        if err.is_empty() {
            let _ =
                std::fs::File::open(&p.stderr_path).and_then(|mut f| f.read_to_string(&mut err));
        }
        assert!(
            err.contains(&format!("{name}.graph")),
            "{name}: stderr names no file: {err}"
        );
        assert!(
            PlannerClient::connect(&service, Duration::from_millis(100)).is_err(),
            "{name}: a server came up"
        );
    }
}

#[test]
fn reload_by_request_and_by_sighup_swaps_graphs_between_requests() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("live.graph");
    let a_path = dir.path().join("a.graph");
    let b_path = dir.path().join("b.graph");
    // Different jaw_max: a different gripper, hence a different graph hash.
    let a = write_synth(&a_path, 100, 500, 100.0);
    let b = write_synth(&b_path, 200, 700, 90.0);
    assert_ne!(a.graph_hash(), b.graph_hash());
    let install = |from: &Path| {
        let tmp = dir.path().join("install.tmp");
        std::fs::copy(from, &tmp).expect("copy");
        std::fs::rename(&tmp, &path).expect("rename");
    };
    install(&a_path);
    let service = unique_service("reload");
    let server = start_server(&path, &service, dir.path());
    let mut client = connect(&service);
    assert_eq!(client.info().expect("info").graph_hash, a.graph_hash());

    // A second client keeps asking during the reloads: none of its queries may fail.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let answered = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let background = {
        let (stop, answered) = (stop.clone(), answered.clone());
        let service = service.clone();
        std::thread::spawn(move || {
            let mut c = connect(&service);
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                match c.plan(0, Goal::Config(1), None) {
                    Ok(_) | Err(ClientError::Rejected(_)) => {
                        answered.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    }
                    Err(e) => panic!("query during reload failed: {e}"),
                }
            }
        })
    };
    let count = || answered.load(std::sync::atomic::Ordering::Relaxed);
    let t0 = Instant::now();
    while count() == 0 {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "background client never answered"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let before = count();

    install(&b_path);
    let info = client.reload().expect("reload");
    assert_eq!(info.graph_hash, b.graph_hash());
    assert_eq!(info.num_configs, 700);
    let mut sb = Searcher::new(&b);
    for i in 0..500u32 {
        compare_plan(&mut client, &mut sb, i % 700, (i * 13 + 5) % 700, None);
    }

    install(&a_path);
    server.signal("HUP");
    let t0 = Instant::now();
    while client.info().expect("info").graph_hash != a.graph_hash() {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "SIGHUP did not reload"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut sa = Searcher::new(&a);
    for i in 0..500u32 {
        compare_plan(&mut client, &mut sa, i % 500, (i * 11 + 2) % 500, None);
    }
    assert!(
        count() > before,
        "the background client was starved during the reloads"
    );
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    background.join().expect("background client");
}

#[test]
fn sigterm_and_sigint_stop_the_server_cleanly() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    write_synth(&path, 1, 200, 100.0);
    let service = unique_service("signals");
    for sig in ["TERM", "INT"] {
        let mut server = start_server(&path, &service, dir.path());
        let mut client = connect(&service);
        client.info().expect("info");
        server.signal(sig);
        let status = server
            .wait_exit(Duration::from_secs(5))
            .unwrap_or_else(|| panic!("SIG{sig}: server did not stop"));
        assert!(
            status.success(),
            "SIG{sig}: exit status {status}: {}",
            server.stderr()
        );
        assert!(server.stderr().contains("stopped"), "{}", server.stderr());
        client.set_timeout(Duration::from_millis(200));
        assert!(client.info().is_err(), "a stopped server answered");
    }
}

#[test]
fn a_second_server_on_the_same_service_is_refused() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 2, 200, 100.0);
    let service = unique_service("second");
    let mut first = start_server(&path, &service, dir.path());
    let graph_arg = path.to_str().expect("utf-8");
    let mut second = spawn(
        &["serve", "--graph", graph_arg, "--service", &service],
        dir.path(),
        "second",
    );
    let status = second
        .wait_exit(Duration::from_secs(20))
        .expect("second server did not give up");
    assert!(!status.success());
    assert!(
        second.stderr().contains("already serving"),
        "{}",
        second.stderr()
    );
    // The first one is unaffected.
    let mut client = connect(&service);
    let mut searcher = Searcher::new(&graph);
    compare_plan(&mut client, &mut searcher, 0, 1, None);
    assert!(
        first.wait_exit(Duration::ZERO).is_none(),
        "first server died"
    );
}

/// The processors thread `tid` of process `pid` may run on (`Cpus_allowed_list`).
fn allowed_cpus(pid: u32, tid: u32) -> Vec<usize> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/task/{tid}/status"))
        .expect("the thread's status");
    cpus_allowed(&status)
}

/// The `Cpus_allowed_list` of a thread's `/proc` status.
fn cpus_allowed(status: &str) -> Vec<usize> {
    let list = status
        .lines()
        .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
        .expect("Cpus_allowed_list")
        .trim();
    let mut cpus = Vec::new();
    for part in list.split(',') {
        let (a, b) = part.split_once('-').unwrap_or((part, part));
        let (a, b): (usize, usize) = (a.parse().expect("cpu"), b.parse().expect("cpu"));
        cpus.extend(a..=b);
    }
    cpus
}

/// The processors process `pid` was given: those of all its threads together (its
/// serving thread may be waiting on one of them already, after the start-up's request).
fn process_cpus(pid: u32) -> Vec<usize> {
    let tasks = std::fs::read_dir(format!("/proc/{pid}/task")).expect("the threads");
    let mut cpus: Vec<usize> = tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("status")).ok())
        .flat_map(|status| cpus_allowed(&status))
        .collect();
    cpus.sort_unstable();
    cpus.dedup();
    cpus
}

/// Confines the calling thread to processor `cpu`.
fn run_this_thread_on(cpu: usize) {
    move_thread_to(0, cpu);
}

/// A `planner serve` of a small synthetic graph on a service named by `tag`, and the
/// processors it and this test process share (those it can follow a client to).
fn serve_to_follow(tag: &str) -> (tempfile::TempDir, Proc, String, Vec<usize>) {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    write_synth(&path, 3, 200, 100.0);
    let service = unique_service(tag);
    let server = start_server(&path, &service, dir.path());
    let own = process_cpus(server.pid());
    let mine = allowed_cpus(std::process::id(), std::process::id());
    let shared = mine.into_iter().filter(|c| own.contains(c)).collect();
    (dir, server, service, shared)
}

/// A sleeping server waits on the processor its last client sent from (where that
/// client yields while it waits for the reply) and moves with the client; with a single
/// processor allowed it stays as it is.
#[test]
fn a_sleeping_server_waits_on_the_processor_of_its_last_client() {
    let _serial = serial();
    let (_dir, server, service, shared) = serve_to_follow("follow");
    // The serving loop is the main thread of `planner serve`.
    let pid = server.pid();
    let own = process_cpus(pid);
    assert!(!shared.is_empty(), "no processor in common with the server");
    // The last one first: the server starts out on any processor.
    let order: Vec<usize> = shared.iter().rev().copied().chain([shared[0]]).collect();
    let follows = shared.len() >= 2;
    std::thread::spawn(move || {
        let mut client = connect(&service);
        for cpu in order {
            run_this_thread_on(cpu);
            client.info().expect("info");
            // Asleep a millisecond after the answer; on the client's processor by then.
            let want = if follows { vec![cpu] } else { own.clone() };
            let now = await_allowed(pid, &want);
            assert_eq!(now, want, "the server after a request from processor {cpu}");
        }
    })
    .join()
    .expect("the client thread");
}

/// A server adds label jumps to a graph with labels and says so, unless told not to; its
/// plans are the library's either way (the library here reads without jumps).
#[test]
fn a_server_adds_label_jumps_unless_told_not_to() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    let graph = write_synth(&path, 5, 300, 100.0);
    assert!(graph.has_labels());
    let mut searcher = Searcher::new(&graph);
    for (more, tag, jumps) in [
        (&[][..], "with", true),
        (&["--no-label-jumps"][..], "without", false),
    ] {
        let service = unique_service(tag);
        let server = start_server_with(&path, &service, dir.path(), more, tag);
        let mut client = connect(&service);
        for (a, b) in [(0, 1), (3, 250), (17, 120), (299, 4)] {
            compare_plan(&mut client, &mut searcher, a, b, None);
        }
        assert_eq!(
            server.stderr().contains("label jumps added"),
            jumps,
            "{tag}: {}",
            server.stderr()
        );
    }
}

/// Allows thread `tid` (of any process) processor `cpu` only, as `taskset -p` would.
fn move_thread_to(tid: u32, cpu: usize) {
    // SAFETY: a zeroed set is valid; `cpu` is one the kernel listed for that thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        let size = std::mem::size_of::<libc::cpu_set_t>();
        let tid = libc::pid_t::try_from(tid).expect("a thread id");
        assert_eq!(
            libc::sched_setaffinity(tid, size, &set),
            0,
            "cannot move {tid}"
        );
    }
}

/// Waits (at most 5 s) until `pid`'s main thread may run on `want` only; its set then.
fn await_allowed(pid: u32, want: &[usize]) -> Vec<usize> {
    let start = Instant::now();
    let mut now = allowed_cpus(pid, pid);
    while now != want && start.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(10));
        now = allowed_cpus(pid, pid);
    }
    now
}

/// A client on the processor its server sleeps on rings once, after sending: the server
/// cannot run before the client yields, so a ring before sending would overlap nothing
/// and the look after it would ring again.
#[test]
fn a_client_beside_its_sleeping_server_rings_once() {
    let _serial = serial();
    let (_dir, server, service, shared) = serve_to_follow("beside");
    let pid = server.pid();
    if shared.len() < 2 {
        eprintln!("skipped: the server does not follow its client with one processor");
        return;
    }
    let cpu = shared[shared.len() - 1];
    std::thread::spawn(move || {
        let bell = planner_server::doorbell::Doorbell::open(&service).expect("the doorbell");
        let mut client = connect(&service);
        run_this_thread_on(cpu);
        for round in 0..5 {
            client.info().expect("info");
            assert_eq!(
                await_allowed(pid, &[cpu]),
                vec![cpu],
                "following the client"
            );
            let start = Instant::now();
            let asleep_here = || bell.sleepers() > 0 && bell.sleeps_on() == cpu as u32 + 1;
            while !asleep_here() && start.elapsed() < Duration::from_secs(5) {
                std::thread::sleep(Duration::from_millis(10));
            }
            assert!(asleep_here(), "round {round}: asleep on {cpu}");
            let rings = bell.rings();
            client.info().expect("info");
            assert_eq!(bell.rings().wrapping_sub(rings), 1, "round {round}: rings");
        }
    })
    .join()
    .expect("the client thread");
}

/// A processor set given to a sleeping server from outside (an operator's `taskset -p`)
/// is what it keeps, rather than the set it had before it followed its client.
#[test]
fn a_set_given_to_a_sleeping_server_is_kept() {
    let _serial = serial();
    let (_dir, server, service, shared) = serve_to_follow("operator");
    let pid = server.pid();
    if shared.len() < 2 {
        eprintln!("skipped: the server does not follow its client with one processor");
        return;
    }
    let (first, last) = (shared[0], shared[shared.len() - 1]);
    std::thread::spawn(move || {
        let mut client = connect(&service);
        run_this_thread_on(last);
        client.info().expect("info");
        assert_eq!(
            await_allowed(pid, &[last]),
            vec![last],
            "following the client"
        );
        // The operator moves the sleeping server; the next request comes from `last` again.
        move_thread_to(pid, first);
        client.info().expect("info");
        std::thread::sleep(Duration::from_millis(50));
        assert_eq!(
            await_allowed(pid, &[first]),
            vec![first],
            "the server after its operator's set and another request"
        );
    })
    .join()
    .expect("the client thread");
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "timing-sensitive: run with --profile ci or --release"
)]
fn load_8_clients_x_100k_queries_has_no_errors_and_no_lost_replies() {
    let _serial = serial();
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("g.graph");
    write_synth(&path, 77, 5000, 100.0);
    let service = unique_service("load");
    let _server = start_server(&path, &service, dir.path());
    let out = Command::new(planner_bin())
        .args([
            "loadtest",
            "--service",
            &service,
            "--clients",
            "8",
            "--queries",
            "100000",
            // A reply later than this counts as lost; generous, because the machine may be
            // shared with builds and other tests.
            "--timeout-ms",
            "10000",
            "--json",
        ])
        .output()
        .expect("run loadtest");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "loadtest failed: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(stdout.trim()).expect("json report");
    assert_eq!(report["errors"], 0, "{report}");
    assert_eq!(report["lost"], 0, "{report}");
    assert_eq!(report["clients"], 8);
    assert_eq!(report["queries"], 100_000);
    assert_eq!(report["yield_between"], true, "the default: {report}");
    for key in [
        "plan_p50_us",
        "plan_p99_us",
        "plan_p999_us",
        "plan_max_us",
        "echo_p50_us",
        "echo_p99_us",
        "qps",
    ] {
        assert!(
            report[key].as_f64().is_some_and(|v| v > 0.0),
            "{key} missing: {report}"
        );
    }
    eprintln!("{report}");
}

/// Not a test: writes a large synthetic graph for measuring by hand, e.g.
/// `PLANNER_SYNTH_OUT=/tmp/big.graph PLANNER_SYNTH_N=34000 PLANNER_SYNTH_DEG=36 cargo test
/// --profile ci --workspace --test e2e -- --ignored write_benchmark_graph`. Fails without
/// `PLANNER_SYNTH_OUT` (run among all ignored tests, it would otherwise pass doing
/// nothing).
/// Four base faces, each one random digraph of out-degree DEG (so most pairs on a face
/// are reachable in a few steps).
#[test]
#[ignore = "tool, not a test"]
fn write_benchmark_graph() {
    let out = std::env::var_os("PLANNER_SYNTH_OUT")
        .expect("a tool, not a test: set PLANNER_SYNTH_OUT to the file to write");
    let env = |k: &str, d: usize| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let n = env("PLANNER_SYNTH_N", 34_000);
    let deg = env("PLANNER_SYNTH_DEG", 36);
    let mut s = synth(1, n, 100.0);
    let mut rng = StdRng::seed_from_u64(2);
    for (i, c) in s.configs.iter_mut().enumerate() {
        c.base_face = (i % 4) as u32;
    }
    s.edges.clear();
    let per_face: Vec<Vec<u32>> = (0..4u32)
        .map(|f| (0..n as u32).filter(|i| i % 4 == f).collect())
        .collect();
    for face in &per_face {
        for &u in face {
            for _ in 0..deg {
                let v = face[rng.gen_range(0..face.len())];
                if v != u {
                    s.edges.push((u, v));
                }
            }
        }
    }
    s.edges.sort_unstable();
    s.edges.dedup();
    let data = GraphData {
        meta: &s.meta,
        configs: &s.configs,
        edges: &s.edges,
    };
    let summary = write_graph(Path::new(&out), &data).expect("write");
    eprintln!("{summary:?}");
}

fn planner_bin() -> PathBuf {
    e2e_tests::workspace_bin("planner", "PLANNER_BIN")
}

pub(crate) fn unique_service(tag: &str) -> String {
    e2e_tests::unique_service("e2e", tag)
}

/// The three questions of a cell — the captures of an observed box, a plan from the box,
/// a robust plan — asked of a server on the default graph and of the library's
/// [`Planner`] on the same file: the same configurations, the same margins to the bit,
/// the same statuses when there is no answer.
#[test]
fn captures_plans_from_a_pose_and_robust_plans_equal_the_library() {
    use planner_core::capture::{CaptureIndex, PoseBox};
    use planner_core::query::{Destination, Origin, Planner, Question};
    use schemas::ipc::PoseBox as WireBox;
    let _serial = serial();
    let g = e2e_tests::default_graph();
    let graph = &g.graph;
    let dir = tempfile::tempdir().expect("tempdir");
    let service = unique_service("capture");
    let _server = start_server(&g.path, &service, dir.path());
    let mut client = connect(&service);
    let index = CaptureIndex::new(graph).expect("index");
    let mut planner = Planner::new(graph, &index);
    let n = graph.num_configs() as u32;
    let mut rng = StdRng::seed_from_u64(23);
    let (mut captured, mut planned, mut robust_differs) = (0, 0, 0);
    let mut statuses: HashSet<Status> = HashSet::new();
    for i in 0..300 {
        let c = graph.config(rng.gen_range(0..n)).expect("config");
        let pose = Pose {
            base_face: c.base_face,
            x: c.x + rng.gen_range(-0.5..0.5),
            y: c.y + rng.gen_range(-0.5..0.5),
            theta: c.theta + rng.gen_range(-0.02..0.02),
        };
        let (d, dt) = [(0.0, 0.0), (0.2, 0.005), (0.5, 0.02), (2.0, 0.1)][i % 4];
        let lib_box = PoseBox::new(pose, d, d, dt).expect("box");
        let wire = WireBox {
            pose,
            dx: d,
            dy: d,
            dtheta: dt,
        };
        let lib = planner.captures(&lib_box).expect("captures");
        let got = client.captures(wire).expect("captures reply");
        let got: Vec<(u32, f64)> = got.configs.iter().map(|s| (s.id, s.margin)).collect();
        let want: Vec<(u32, f64)> = lib.iter().map(|c| (c.id, c.margin)).collect();
        assert_eq!(got, want, "captures of {wire:?}");
        captured += !want.is_empty() as usize;

        let goal = rng.gen_range(0..n);
        for robust in [false, true] {
            for from in [
                Origin::Observed(lib_box),
                Origin::Config(rng.gen_range(0..n)),
            ] {
                let q = Question {
                    from,
                    to: Destination::Config(goal),
                    max_steps: None,
                    robust,
                };
                let start = match from {
                    Origin::Observed(_) => Start::Observed(wire),
                    Origin::Config(id) => Start::Config(id),
                };
                match (
                    planner.plan(&q),
                    client.plan_from(start, Goal::Config(goal), None, robust),
                ) {
                    (Ok(a), Ok(r)) => {
                        assert_eq!(r.path(), a.path, "{q:?}");
                        let margins: Vec<f64> = r.configs.iter().map(|s| s.margin).collect();
                        assert_eq!(margins, a.margins, "{q:?}");
                        planned += 1;
                        if robust && matches!(from, Origin::Observed(_)) {
                            let plain = planner
                                .plan(&Question { robust: false, ..q })
                                .expect("a plain plan exists when a robust one does");
                            assert_eq!(plain.steps(), a.steps(), "robust plans are shortest");
                            assert!(a.robustness >= plain.robustness);
                            robust_differs += (a.robustness > plain.robustness) as usize;
                        }
                    }
                    (Err(e), Err(ClientError::Rejected(r))) => {
                        assert_eq!(r.status, e.status(), "{q:?}: {e}");
                        statuses.insert(r.status);
                    }
                    (lib, got) => panic!("{q:?}: library {lib:?}, server {got:?}"),
                }
            }
        }
    }
    eprintln!(
        "300 boxes: {captured} captured; {planned} plans equal; robust beat plain {robust_differs} \
         times; statuses {statuses:?}"
    );
    assert!(captured >= 100, "too few boxes captured: {captured}");
    assert!(planned >= 100, "too few plans: {planned}");
    assert!(statuses.contains(&Status::NoCapture), "{statuses:?}");
}
