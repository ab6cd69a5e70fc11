//! The load test: N client threads, each with its own iceoryx2 node, each sending M plan
//! requests to a running server, every answer checked against the library; then the same
//! again against the echo baseline ([`crate::echo`]) with the same payload sizes.
//!
//! Expected answers come from mapping the same graph file the server serves (its path is
//! asked of the server with an Info request unless given) and running the library's
//! [`Searcher`] on a pool of pairs before the clock starts, so the clients do nothing but
//! send, receive and compare during the measurement.
//!
//! Each client yields the processor after every reply unless told not to
//! ([`LoadtestConfig::yield_between`]). With more client threads than cores, the
//! scheduler otherwise switches clients wherever their time slice runs out, often in the
//! middle of a measured round trip: that request then waits for its client's next turn
//! (milliseconds), and whether about 1% of the requests do so (the p99) flips from run to
//! run. A yield moves the switch between requests. Both phases use the same clients, so the
//! echo baseline is measured the same way. Like any closed loop, the figures are the
//! latency of the requests sent, not of a fixed arrival schedule.
//!
//! Paced runs ([`LoadtestConfig::interval`] > 0) measure the other end of the range: a
//! client that asks now and then, as a cell controller does. Each client starts a request
//! every `interval` (measured from the start of the previous one; a request that overruns
//! its slot delays the next instead of causing a burst), and the clients' schedules are
//! staggered by `interval / clients`, so that they do not all ask at the same instant. Such
//! a server is idle between requests, so every request also measures how fast it wakes.
//! The warm-up requests are sent back to back in both modes.

use std::path::PathBuf;
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use planner_core::graph_file::Graph;
use planner_core::search::Searcher;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use schemas::ipc::{Goal, Request, Start, Status, WireRequest, MAX_REPLY_CONFIGS};
use serde::Serialize;
use thiserror::Error;

use crate::client::{ClientError, PlannerClient};
use crate::echo::{EchoError, EchoServer};
use crate::server::{self, ServerError};
use crate::transport;

/// How start/goal pairs are drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PairMode {
    /// Pairs the library says are reachable (drawn within one base face, kept if a plan
    /// exists).
    Reachable,
    /// Any two configurations; most are unreachable, which exercises the error replies.
    Uniform,
}

impl PairMode {
    /// The name used on the command line and in the JSON report.
    pub fn name(self) -> &'static str {
        match self {
            PairMode::Reachable => "reachable",
            PairMode::Uniform => "uniform",
        }
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct LoadtestConfig {
    /// The planner service (a server must be running on it).
    pub service: String,
    /// Client threads.
    pub clients: usize,
    /// Requests per client (per phase).
    pub queries: usize,
    /// Pair sampling.
    pub pairs: PairMode,
    /// The graph file the server serves; asked of the server when `None`.
    pub graph: Option<PathBuf>,
    /// Per-request timeout; a request without reply by then counts as lost.
    pub timeout: Duration,
    /// Seed of the pair sampling and of each client's choices.
    pub seed: u64,
    /// Number of distinct pairs precomputed (clients draw from them).
    pub pool: usize,
    /// Unmeasured requests each client sends first (checked all the same).
    pub warmup: usize,
    /// Skip the echo baseline.
    pub skip_echo: bool,
    /// Each client yields the processor after every reply (see the module documentation);
    /// a paced client pauses instead.
    pub yield_between: bool,
    /// Time from the start of one measured request of a client to the start of its next
    /// (zero: back to back). See the module documentation.
    pub interval: Duration,
}

impl Default for LoadtestConfig {
    fn default() -> Self {
        LoadtestConfig {
            service: transport::DEFAULT_SERVICE.to_string(),
            clients: 4,
            queries: 10_000,
            pairs: PairMode::Reachable,
            graph: None,
            timeout: Duration::from_secs(2),
            seed: 1,
            pool: 4096,
            warmup: 200,
            skip_echo: false,
            yield_between: true,
            interval: Duration::ZERO,
        }
    }
}

/// Why the load test could not run (failed requests are counted, not errors).
#[derive(Debug, Error)]
pub enum LoadtestError {
    /// A client could not connect, or the Info request failed.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The graph file could not be mapped.
    #[error(transparent)]
    Graph(#[from] planner_core::graph_file::GraphFileError),
    /// The in-process server could not start.
    #[error(transparent)]
    Server(#[from] ServerError),
    /// The server did not say which file it serves and none was given.
    #[error("the server did not report its graph path; pass --graph FILE")]
    NoGraphPath,
    /// The file mapped here is not the one the server serves.
    #[error("the server serves graph {server:016x} but {path} has hash {file:016x}")]
    HashMismatch {
        /// The server's hash.
        server: u64,
        /// The local file's hash.
        file: u64,
        /// The local file.
        path: PathBuf,
    },
    /// The graph is empty.
    #[error("the graph has no configurations")]
    EmptyGraph,
    /// No reachable pair was found (every configuration isolated?).
    #[error("no reachable pair found in {0} attempts; use --pairs uniform")]
    NoReachablePairs(usize),
    /// The echo baseline could not start.
    #[error(transparent)]
    Echo(#[from] EchoError),
    /// Invalid parameters.
    #[error("{0}")]
    Config(String),
}

/// Latency summary of one phase, in microseconds.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Latency {
    /// Median.
    pub p50_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
    /// Mean.
    pub mean_us: f64,
    /// Replies per second over the phase's wall time.
    pub qps: f64,
    /// Replies received.
    pub replies: u64,
}

/// The outcome of a load test, printed as text or as one JSON object.
#[derive(Clone, Debug, Serialize)]
pub struct LoadtestReport {
    /// Plan round trip, median.
    pub plan_p50_us: f64,
    /// Plan round trip, 99th percentile.
    pub plan_p99_us: f64,
    /// Plan round trip, 99.9th percentile.
    pub plan_p999_us: f64,
    /// Plan round trip, largest.
    pub plan_max_us: f64,
    /// Plan round trip, mean.
    pub plan_mean_us: f64,
    /// Echo round trip, median.
    pub echo_p50_us: f64,
    /// Echo round trip, 99th percentile.
    pub echo_p99_us: f64,
    /// Echo round trip, 99.9th percentile.
    pub echo_p999_us: f64,
    /// Echo round trip, largest.
    pub echo_max_us: f64,
    /// The library's own time for a query (in this process, no IPC), median over the
    /// pool's pairs, each asked once, cold (not over the draws a reachable pool leaves
    /// out: the index refutes those in a fraction of the time).
    pub library_p50_us: f64,
    /// The library's own time, 99th percentile.
    pub library_p99_us: f64,
    /// Whether the library read plans with label jumps, as `planner serve` does where
    /// they fit ([`planner_core::graph_file::Graph::add_label_jumps`], the same rule).
    pub library_label_jumps: bool,
    /// Requests answered wrongly: a status other than the library's, or another path (plan
    /// phase), or a malformed/short reply (either phase).
    pub errors: u64,
    /// Of `errors`, plan answers that differ from the library's.
    pub wrong_answers: u64,
    /// Requests without a reply within the timeout.
    pub lost: u64,
    /// Plan replies per second (all clients, measured requests only).
    pub qps: f64,
    /// Echo replies per second.
    pub echo_qps: f64,
    /// Client threads.
    pub clients: usize,
    /// Requests per client and phase.
    pub queries: usize,
    /// Pair mode.
    pub pairs: String,
    /// Distinct pairs drawn from.
    pub pool_pairs: usize,
    /// Share of pool pairs with a plan.
    pub reachable_share: f64,
    /// Mean plan length (steps) over the pool's reachable pairs.
    pub mean_steps: f64,
    /// Whether each client yielded after every reply ([`LoadtestConfig::yield_between`]).
    pub yield_between: bool,
    /// Milliseconds from the start of one request of a client to the start of its next
    /// ([`LoadtestConfig::interval`]); 0 for back to back.
    pub interval_ms: f64,
    /// Hash of the graph.
    pub graph_hash: u64,
    /// The first few failures, for diagnosis.
    pub first_failures: Vec<String>,
}

/// A pair and the library's answer to it.
#[derive(Clone, Debug)]
struct Case {
    start: u32,
    goal: u32,
    status: Status,
    path: Vec<u32>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Phase {
    Plan,
    Echo,
}

#[derive(Default)]
struct ThreadResult {
    latencies_ns: Vec<u64>,
    errors: u64,
    wrong: u64,
    lost: u64,
    failures: Vec<String>,
    connect_error: Option<String>,
}

const MAX_REPORTED_FAILURES: usize = 10;

/// Draws the pool of pairs and asks the library for each; also returns how long the
/// library took (ns) for each pair of the pool, the in-process cost of a query (not for
/// the pairs tried and left out of a reachable pool, which are answered faster).
fn build_pool(graph: &Graph, cfg: &LoadtestConfig) -> Result<(Vec<Case>, Vec<u64>), LoadtestError> {
    let n = graph.num_configs();
    if n == 0 {
        return Err(LoadtestError::EmptyGraph);
    }
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let mut searcher = Searcher::new(graph);
    let mut by_face: std::collections::HashMap<u32, Vec<u32>> = Default::default();
    for (id, rec) in graph.configs().iter().enumerate() {
        by_face.entry(rec.base_face).or_default().push(id as u32);
    }
    let mut lib_ns: Vec<u64> = Vec::with_capacity(cfg.pool);
    let mut ask = |start: u32, goal: u32| -> (Case, u64) {
        let t = Instant::now();
        let answer = searcher.plan(start, goal, None);
        let ns = t.elapsed().as_nanos() as u64;
        let case = match answer {
            Ok(plan) => Case {
                start,
                goal,
                status: Status::Ok,
                path: plan.path,
            },
            Err(e) => Case {
                start,
                goal,
                status: server::plan_error_status(&e, u32::MAX).0,
                path: Vec::new(),
            },
        };
        (case, ns)
    };
    let mut pool = Vec::with_capacity(cfg.pool);
    match cfg.pairs {
        PairMode::Uniform => {
            for _ in 0..cfg.pool {
                let start = rng.gen_range(0..n) as u32;
                let goal = rng.gen_range(0..n) as u32;
                let (case, ns) = ask(start, goal);
                pool.push(case);
                lib_ns.push(ns);
            }
        }
        PairMode::Reachable => {
            let attempts = cfg.pool.saturating_mul(200).max(10_000);
            for _ in 0..attempts {
                if pool.len() == cfg.pool {
                    break;
                }
                let start = rng.gen_range(0..n) as u32;
                let Some(rec) = graph.config(start) else {
                    continue;
                };
                let Some(same_face) = by_face.get(&rec.base_face) else {
                    continue;
                };
                let goal = same_face[rng.gen_range(0..same_face.len())];
                if goal == start {
                    continue;
                }
                let (case, ns) = ask(start, goal);
                if case.status == Status::Ok {
                    pool.push(case);
                    lib_ns.push(ns);
                }
            }
            if pool.is_empty() {
                return Err(LoadtestError::NoReachablePairs(attempts));
            }
        }
    }
    Ok((pool, lib_ns))
}

/// What one query came back as: the status and the configuration ids, or a failure.
enum Outcome {
    Answer(Status, Vec<u32>, Duration),
    Lost,
    Failed(String),
}

/// The planner's answer to a pair, through the client library (several round trips for a
/// plan longer than one reply).
fn ask_planner(client: &mut PlannerClient, case: &Case) -> Outcome {
    let t = Instant::now();
    match client.plan(case.start, Goal::Config(case.goal), None) {
        Ok(plan) => Outcome::Answer(Status::Ok, plan.path(), t.elapsed()),
        Err(ClientError::Rejected(r)) => Outcome::Answer(r.status, Vec::new(), t.elapsed()),
        Err(ClientError::Timeout { .. }) => Outcome::Lost,
        Err(e) => Outcome::Failed(e.to_string()),
    }
}

/// The echo of the same pair: the same requests, as many round trips and the same reply
/// sizes as the planner's answer.
fn ask_echo(client: &mut PlannerClient, case: &Case) -> Outcome {
    let base = WireRequest::encode(
        &Request::Plan {
            start: Start::Config(case.start),
            goal: Goal::Config(case.goal),
            max_steps: u32::MAX,
            offset: 0,
            robust: false,
        },
        0,
    );
    let t = Instant::now();
    let total = case.path.len();
    let mut got = 0usize;
    loop {
        let mut wire = base;
        wire.offset = got as u32;
        wire.echo_len = (total - got).min(MAX_REPLY_CONFIGS) as u32;
        match client.send_raw(wire) {
            Ok(reply) if reply.steps.len() == wire.echo_len as usize => {
                got += reply.steps.len();
            }
            Ok(reply) => {
                return Outcome::Failed(format!(
                    "echo of {} configurations came back with {}",
                    wire.echo_len,
                    reply.steps.len()
                ))
            }
            Err(ClientError::Timeout { .. }) => return Outcome::Lost,
            Err(e) => return Outcome::Failed(e.to_string()),
        }
        if got >= total {
            break;
        }
    }
    // The echo's ids are not the plan's; report the expected path, the sizes were checked.
    Outcome::Answer(case.status, case.path.clone(), t.elapsed())
}

fn run_client(
    service: &str,
    pool: &[Case],
    cfg: &LoadtestConfig,
    phase: Phase,
    index: usize,
    thread_seed: u64,
    barrier: &Barrier,
) -> ThreadResult {
    let mut out = ThreadResult::default();
    let mut client = match PlannerClient::connect(service, cfg.timeout) {
        Ok(c) => c,
        Err(e) => {
            out.connect_error = Some(e.to_string());
            barrier.wait();
            return out;
        }
    };
    let mut rng = StdRng::seed_from_u64(thread_seed);
    let mut one = |client: &mut PlannerClient, out: &mut ThreadResult, measure: bool| {
        let case = &pool[rng.gen_range(0..pool.len())];
        let outcome = match phase {
            Phase::Plan => ask_planner(client, case),
            Phase::Echo => ask_echo(client, case),
        };
        let fail = |out: &mut ThreadResult, msg: String| {
            out.errors += 1;
            if out.failures.len() < MAX_REPORTED_FAILURES {
                out.failures.push(msg);
            }
        };
        match outcome {
            Outcome::Answer(status, path, latency) => {
                if measure {
                    out.latencies_ns.push(latency.as_nanos() as u64);
                }
                if status != case.status || path != case.path {
                    out.wrong += 1;
                    fail(
                        out,
                        format!(
                            "{} -> {}: got {} with {} configurations, expected {} with {}",
                            case.start,
                            case.goal,
                            status.name(),
                            path.len(),
                            case.status.name(),
                            case.path.len()
                        ),
                    );
                }
            }
            Outcome::Lost => out.lost += 1,
            Outcome::Failed(e) => fail(out, format!("{} -> {}: {e}", case.start, case.goal)),
        }
    };
    for _ in 0..cfg.warmup {
        one(&mut client, &mut out, false);
    }
    out.latencies_ns.reserve(cfg.queries);
    barrier.wait();
    // Paced: this client's first request comes one interval after the start plus its share
    // of the stagger, so that the server has gone idle after the warm-up.
    let interval = cfg.interval;
    let stagger = interval / cfg.clients.max(1) as u32;
    let mut next = Instant::now() + interval + stagger * index as u32;
    for _ in 0..cfg.queries {
        if !interval.is_zero() {
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
            // Late (the previous request overran): start now, and space the next one a
            // whole interval from this one rather than catching up in a burst.
            next = next.max(now) + interval;
        }
        one(&mut client, &mut out, true);
        if cfg.yield_between && interval.is_zero() {
            std::thread::yield_now();
        }
    }
    out
}

struct PhaseResult {
    latency: Latency,
    errors: u64,
    wrong: u64,
    lost: u64,
    failures: Vec<String>,
}

fn run_phase(
    service: &str,
    pool: &Arc<Vec<Case>>,
    cfg: &LoadtestConfig,
    phase: Phase,
) -> Result<PhaseResult, LoadtestError> {
    // One extra party: this thread starts the clock when every client is connected and
    // warmed up.
    let barrier = Arc::new(Barrier::new(cfg.clients + 1));
    let mut handles = Vec::with_capacity(cfg.clients);
    for i in 0..cfg.clients {
        let pool = pool.clone();
        let cfg_t = cfg.clone();
        let barrier = barrier.clone();
        let service = service.to_string();
        let seed = cfg.seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(i as u64 + 1));
        let h = std::thread::Builder::new()
            .name(format!("loadtest-{i}"))
            .spawn(move || run_client(&service, &pool, &cfg_t, phase, i, seed, &barrier))
            .map_err(|e| LoadtestError::Config(format!("cannot spawn client thread: {e}")))?;
        handles.push(h);
    }
    barrier.wait();
    let t0 = Instant::now();
    let mut results = Vec::with_capacity(cfg.clients);
    for h in handles {
        results.push(h.join().unwrap_or_else(|_| ThreadResult {
            connect_error: Some("client thread panicked".into()),
            ..ThreadResult::default()
        }));
    }
    let wall = t0.elapsed();
    if let Some(e) = results.iter().find_map(|r| r.connect_error.clone()) {
        return Err(LoadtestError::Config(format!(
            "a load-test client failed to connect: {e}"
        )));
    }
    let mut all: Vec<u64> = Vec::with_capacity(cfg.clients * cfg.queries);
    let mut res = PhaseResult {
        latency: Latency::default(),
        errors: 0,
        wrong: 0,
        lost: 0,
        failures: Vec::new(),
    };
    for r in results {
        all.extend_from_slice(&r.latencies_ns);
        res.errors += r.errors;
        res.wrong += r.wrong;
        res.lost += r.lost;
        for f in r.failures {
            if res.failures.len() < MAX_REPORTED_FAILURES {
                res.failures.push(f);
            }
        }
    }
    res.latency = summarize(&mut all, wall);
    Ok(res)
}

fn summarize(ns: &mut [u64], wall: Duration) -> Latency {
    if ns.is_empty() {
        return Latency::default();
    }
    ns.sort_unstable();
    let pick = |q: f64| -> f64 {
        // Nearest rank: the smallest value with at least q of the samples at or below it.
        let rank = (q * ns.len() as f64).ceil() as usize;
        ns[rank.clamp(1, ns.len()) - 1] as f64 / 1000.0
    };
    let sum: u128 = ns.iter().map(|&v| v as u128).sum();
    Latency {
        p50_us: pick(0.50),
        p99_us: pick(0.99),
        p999_us: pick(0.999),
        max_us: ns[ns.len() - 1] as f64 / 1000.0,
        mean_us: sum as f64 / ns.len() as f64 / 1000.0,
        qps: ns.len() as f64 / wall.as_secs_f64().max(1e-9),
        replies: ns.len() as u64,
    }
}

/// Runs the load test against the server on `cfg.service`.
pub fn run(cfg: &LoadtestConfig) -> Result<LoadtestReport, LoadtestError> {
    // One port is the control client below, one is spare for a concurrent `planner query`.
    if cfg.clients == 0 || cfg.clients > transport::MAX_CLIENTS - 2 {
        return Err(LoadtestError::Config(format!(
            "--clients must be between 1 and {}",
            transport::MAX_CLIENTS - 2
        )));
    }
    if cfg.queries == 0 || cfg.pool == 0 {
        return Err(LoadtestError::Config(
            "--queries and the pair pool must be positive".into(),
        ));
    }
    let mut control = PlannerClient::connect(&cfg.service, cfg.timeout)?;
    let info = control.info()?;
    let path = cfg
        .graph
        .clone()
        .or(info.graph_path.clone())
        .ok_or(LoadtestError::NoGraphPath)?;
    let mut graph = Graph::open(&path)?;
    let library_label_jumps = graph
        .add_label_jumps(planner_core::budget::available_memory())
        .is_ok();
    if graph.graph_hash() != info.graph_hash {
        return Err(LoadtestError::HashMismatch {
            server: info.graph_hash,
            file: graph.graph_hash(),
            path,
        });
    }
    let (pool, mut lib_ns) = build_pool(&graph, cfg)?;
    let pool = Arc::new(pool);
    let library = summarize(&mut lib_ns, Duration::from_secs(1));
    let reachable: Vec<&Case> = pool.iter().filter(|c| c.status == Status::Ok).collect();
    let mean_steps = if reachable.is_empty() {
        0.0
    } else {
        reachable
            .iter()
            .map(|c| c.path.len().saturating_sub(1) as f64)
            .sum::<f64>()
            / reachable.len() as f64
    };

    let plan = run_phase(&cfg.service, &pool, cfg, Phase::Plan)?;
    let echo = if cfg.skip_echo {
        None
    } else {
        // Unique per process, so that concurrent load tests do not share an echo server.
        let echo_service = format!("{}/echo-{}", cfg.service, std::process::id());
        let echo_server = EchoServer::spawn(&echo_service)?;
        let r = run_phase(&echo_service, &pool, cfg, Phase::Echo);
        echo_server.stop();
        Some(r?)
    };
    let e = echo.as_ref();
    let mut failures = plan.failures.clone();
    if let Some(e) = e {
        failures.extend(e.failures.iter().cloned());
    }
    failures.truncate(MAX_REPORTED_FAILURES);
    Ok(LoadtestReport {
        plan_p50_us: plan.latency.p50_us,
        plan_p99_us: plan.latency.p99_us,
        plan_p999_us: plan.latency.p999_us,
        plan_max_us: plan.latency.max_us,
        plan_mean_us: plan.latency.mean_us,
        echo_p50_us: e.map_or(0.0, |e| e.latency.p50_us),
        echo_p99_us: e.map_or(0.0, |e| e.latency.p99_us),
        echo_p999_us: e.map_or(0.0, |e| e.latency.p999_us),
        echo_max_us: e.map_or(0.0, |e| e.latency.max_us),
        library_p50_us: library.p50_us,
        library_p99_us: library.p99_us,
        library_label_jumps,
        errors: plan.errors + e.map_or(0, |e| e.errors),
        wrong_answers: plan.wrong,
        lost: plan.lost + e.map_or(0, |e| e.lost),
        qps: plan.latency.qps,
        echo_qps: e.map_or(0.0, |e| e.latency.qps),
        clients: cfg.clients,
        queries: cfg.queries,
        pairs: cfg.pairs.name().to_string(),
        pool_pairs: pool.len(),
        reachable_share: reachable.len() as f64 / pool.len() as f64,
        mean_steps,
        yield_between: cfg.yield_between,
        interval_ms: cfg.interval.as_secs_f64() * 1000.0,
        graph_hash: info.graph_hash,
        first_failures: failures,
    })
}

impl LoadtestReport {
    /// A human-readable summary.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "load test: {} clients x {} queries{}, {} pairs (pool {}, {:.0}% reachable, mean {:.1} steps), graph {:016x}\n",
            self.clients,
            self.queries,
            if self.interval_ms > 0.0 {
                format!(" paced every {} ms", self.interval_ms)
            } else if self.yield_between {
                String::new()
            } else {
                " (no yield between requests)".to_string()
            },
            self.pairs,
            self.pool_pairs,
            self.reachable_share * 100.0,
            self.mean_steps,
            self.graph_hash
        );
        s += &format!(
            "plan: {:>10.0} q/s   p50 {:>8.2} us   p99 {:>8.2} us   p99.9 {:>8.2} us   max {:>9.2} us\n",
            self.qps, self.plan_p50_us, self.plan_p99_us, self.plan_p999_us, self.plan_max_us
        );
        s += &format!(
            "echo: {:>10.0} q/s   p50 {:>8.2} us   p99 {:>8.2} us   p99.9 {:>8.2} us   max {:>9.2} us\n",
            self.echo_qps, self.echo_p50_us, self.echo_p99_us, self.echo_p999_us, self.echo_max_us
        );
        s += &format!(
            "library alone (no IPC{}): p50 {:.2} us   p99 {:.2} us\n",
            if self.library_label_jumps {
                ", label jumps"
            } else {
                ""
            },
            self.library_p50_us,
            self.library_p99_us
        );
        s += &format!(
            "errors: {} (wrong answers {}), lost: {}\n",
            self.errors, self.wrong_answers, self.lost
        );
        for f in &self.first_failures {
            s += &format!("  failure: {f}\n");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_use_nearest_rank() {
        let mut v: Vec<u64> = (1..=1000).map(|i| i * 1000).collect();
        let l = summarize(&mut v, Duration::from_secs(1));
        assert_eq!(l.p50_us, 500.0);
        assert_eq!(l.p99_us, 990.0);
        assert_eq!(l.p999_us, 999.0);
        assert_eq!(l.max_us, 1000.0);
        assert_eq!(l.replies, 1000);
        assert_eq!(summarize(&mut [], Duration::from_secs(1)).replies, 0);
    }
}

#[cfg(test)]
mod paced_tests {
    use super::*;
    use crate::test_support::{unique_service, write_chain_graph, ServerThread};

    #[test]
    fn a_paced_load_test_reports_its_interval() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("chain.graph");
        write_chain_graph(&path, 30);
        let service = unique_service("paced");
        let _server = ServerThread::start(&path, &service, crate::wake::IDLE_WAIT);
        let cfg = LoadtestConfig {
            service: service.clone(),
            clients: 2,
            queries: 12,
            pool: 16,
            warmup: 2,
            interval: Duration::from_millis(3),
            timeout: Duration::from_secs(20),
            ..LoadtestConfig::default()
        };
        let t0 = Instant::now();
        let report = run(&cfg).expect("load test");
        assert_eq!(report.interval_ms, 3.0);
        assert_eq!((report.errors, report.lost), (0, 0), "{report:?}");
        assert_eq!(report.clients, 2);
        assert_eq!(report.queries, 12);
        assert!(report.echo_p50_us > 0.0, "the echo ran: {report:?}");
        // Two phases of 12 paced requests: at least 2 x 11 intervals.
        assert!(t0.elapsed() >= Duration::from_millis(2 * 11 * 3));
        assert!(report.to_text().contains("paced every 3 ms"));
    }
}
