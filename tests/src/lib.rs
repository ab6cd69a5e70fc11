//! Shared helpers of the end-to-end tests: where the workspace binaries are, unique
//! iceoryx2 service names so tests never meet each other's services, the one lock that
//! runs the tests one at a time, and the default graph file, cached across runs.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, MutexGuard, OnceLock};
use std::time::{Duration, SystemTime};

use planner_core::graph_file::{Graph, ObjectMeta};
use planner_core::{Gripper, Polyhedron};

/// The directory of the test executable's profile: a test runs as
/// `target/<profile>/deps/<test>-<hash>`, so this is `target/<profile>`, where
/// `cargo build --profile <profile>` puts the binaries.
pub fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    exe.parent()
        .and_then(Path::parent)
        .expect("the test executable lives in target/<profile>/deps")
        .to_path_buf()
}

/// The workspace binary `name` (e.g. `planner`, `gripper-bridge`), from the environment
/// variable `env` if set, else from the test executable's profile directory (see
/// [`profile_dir`]), whichever profile that is. Panics with the build command if it is
/// missing: a test without its binary cannot mean anything.
pub fn workspace_bin(name: &str, env: &str) -> PathBuf {
    if let Some(p) = std::env::var_os(env) {
        return PathBuf::from(p);
    }
    let dir = profile_dir();
    let p = dir.join(name);
    if !p.is_file() {
        // The directory of the dev profile is called `debug`.
        let profile = match dir.file_name().and_then(|s| s.to_str()) {
            Some("debug") | None => "dev".to_string(),
            Some(other) => other.to_string(),
        };
        panic!(
            "{} not found: build it first (cargo build --profile {profile} --workspace --bins) \
             or set {env}",
            p.display()
        );
    }
    p
}

/// A service name no other test or run uses: `prefix/tag/pid-nanos`.
pub fn unique_service(prefix: &str, tag: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("{prefix}/{tag}/{}-{nanos}", std::process::id())
}

/// The service a command line starts a planner server on: the `--service` of `planner
/// serve` or `planner demo` (`args` without the program), `None` for any other.
pub fn served_service<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Option<String> {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(AsRef::as_ref).collect();
    if !matches!(args.first()?.to_str()?, "serve" | "demo") {
        return None;
    }
    let at = args.iter().position(|a| *a == "--service")?;
    Some(args.get(at + 1)?.to_str()?.to_string())
}

/// Removes the doorbell file a server of `service` keeps in /dev/shm. The tests stop their
/// servers with SIGKILL, which leaves it behind (by design: for the next server of the
/// service); every test's service is unique, so without this each run would leave a few
/// dozen.
pub fn remove_doorbell(service: &str) {
    let _ = std::fs::remove_file(planner_server::doorbell::path_of(service));
}

/// The end-to-end tests run one at a time, whatever module they are in: they start
/// servers that spin, simulators and builds on two shared cores, and measure timeouts.
/// Every test takes this guard first (a test that panicked does not poison it).
pub fn serial() -> MutexGuard<'static, ()> {
    static SERIAL: Mutex<()> = Mutex::new(());
    planner_server::transport::quiet_ipc_logs();
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The arguments the default graph is built with, besides `--out`: no distance labels,
/// since none of the tests that share the file needs them (plans are as long either way;
/// labels only make them faster to find, and cost about 8 s to build).
const DEFAULT_GRAPH_ARGS: [&str; 3] = ["build", "--no-labels", "--json"];

/// Changes when this helper's idea of the cached file changes.
const CACHE_FORMAT: &str = "e2e default graph cache 1";

/// Cache entries (and half-written files of killed runs) of other keys are removed once
/// they are this old: a concurrent run of an older binary may still be using its own.
const STALE_AFTER: Duration = Duration::from_secs(3600);

/// The default graph file (the bundled tetrahedron on the bundled 5x5 gripper, built by
/// `planner build --no-labels`), and the graph itself.
pub struct DefaultGraph {
    /// The file: serve it, simulate on it, copy it; never write to it.
    pub path: PathBuf,
    /// The file, mapped and checked once for all the tests.
    pub graph: Graph,
}

/// The default graph, built at most once per test binary and cached across runs.
///
/// The file lives at `target/<profile>/e2e-cache/default-<key>.graph`, where `key` is an
/// xxh3 hash of the `planner` binary's bytes, the build arguments and `CACHE_FORMAT`:
/// a rebuilt binary (another graph code, another file format) gets a new key and so a
/// new file. A miss runs `planner build` into a file of its own (named by process and
/// time), checks it, and renames it into place: the rename is atomic, so a concurrent
/// test or run sees the whole file or none, and two runs that miss at once both write
/// the same content. A file that no longer opens is built again.
pub fn default_graph() -> &'static DefaultGraph {
    static G: OnceLock<DefaultGraph> = OnceLock::new();
    G.get_or_init(|| {
        let planner = workspace_bin("planner", "PLANNER_BIN");
        let dir = profile_dir().join("e2e-cache");
        std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("creating {}: {e}", dir.display()));
        let key = cache_key(&planner);
        let path = dir.join(format!("default-{key:016x}.graph"));
        let graph = match Graph::open(&path) {
            Ok(g) if is_default(&g) => {
                eprintln!("default graph: cached {}", path.display());
                g
            }
            _ => {
                build_default(&planner, &dir, &path);
                Graph::open(&path).expect("open the default graph just built")
            }
        };
        prune(&dir, &path);
        DefaultGraph { path, graph }
    })
}

fn cache_key(planner: &Path) -> u64 {
    let bytes = std::fs::read(planner)
        .unwrap_or_else(|e| panic!("reading {} to hash it: {e}", planner.display()));
    let mut h = xxhash_rust::xxh3::Xxh3::new();
    h.update(CACHE_FORMAT.as_bytes());
    for a in DEFAULT_GRAPH_ARGS {
        h.update(&[0]);
        h.update(a.as_bytes());
    }
    h.update(&[0]);
    h.update(&bytes);
    h.digest()
}

/// Built from the bundled object and gripper, without labels.
fn is_default(g: &Graph) -> bool {
    g.meta().object == ObjectMeta::of(&Polyhedron::bundled())
        && g.meta().gripper == Gripper::bundled()
        && !g.has_labels()
        && g.num_configs() > 0
}

/// Runs `planner build` into a partial file of this process and renames it to `path`.
fn build_default(planner: &Path, dir: &Path, path: &Path) {
    let nanos = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let partial = dir.join(format!("partial-{}-{nanos}.graph", std::process::id()));
    let started = std::time::Instant::now();
    let out = Command::new(planner)
        .args(DEFAULT_GRAPH_ARGS)
        .arg("--out")
        .arg(&partial)
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", planner.display()));
    assert!(
        out.status.success(),
        "planner build of the default graph failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let g = Graph::open(&partial).expect("open the default graph planner build wrote");
    assert!(is_default(&g), "planner build wrote another graph");
    drop(g);
    std::fs::rename(&partial, path).unwrap_or_else(|e| {
        let _ = std::fs::remove_file(&partial);
        panic!("renaming {} to {}: {e}", partial.display(), path.display())
    });
    eprintln!(
        "default graph: built {} in {:.1} s",
        path.display(),
        started.elapsed().as_secs_f64()
    );
}

/// Removes other keys' files and partial files older than [`STALE_AFTER`].
fn prune(dir: &Path, keep: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let old = e
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok())
            .is_some_and(|age| age > STALE_AFTER);
        if p != keep && old {
            let _ = std::fs::remove_file(&p);
        }
    }
}

/// A 10 mm cube as a graph file's object (six faces; the synthetic graphs of the server
/// tests and the clients' chain fixture rest on it).
pub fn cube_meta() -> ObjectMeta {
    let vertices = (0..8u32)
        .map(|i| {
            [
                10.0 * (i & 1) as f64,
                10.0 * ((i >> 1) & 1) as f64,
                10.0 * ((i >> 2) & 1) as f64,
            ]
        })
        .collect();
    ObjectMeta {
        vertices,
        faces: vec![
            vec![0, 2, 3, 1],
            vec![4, 5, 7, 6],
            vec![0, 1, 5, 4],
            vec![2, 6, 7, 3],
            vec![0, 4, 6, 2],
            vec![1, 3, 7, 5],
        ],
    }
}
