//! The serving loop: one thread answering every client of the service from one graph.
//!
//! The graph file is read into the server's own memory and validated before the service
//! is even opened ([`crate::served`] says why it is not mapped), so a missing or corrupt
//! file stops the server with the reason and nothing half-started is left behind.
//! Requests are answered one at a time, in rounds over the waiting clients; a query takes
//! microseconds (`docs/performance.md`), so a single thread keeps every answer exactly
//! the library's and needs no locking around the graph swap on reload.
//!
//! Between requests the loop polls (spinning, then yielding); after a millisecond without
//! one it blocks until a client notifies it, at most [`IDLE_WAIT`] at a time so that the
//! shutdown and reload flags and dead-node cleanup are still looked at. The protocol that
//! makes the notification cost nothing on the loaded path and lose no wake-up is in
//! [`crate::wake`].
//!
//! Reload (a Reload request, SIGHUP, or the file changing on disk) reads and validates the
//! new file while the old one keeps serving; the swap happens between two requests, so no
//! query is dropped or answered from a mix of graphs. A failed reload keeps the old graph.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, TryRecvError};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use planner_core::graph_file::Graph;
use planner_core::query::{Destination, Origin, Planner, QueryError, Question};
use planner_core::search::PlanError;
use schemas::ipc::{
    encode_version, Field, Goal, PlanStep, PoseBox, ReplyHeader, Request, Start, Status,
    WireRequest, MAX_REPLY_CONFIGS, PROTOCOL_VERSION,
};
use thiserror::Error;

use crate::served::{FileStamp, LoadError, Served};
use crate::transport::{self, ServerPort, WakeHeader};
use crate::wake::{ServerIdle, ServerWake, Slept, IDLE_WAIT};

/// An accepted request awaiting its reply.
type Active = ActiveRequest<ipc::Service, WireRequest, WakeHeader, [PlanStep], ReplyHeader>;

/// The version this server reports in every reply ([`encode_version`] of the crate
/// version).
pub fn server_version() -> u32 {
    let part = |s: &str| s.parse::<u32>().unwrap_or(0);
    encode_version(
        part(env!("CARGO_PKG_VERSION_MAJOR")),
        part(env!("CARGO_PKG_VERSION_MINOR")),
        part(env!("CARGO_PKG_VERSION_PATCH")),
    )
}

/// Why the server could not start (or had to stop).
#[derive(Debug, Error)]
pub enum ServerError {
    /// The graph file is missing, unreadable or fails validation (the library's message
    /// names the file).
    #[error("cannot serve the graph")]
    Graph {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        #[source]
        source: Box<LoadError>,
    },
    /// iceoryx2 refused to set up the node, the service or the port.
    #[error("cannot set up service `{service}`: {reason}")]
    Ipc {
        /// The service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Another live server already answers on this service; two would both answer every
    /// request.
    #[error("another planner server is already serving on `{0}`")]
    AlreadyServing(String),
}

/// What to serve and where.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    /// The graph file.
    pub graph: PathBuf,
    /// The iceoryx2 service name.
    pub service: String,
    /// Whether each graph served gets label jumps when they fit
    /// ([`planner_core::graph_file::Graph::add_label_jumps`]; on unless turned off).
    pub label_jumps: bool,
}

impl ServerConfig {
    /// Serving `graph` on `service`, with label jumps where they fit.
    pub fn new(graph: PathBuf, service: String) -> ServerConfig {
        ServerConfig {
            graph,
            service,
            label_jumps: true,
        }
    }
}

/// Flags set from outside the loop (signal handlers, tests).
///
/// An idle server blocks, waiting for a request, for at most [`IDLE_WAIT`] at a time
/// before it looks at these flags: a flag set while it blocks takes effect within that.
#[derive(Clone, Debug, Default)]
pub struct ServerControl {
    /// Set to stop serving; the loop finishes the request in hand and returns.
    pub shutdown: Arc<AtomicBool>,
    /// Set to reload the graph file (cleared by the server): it is read and validated on
    /// a helper thread while the old graph keeps answering, and swapped in between two
    /// requests.
    pub reload: Arc<AtomicBool>,
}

/// Counters reported when the server stops.
#[derive(Clone, Debug, Default)]
pub struct ServerStats {
    /// Requests received.
    pub requests: u64,
    /// Replies with a status other than Ok.
    pub error_replies: u64,
    /// Replies that could not be sent (client gone, shared memory exhausted).
    pub send_failures: u64,
    /// Successful reloads.
    pub reloads: u64,
    /// Failed reloads.
    pub failed_reloads: u64,
    /// Dead nodes cleaned up (at start and while idle).
    pub dead_nodes_cleaned: u64,
    /// Times the idle server blocked waiting for a request (see [`crate::wake`]).
    pub sleeps: u64,
}

/// Reads, validates and indexes a graph file for serving, with the path in the error.
pub fn load_graph(path: &Path, label_jumps: bool) -> Result<Served, ServerError> {
    Served::load(path, label_jumps).map_err(|source| ServerError::Graph {
        path: path.to_path_buf(),
        source: Box::new(source),
    })
}

/// A server ready to serve: graph loaded, node, service and port created.
pub struct PlannerServer {
    // Drop order matters: the port before the service before the node.
    port: ServerPort,
    wake: ServerWake,
    service: transport::PlannerService,
    node: Node<ipc::Service>,
    served: Served,
    config: ServerConfig,
    stats: ServerStats,
    /// Requests taken from the port and not yet answered.
    queue: VecDeque<Active>,
    /// The reload in progress and the file change that started one.
    reloads: Reloads,
    /// Graphs served so far minus one (see [`ReplyHeader::generation`]).
    generation: u64,
    /// The longest the idle server blocks at a time.
    idle_wait: Duration,
}

/// What ended one period of serving a graph.
enum Outcome {
    /// Shut down.
    Shutdown,
    /// A new graph was opened; serve it, then answer the Reload requests waiting for it.
    Swap(Box<Served>, Vec<Active>),
}

/// A reload in progress: the new file is read and validated on a helper thread (its time:
/// `docs/performance.md`, "Opening a graph file"), while this thread keeps answering
/// from the old graph.
struct Loading {
    result: mpsc::Receiver<Result<Served, String>>,
    /// Reload requests to answer once the new graph is in (or has failed).
    waiting: Vec<Active>,
    /// A reload was asked for again while this one ran: the file may have changed since.
    again: bool,
    /// Reload requests that arrived while this one ran; the next load answers them.
    next_waiting: Vec<Active>,
}

impl Loading {
    fn start(path: &Path, label_jumps: bool) -> Loading {
        let (tx, rx) = mpsc::channel();
        let on_failure = tx.clone();
        let path = path.to_path_buf();
        let spawned = std::thread::Builder::new()
            .name("graph-reload".into())
            .spawn(move || {
                let _ = tx.send(
                    Served::load(&path, label_jumps)
                        .map_err(|e| format!("reload failed: {}", e.chain())),
                );
            });
        if let Err(e) = spawned {
            // No thread, no reload: reported like any failed one.
            let _ = on_failure.send(Err(format!("reload failed: cannot start a thread: {e}")));
        }
        Loading {
            result: rx,
            waiting: Vec::new(),
            again: false,
            next_waiting: Vec::new(),
        }
    }
}

impl PlannerServer {
    /// Loads the graph, cleans up after dead nodes, and creates the service and server port.
    pub fn start(mut config: ServerConfig) -> Result<PlannerServer, ServerError> {
        // The graph first: a bad file must not leave a service behind.
        let served = load_graph(&config.graph, config.label_jumps)?;
        served.report_jumps();
        let reloads = Reloads {
            label_jumps: config.label_jumps,
            ..Reloads::default()
        };
        // Absolute (symlinks kept, so a re-pointed link is followed on reload) because
        // clients read the path from Info replies, from another working directory.
        if let Ok(abs) = std::path::absolute(&config.graph) {
            config.graph = abs;
        }
        let ipc_err = |reason: String| ServerError::Ipc {
            service: config.service.clone(),
            reason,
        };
        let name = transport::service_name(&config.service).map_err(ipc_err)?;
        let node = transport::create_node("planner-server").map_err(ipc_err)?;
        // A server killed with SIGKILL leaves its node and port registered; without this
        // the restarted server could find the service full or corrupted.
        let cleanup = node.try_cleanup_dead_nodes();
        if cleanup.cleanups > 0 || cleanup.failed_cleanups > 0 {
            tracing::info!(
                cleaned = cleanup.cleanups,
                failed = cleanup.failed_cleanups,
                "removed resources of dead iceoryx2 nodes"
            );
        }
        let service = transport::create_service(&node, &name)
            .map_err(|e| ipc_err(format!("cannot open or create the service: {e:?}")))?;
        if service.dynamic_config().number_of_servers() > 0 {
            return Err(ServerError::AlreadyServing(config.service.clone()));
        }
        // Before the port: a client that sees a server port must find these too.
        let wake =
            ServerWake::create(&node, &config.service).map_err(|e| ipc_err(e.to_string()))?;
        let port = transport::create_server_port(&service).map_err(ipc_err)?;
        Ok(PlannerServer {
            port,
            wake,
            service,
            node,
            served,
            config,
            stats: ServerStats {
                dead_nodes_cleaned: cleanup.cleanups,
                ..ServerStats::default()
            },
            queue: VecDeque::new(),
            reloads,
            generation: 0,
            idle_wait: IDLE_WAIT,
        })
    }

    /// Sets the longest the idle server blocks before it looks at its flags and for dead
    /// clients ([`IDLE_WAIT`] unless set). Requests wake it whatever this is; a test sets
    /// it long so that a lost wake-up shows as a request that times out.
    pub fn set_idle_wait(&mut self, idle_wait: Duration) {
        self.idle_wait = idle_wait;
    }

    /// The graph currently served.
    pub fn graph(&self) -> &Graph {
        &self.served.graph
    }

    /// Serves until `control.shutdown` is set, then returns the counters. Dropping the
    /// server afterwards releases the port, the service and the node.
    pub fn run(mut self, control: &ServerControl) -> ServerStats {
        loop {
            let outcome = {
                let mut ctx = Ctx::new(
                    &self.served,
                    self.generation,
                    &self.config.graph,
                    &self.node,
                    &self.wake,
                    &mut self.stats,
                    &mut self.reloads,
                );
                ctx.serve(&self.port, control, &mut self.queue, self.idle_wait)
            };
            match outcome {
                Outcome::Shutdown => break,
                Outcome::Swap(served, waiting) => {
                    self.served = *served;
                    self.generation += 1;
                    self.stats.reloads += 1;
                    let g = &self.served.graph;
                    tracing::info!(
                        configs = g.num_configs(),
                        edges = g.num_edges(),
                        hash = format_args!("{:016x}", g.graph_hash()),
                        "reloaded graph"
                    );
                    self.served.report_jumps();
                    let mut ctx = Ctx::new(
                        &self.served,
                        self.generation,
                        &self.config.graph,
                        &self.node,
                        &self.wake,
                        &mut self.stats,
                        &mut self.reloads,
                    );
                    for active in waiting {
                        let wire = *active.payload();
                        let mut header = ctx.header(&wire);
                        header.set_text(&self.config.graph.to_string_lossy(), false);
                        ctx.send(active, header, Status::Ok, 0, &[]);
                    }
                }
            }
        }
        // Requests still queued at shutdown get no reply; their clients see the request
        // closed (`ClientError::Dropped`) rather than waiting for the timeout, and those
        // blocked waiting are woken to see it.
        self.queue.clear();
        self.reloads.loading = None;
        self.wake.wake_all_clients();
        drop(self.port);
        drop(self.wake);
        drop(self.service);
        drop(self.node);
        self.stats
    }
}

/// Serving state for one graph: the searcher borrows the graph, so it lives exactly as long
/// as one serving period.
struct Ctx<'g> {
    graph: &'g Graph,
    served: &'g Served,
    generation: u64,
    planner: Planner<'g>,
    path: &'g Path,
    node: &'g Node<ipc::Service>,
    wake: &'g ServerWake,
    stats: &'g mut ServerStats,
    reloads: &'g mut Reloads,
    jaw_max: f64,
    steps: Vec<PlanStep>,
    version: u32,
}

/// The server's reloading state, kept across serving periods.
#[derive(Default)]
struct Reloads {
    /// The reload in progress, if any.
    loading: Option<Loading>,
    /// The file's stamp when it last changed under us and a reload was started for it.
    changed: Option<FileStamp>,
    /// Whether a reloaded graph gets label jumps ([`ServerConfig::label_jumps`]).
    label_jumps: bool,
}

/// How often the loop looks whether the graph file changed.
const LOOK_INTERVAL: Duration = Duration::from_secs(1);

/// How often the loop looks for dead clients (whose slots would otherwise stay taken).
const CLEANUP_INTERVAL: Duration = Duration::from_secs(2);

impl<'g> Ctx<'g> {
    fn new(
        served: &'g Served,
        generation: u64,
        path: &'g Path,
        node: &'g Node<ipc::Service>,
        wake: &'g ServerWake,
        stats: &'g mut ServerStats,
        reloads: &'g mut Reloads,
    ) -> Ctx<'g> {
        let graph = &served.graph;
        let meta = graph.meta();
        Ctx {
            graph,
            served,
            generation,
            planner: Planner::new(graph, &served.captures),
            path,
            node,
            wake,
            stats,
            reloads,
            jaw_max: meta.gripper.jaw_max,
            steps: Vec::with_capacity(MAX_REPLY_CONFIGS),
            version: server_version(),
        }
    }

    /// Serves from `queue` and the port until shutdown or a graph swap.
    ///
    /// iceoryx2's `receive` scans the client connections in a fixed order, so a server
    /// that takes one request at a time serves low-numbered clients first and can starve
    /// the others under load. Taking every waiting request into `queue` and answering the
    /// batch in order serves each waiting client once per round. The queue outlives a
    /// graph swap, so requests that arrived with a Reload are answered from the new graph.
    fn serve(
        &mut self,
        port: &ServerPort,
        control: &ServerControl,
        queue: &mut VecDeque<Active>,
        idle_wait: Duration,
    ) -> Outcome {
        let mut idle = ServerIdle::new();
        let mut last_cleanup = Instant::now();
        let mut last_look = Instant::now();
        let mut last_receive_error: Option<Instant> = None;
        loop {
            while let Some(active) = queue.pop_front() {
                if let Some(outcome) = self.handle(active) {
                    return outcome;
                }
            }
            self.wake.hand_over();
            if control.shutdown.load(Ordering::Relaxed) {
                return Outcome::Shutdown;
            }
            if control.reload.swap(false, Ordering::Relaxed) {
                self.ask_reload(None);
            }
            if let Some(outcome) = self.poll_reload() {
                return outcome;
            }
            let mut receive_failed = false;
            loop {
                match port.receive() {
                    Ok(Some(active)) => queue.push_back(active),
                    Ok(None) => break,
                    Err(e) => {
                        // A broken connection to one client must not stop the others; log
                        // at most once a second so a persistent fault cannot flood the log.
                        if last_receive_error.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                            tracing::warn!(error = ?e, "receiving a request failed");
                            last_receive_error = Some(Instant::now());
                        }
                        receive_failed = true;
                        break;
                    }
                }
            }
            // Dead-client cleanup touches the file system: while idle (not with requests
            // waiting), or when a connection fails (most likely to a client that died).
            let quiet = queue.is_empty() && idle.idle_for() > Duration::from_millis(100);
            if last_cleanup.elapsed() > CLEANUP_INTERVAL && (receive_failed || quiet) {
                let c = self.node.try_cleanup_dead_nodes();
                self.stats.dead_nodes_cleaned += c.cleanups;
                if c.cleanups > 0 {
                    tracing::info!(cleaned = c.cleanups, "removed dead iceoryx2 nodes");
                }
                last_cleanup = Instant::now();
            }
            // The idle server wakes at least every `idle_wait` (100 ms unless set), so
            // the file is looked at about once a second whether or not requests come.
            if last_look.elapsed() > LOOK_INTERVAL {
                last_look = Instant::now();
                self.look_at_the_file();
            }
            if !queue.is_empty() {
                idle.busy();
                continue;
            }
            // Polling for a millisecond, then blocking until a client notifies. Not while a
            // reload is loading: its result comes without a notification. The flags are
            // looked at once more after the server has said it sleeps, so one set just
            // before is not left waiting for the timeout.
            let slept = idle.idle(
                self.wake,
                port,
                idle_wait,
                self.reloads.loading.is_none(),
                || {
                    control.shutdown.load(Ordering::Relaxed)
                        || control.reload.load(Ordering::Relaxed)
                },
            );
            if slept.is_some_and(|s| s != Slept::WorkWaiting) {
                self.stats.sleeps += 1;
            }
        }
    }

    /// Reloads when the file no longer is what was read: the copy keeps answering until
    /// the new content validates, and content that does not is tried again only after the
    /// file changes once more.
    fn look_at_the_file(&mut self) {
        let now = FileStamp::of(self.path);
        if now == self.served.stamp || now == self.reloads.changed || self.reloads.loading.is_some()
        {
            return;
        }
        tracing::warn!(
            file = %self.path.display(),
            "the graph file changed on disk; answering from the copy validated at load until \
             the new content validates"
        );
        self.reloads.changed = now;
        self.ask_reload(None);
    }

    /// Starts a reload (or, if one is running, asks for another after it: the file may
    /// have changed since it began). `active`, a Reload request, is answered when the load
    /// it waits for is done.
    fn ask_reload(&mut self, active: Option<Active>) {
        match self.reloads.loading {
            None => {
                let mut loading = Loading::start(self.path, self.reloads.label_jumps);
                loading.waiting.extend(active);
                self.reloads.loading = Some(loading);
            }
            Some(ref mut loading) => {
                loading.again = true;
                loading.next_waiting.extend(active);
            }
        }
    }

    /// Looks whether the running reload is done: a new graph ends this serving period; a
    /// failure is told to the requests that waited for it, and the old graph stays.
    fn poll_reload(&mut self) -> Option<Outcome> {
        let result = match self.reloads.loading.as_ref()?.result.try_recv() {
            Ok(r) => r,
            Err(TryRecvError::Empty) => return None,
            Err(TryRecvError::Disconnected) => {
                Err("reload failed: the loading thread ended without an answer".to_string())
            }
        };
        let done = self.reloads.loading.take()?;
        if done.again {
            let mut next = Loading::start(self.path, self.reloads.label_jumps);
            next.waiting = done.next_waiting;
            self.reloads.loading = Some(next);
        }
        match result {
            Ok(graph) => Some(Outcome::Swap(Box::new(graph), done.waiting)),
            Err(reason) => {
                self.stats.failed_reloads += 1;
                tracing::warn!("{reason}; still serving the old graph");
                for active in done.waiting {
                    let wire = *active.payload();
                    let mut header = self.header(&wire);
                    header.set_text(&reason, true);
                    self.error(active, header, Status::ReloadFailed, 0);
                }
                None
            }
        }
    }

    /// The reply header every answer starts from: identity of the request and of the graph.
    fn header(&self, wire: &WireRequest) -> ReplyHeader {
        ReplyHeader {
            version: PROTOCOL_VERSION,
            request_id: wire.request_id,
            kind: wire.kind,
            server_version: self.version,
            graph_hash: self.graph.graph_hash(),
            num_configs: self.graph.num_configs() as u64,
            num_edges: self.graph.num_edges() as u64,
            generation: self.generation,
            ..ReplyHeader::default()
        }
    }

    /// Answers one request; returns an outcome when the request ends this serving period.
    fn handle(&mut self, active: Active) -> Option<Outcome> {
        self.stats.requests += 1;
        // Copy out of shared memory first, so that every check sees the same values.
        let wire = *active.payload();
        let header = self.header(&wire);
        let request = match wire.decode() {
            Ok(r) => r,
            Err(e) => {
                self.error(active, header, e.status(), e.detail());
                return None;
            }
        };
        match request {
            Request::Plan {
                start,
                goal,
                max_steps,
                offset,
                robust,
            } => {
                let question = match question(start, goal, max_steps, robust) {
                    Ok(q) => q,
                    Err(field) => {
                        self.refuse(active, header, field, None);
                        return None;
                    }
                };
                match self.planner.plan(&question) {
                    Ok(answer) => {
                        let margins = answer.margins;
                        self.reply_ids(active, header, &answer.path, offset, |i| margins[i]);
                    }
                    Err(e) => self.query_error(active, header, &e, max_steps, &start, &goal),
                }
            }
            Request::Describe { id } => match self.graph.config(id) {
                Some(rec) => {
                    let step = PlanStep::from_record(id, rec, self.jaw_max);
                    self.send(active, header, Status::Ok, 0, &[step]);
                }
                None => self.error(active, header, Status::UnknownConfig, id),
            },
            Request::Locate { pose } => match self.planner.nearest(&pose) {
                Ok(id) => match self.graph.config(id) {
                    Some(rec) => {
                        let step = PlanStep::from_record(id, rec, self.jaw_max);
                        self.send(active, header, Status::Ok, 0, &[step]);
                    }
                    None => self.error(active, header, Status::Internal, id),
                },
                Err(e) => {
                    let start = Start::Observed(PoseBox::exact(pose));
                    self.query_error(active, header, &e, 0, &start, &Goal::Config(0))
                }
            },
            Request::Capture { observed, offset } => {
                let captures = match capture_box(&observed, true) {
                    Ok(b) => self.planner.captures(&b),
                    Err(field) => {
                        self.refuse(active, header, field, None);
                        return None;
                    }
                };
                match captures {
                    Ok(list) => {
                        let ids: Vec<u32> = list.iter().map(|c| c.id).collect();
                        self.reply_ids(active, header, &ids, offset, |i| list[i].margin);
                    }
                    Err(e) => {
                        let start = Start::Observed(observed);
                        self.query_error(active, header, &e, 0, &start, &Goal::Config(0))
                    }
                }
            }
            Request::Info => {
                let mut header = header;
                header.set_text(&self.path.to_string_lossy(), false);
                self.send(active, header, Status::Ok, 0, &[]);
            }
            Request::Reload => self.ask_reload(Some(active)),
        }
        None
    }

    /// Replies with the configurations `ids` from `offset` on (at most one reply's worth),
    /// each with `margin(index)`; `total` says how many the whole answer has.
    fn reply_ids(
        &mut self,
        active: Active,
        header: ReplyHeader,
        ids: &[u32],
        offset: u32,
        margin: impl Fn(usize) -> f64,
    ) {
        let total = ids.len();
        let first = offset as usize;
        // An empty answer (no capture) is whole at offset 0; past the end, a bad offset.
        if first > total || (first == total && total > 0) {
            return self.error(active, header, Status::BadField, Field::Offset as u32);
        }
        let end = total.min(first + MAX_REPLY_CONFIGS);
        self.graph.prefetch_configs(&ids[first..end]);
        self.steps.clear();
        for (i, &id) in ids.iter().enumerate().take(end).skip(first) {
            match self.graph.config(id) {
                Some(rec) => {
                    let mut step = PlanStep::from_record(id, rec, self.jaw_max);
                    step.margin = margin(i);
                    self.steps.push(step);
                }
                // The library returned an id its own graph does not have.
                None => return self.error(active, header, Status::Internal, id),
            }
        }
        let mut header = header;
        header.total = total as u32;
        header.offset = offset;
        let steps = std::mem::take(&mut self.steps);
        // For a plan, the number of steps; for a capture list, nothing.
        let n = if header.kind == schemas::ipc::kind::PLAN {
            total.saturating_sub(1) as u32
        } else {
            0
        };
        self.send(active, header, Status::Ok, n, &steps);
        self.steps = steps;
    }

    /// Refuses a request naming `field` (and why, when there is more to say than its name).
    fn refuse(&mut self, active: Active, header: ReplyHeader, field: Field, why: Option<&str>) {
        let mut header = header;
        if let Some(why) = why {
            header.set_text(why, true);
        }
        self.error(active, header, Status::BadField, field as u32);
    }

    /// The reply to a question the library could not answer.
    fn query_error(
        &mut self,
        active: Active,
        header: ReplyHeader,
        e: &QueryError,
        limit: u32,
        start: &Start,
        goal: &Goal,
    ) {
        match e {
            QueryError::Plan(p) => {
                let (status, detail) = plan_error_status(p, limit);
                self.error(active, header, status, detail)
            }
            QueryError::NoConfigNearPose(face) => {
                self.error(active, header, Status::NoConfigNearPose, *face)
            }
            QueryError::OffPlate { what, value, .. } => {
                let field = off_plate_field(what, *value, start, goal);
                self.refuse(active, header, field, Some(&e.to_string()))
            }
            QueryError::NoCapture | QueryError::NoConfigInRegion => {
                self.error(active, header, e.status(), 0)
            }
        }
    }

    fn error(&mut self, active: Active, header: ReplyHeader, status: Status, detail: u32) {
        self.stats.error_replies += 1;
        self.send(active, header, status, detail, &[]);
    }

    /// Sends a reply whose payload is `steps`. A plan's reply has `total` and `offset` set
    /// by the caller; any other reply is whole: `total` is the payload's length.
    fn send(
        &mut self,
        active: Active,
        mut header: ReplyHeader,
        status: Status,
        detail_or_steps: u32,
        steps: &[PlanStep],
    ) {
        header.status = status as u32;
        if status == Status::Ok {
            header.steps = detail_or_steps;
        } else {
            header.detail = detail_or_steps;
        }
        if header.total == 0 {
            header.total = steps.len() as u32;
        }
        // A client that gave up (timeout, crash) has nothing to deliver to.
        if !active.is_connected() {
            return;
        }
        // Wakes the client, if it asked, once the reply is out (or has failed: it then
        // looks, finds none, and waits for its timeout as it would have anyway).
        let wake_header = *active.user_header();
        self.deliver(active, header, steps);
        self.wake.replied(&wake_header);
    }

    /// Loans, fills and sends the reply (or, out of reply memory, an Internal one).
    fn deliver(&mut self, active: Active, header: ReplyHeader, steps: &[PlanStep]) {
        let result = active.loan_slice_uninit(steps.len()).map(|mut reply| {
            *reply.user_header_mut() = header;
            reply.write_from_slice(steps).send()
        });
        let failure = match result {
            Ok(Ok(())) => return,
            Ok(Err(e)) => format!("{e:?}"),
            Err(loan) => {
                // Out of reply memory: still tell the client, without the payload.
                let mut h = header;
                h.status = Status::Internal as u32;
                h.steps = 0;
                h.total = 0;
                h.offset = 0;
                if let Ok(mut reply) = active.loan_slice_uninit(0) {
                    *reply.user_header_mut() = h;
                    let _ = reply.write_from_slice(&[]).send();
                }
                format!("{loan:?}")
            }
        };
        tracing::debug!(failure, "reply not delivered");
        self.stats.send_failures += 1;
    }
}

/// The library's box for a wire box (`observed`: the start's fields, else the goal's),
/// or the field it refuses.
fn capture_box(b: &PoseBox, observed: bool) -> Result<planner_core::capture::PoseBox, Field> {
    planner_core::capture::PoseBox::new(b.pose, b.dx, b.dy, b.dtheta).map_err(|e| {
        use planner_core::capture::BoxError;
        let what = match e {
            BoxError::NotFinite { what } | BoxError::Negative { what } => what,
        };
        let (o, g) = match what {
            "x" => (Field::ObservedX, Field::GoalX),
            "y" => (Field::ObservedY, Field::GoalY),
            "θ" => (Field::ObservedTheta, Field::GoalTheta),
            "dx" => (Field::ObservedDx, Field::GoalDx),
            "dy" => (Field::ObservedDy, Field::GoalDy),
            _ => (Field::ObservedDtheta, Field::GoalDtheta),
        };
        if observed {
            o
        } else {
            g
        }
    })
}

/// The library's question for a decoded plan request, or the field it refuses.
fn question(start: Start, goal: Goal, max_steps: u32, robust: bool) -> Result<Question, Field> {
    Ok(Question {
        from: match start {
            Start::Config(id) => Origin::Config(id),
            Start::Observed(b) => Origin::Observed(capture_box(&b, true)?),
        },
        to: match goal {
            Goal::Config(id) => Destination::Config(id),
            Goal::Pose(p) => Destination::Nearest(p),
            Goal::Region(b) => Destination::Region(capture_box(&b, false)?),
        },
        // u32::MAX is the protocol's "no limit"; the library may search differently
        // without one, and answers must equal what it says for the same question.
        max_steps: (max_steps != u32::MAX).then_some(max_steps),
        robust,
    })
}

/// The field of a pose the library found off the plate: the start's when its value is
/// the start's, else the goal's.
fn off_plate_field(what: &str, value: f64, start: &Start, goal: &Goal) -> Field {
    let observed = match start {
        Start::Observed(b) => Some(b.pose),
        Start::Config(_) => None,
    };
    let of_start = observed.is_some_and(|p| match what {
        "x" => p.x == value,
        "y" => p.y == value,
        _ => f64::from(p.base_face) == value,
    }) || matches!(goal, Goal::Config(_));
    match (what, of_start) {
        ("x", true) => Field::ObservedX,
        ("y", true) => Field::ObservedY,
        (_, true) => Field::ObservedBaseFace,
        ("x", false) => Field::GoalX,
        ("y", false) => Field::GoalY,
        _ => Field::GoalBaseFace,
    }
}

/// The reply status and detail for a library error (`limit` is the request's step limit,
/// `u32::MAX` for none).
pub fn plan_error_status(e: &PlanError, limit: u32) -> (Status, u32) {
    let detail = match e {
        PlanError::UnknownConfig { id, .. } => *id,
        PlanError::StepLimit { .. } => limit,
        PlanError::Unreachable(_) => 0,
    };
    (e.status(), detail)
}

/// Starts a server on `config` and serves until `control.shutdown` is set.
pub fn serve(config: ServerConfig, control: &ServerControl) -> Result<ServerStats, ServerError> {
    let server = PlannerServer::start(config)?;
    Ok(server.run(control))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_support::{
        connect, remove_doorbell, unique_service, write_chain_graph, Observer, ServerThread,
    };

    /// Longer than any test: a request whose wake-up was lost would wait this long, and
    /// time out instead.
    const FOREVER: Duration = Duration::from_secs(3600);

    #[test]
    fn an_idle_server_answers_a_sporadic_request() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("chain.graph");
        write_chain_graph(&path, 20);
        let service = unique_service("sporadic");
        let mut server = ServerThread::start(&path, &service, FOREVER);
        let mut client = connect(&service);
        let mut observer = Observer::new(&service);
        client.info().expect("a first request");
        let before = client.server_wakeups();
        for round in 0..3 {
            observer.wait_until_asleep();
            let plan = client
                .plan(2, Goal::Config(9), None)
                .expect("the sleeping server woke and answered");
            assert_eq!(plan.path(), (2..=9).collect::<Vec<u32>>(), "round {round}");
        }
        assert_eq!(client.server_wakeups(), before + 3);
        let stats = server
            .stop(true, Duration::from_secs(30))
            .expect("the server stopped");
        assert_eq!(stats.requests, 4);
        assert!(stats.sleeps >= 3, "{stats:?}");
        remove_doorbell(&service);
    }

    #[test]
    fn a_restarted_server_is_woken_by_the_clients_of_the_last_one() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("chain.graph");
        write_chain_graph(&path, 10);
        let service = unique_service("restart");
        let mut first = ServerThread::start(&path, &service, FOREVER);
        let mut client = connect(&service);
        let mut observer = Observer::new(&service);
        client.info().expect("the first server answers");
        first
            .stop(true, Duration::from_secs(30))
            .expect("the first server stopped");
        // The client keeps the wake-up services alive; the new server takes them over.
        let mut second = ServerThread::start(&path, &service, FOREVER);
        let start = Instant::now();
        while client.info().is_err() {
            assert!(start.elapsed() < Duration::from_secs(30), "no reconnection");
        }
        observer.wait_until_asleep();
        let plan = client
            .plan(1, Goal::Config(4), None)
            .expect("the old client woke the new server");
        assert_eq!(plan.path(), vec![1, 2, 3, 4]);
        second
            .stop(true, Duration::from_secs(30))
            .expect("the second server stopped");
        remove_doorbell(&service);
    }

    #[test]
    fn shutdown_and_reload_reach_an_idle_server_without_a_request() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("chain.graph");
        write_chain_graph(&path, 12);
        let service = unique_service("idle-flags");
        // The default idle wait: flags set while the server blocks are seen when it ends.
        let mut server = ServerThread::start(&path, &service, IDLE_WAIT);
        let mut client = connect(&service);
        let mut observer = Observer::new(&service);
        client.info().expect("a first request");
        observer.wait_until_asleep();
        server.control.reload.store(true, Ordering::SeqCst);
        let start = Instant::now();
        loop {
            let info = client.call(&Request::Info).expect("info");
            if info.header.generation == 1 {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "the reload flag was never seen"
            );
            std::thread::sleep(Duration::from_millis(5));
        }
        client.info().expect("a request after the reload");
        observer.wait_until_asleep();
        // No notification: the server must notice the flag by itself.
        let stats = server
            .stop(false, Duration::from_secs(30))
            .expect("an idle server noticed the shutdown flag");
        assert_eq!(stats.reloads, 1);
        remove_doorbell(&service);
    }
}
