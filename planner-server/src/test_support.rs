//! Fixtures of this crate's tests: a small graph file, unique service names, a server on a
//! thread.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use planner_core::graph_file::{write_graph, GraphData, GraphMeta, ObjectMeta};
use planner_core::Gripper;
use schemas::ConfigRecord;

use crate::client::PlannerClient;
use crate::server::{PlannerServer, ServerConfig, ServerControl, ServerStats};
use crate::wake::{self, ClientWake};

/// A service name no other test (or test process) uses.
pub fn unique_service(tag: &str) -> String {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    format!(
        "planner-server-test/{tag}/{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    )
}

/// Removes the doorbell a test's server left for clients that outlived it (a server keeps
/// it while clients remain: see `ServerWake`'s `Drop`).
pub fn remove_doorbell(service: &str) {
    let _ = std::fs::remove_file(crate::doorbell::path_of(service));
}

/// A 10 mm cube.
fn cube() -> ObjectMeta {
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

/// Writes a graph of `n` configurations on base face 0, each with an edge to the next (so
/// a plan from `a` to `b > a` has `b - a` steps), and returns nothing but the file.
pub fn write_chain_graph(path: &Path, n: u32) {
    let configs: Vec<ConfigRecord> = (0..n)
        .map(|i| ConfigRecord {
            base_face: 0,
            faces: [1, 2, 3],
            pins: [[1, 1, 2], [2, 3, 4], [3, 1, 5]],
            layer: i % 4,
            jaw: 15.0,
            jaw_critical: 40.0,
            x: 10.0 + i as f64 * 0.1,
            y: 20.0,
            theta: 0.0,
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [10.0 + i as f64 * 0.1, 20.0, 0.0],
        })
        .collect();
    let edges: Vec<(u32, u32)> = (1..n).map(|i| (i - 1, i)).collect();
    let mut gripper = Gripper::bundled();
    gripper.jaw_max = 100.0;
    let meta = GraphMeta {
        object: cube(),
        gripper,
        object_source: "planner-server test cube".into(),
        gripper_source: "bundled".into(),
        method: "synthetic".into(),
        layers: 4,
    };
    let data = GraphData {
        meta: &meta,
        configs: &configs,
        edges: &edges,
    };
    write_graph(path, &data).expect("write the test graph");
}

/// A planner server serving on its own thread.
pub struct ServerThread {
    /// The service it serves.
    pub service: String,
    /// Its flags.
    pub control: ServerControl,
    thread: Option<JoinHandle<ServerStats>>,
}

impl ServerThread {
    /// Starts a server on `graph` and `service` whose idle waits last `idle_wait`; returns
    /// once clients can connect.
    pub fn start(graph: &Path, service: &str, idle_wait: Duration) -> ServerThread {
        let control = ServerControl::default();
        let (tx, rx) = mpsc::channel();
        let config = ServerConfig::new(graph.to_path_buf(), service.to_string());
        let thread = {
            let control = control.clone();
            std::thread::spawn(move || {
                let mut server = PlannerServer::start(config).expect("start the server");
                server.set_idle_wait(idle_wait);
                let _ = tx.send(());
                server.run(&control)
            })
        };
        rx.recv_timeout(Duration::from_secs(30))
            .expect("the server came up");
        ServerThread {
            service: service.to_string(),
            control,
            thread: Some(thread),
        }
    }

    /// Sets the shutdown flag (and wakes the server, unless `nudge` is false) and waits for
    /// the loop to end, at most `within`; `None` if it did not.
    pub fn stop(&mut self, nudge: bool, within: Duration) -> Option<ServerStats> {
        self.control.shutdown.store(true, Ordering::SeqCst);
        if nudge {
            // Fails when the server saw the flag and has already gone: nothing to wake.
            let _ = wake::wake_server(&self.service);
        }
        let thread = self.thread.take()?;
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(thread.join());
        });
        match rx.recv_timeout(within) {
            Ok(joined) => Some(joined.expect("the server thread panicked")),
            Err(_) => None,
        }
    }
}

impl Drop for ServerThread {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.stop(true, Duration::from_secs(30));
        }
    }
}

/// A client of `service` with a generous timeout (a lost reply shows as an error, not as
/// a slow test).
pub fn connect(service: &str) -> PlannerClient {
    PlannerClient::connect(service, Duration::from_secs(20)).expect("connect")
}

/// Watches the state a server publishes, as a client does.
pub struct Observer {
    wake: ClientWake,
    _node: iceoryx2::node::Node<iceoryx2::prelude::ipc::Service>,
}

impl Observer {
    /// Subscribes to the state of the server of `service`. The server hands a new
    /// subscriber the current state when it next looks for subscribers, which a sleeping
    /// server does only when it wakes: create the observer before the request that
    /// precedes the sleep to be watched.
    pub fn new(service: &str) -> Observer {
        let node = crate::transport::create_node("planner-test-observer").expect("node");
        let wake = ClientWake::open(&node, service).expect("open the wake-up services");
        Observer { wake, _node: node }
    }

    /// Waits until the server says it sleeps (blocks for requests).
    pub fn wait_until_asleep(&mut self) {
        let start = Instant::now();
        while !self.wake.server_asleep() {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the idle server never said it sleeps"
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}
