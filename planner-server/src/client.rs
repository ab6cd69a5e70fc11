//! A blocking client of the planner service.
//!
//! Every call has a timeout: a server that is gone, stuck or was never started turns into a
//! [`ClientError`] naming the service, never into a hang. A client owns its own iceoryx2
//! node, so one client per thread is the way to use it concurrently.
//!
//! A client follows the wake-up protocol of [`crate::wake`]: after each request it wakes the
//! server if the server said it sleeps, and when it expects a long wait (the server was
//! asleep, or the request is a Reload) it asks to be woken with the reply and blocks once
//! it has polled for [`CLIENT_BLOCK_AFTER`].

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::prelude::*;
use schemas::ipc::{
    decode_version, kind, Field, Goal, PlanStep, Pose, PoseBox, ReplyHeader, Request, Start,
    Status, WireRequest, MAX_REPLY_CONFIGS, PROTOCOL_VERSION,
};
use thiserror::Error;

use crate::transport::{self, Backoff, BackoffPolicy, ClientPort, PlannerService};
use crate::wake::{ClientWake, CLIENT_BLOCK_AFTER, IDLE_WAIT};

/// Why a call failed.
#[derive(Debug, Error)]
pub enum ClientError {
    /// The service name is not a valid iceoryx2 service name.
    #[error("{0}")]
    ServiceName(String),
    /// The iceoryx2 node or port could not be created.
    #[error("iceoryx2 setup failed for service `{service}`: {reason}")]
    Setup {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// No server serves the service (it does not exist, or has no server port).
    #[error("no planner server is serving on `{service}` (waited {waited:?}); start one with `planner serve --service {service}`")]
    NoServer {
        /// The service.
        service: String,
        /// How long the client waited for one to appear.
        waited: Duration,
    },
    /// The request went out but no reply came within the timeout.
    #[error("no reply from the planner server on `{service}` within {timeout:?} (request {request_id}); the server may have died or be overloaded")]
    Timeout {
        /// The service.
        service: String,
        /// The timeout.
        timeout: Duration,
        /// The request's id.
        request_id: u64,
    },
    /// The server dropped the request without replying (it is shutting down or died).
    #[error("the planner server on `{service}` closed request {request_id} without a reply")]
    Dropped {
        /// The service.
        service: String,
        /// The request's id.
        request_id: u64,
    },
    /// Sending or receiving failed in iceoryx2.
    #[error("IPC failure on `{service}`: {reason}")]
    Ipc {
        /// The service.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// The server answered with an error status.
    #[error("{0}")]
    Rejected(Rejection),
    /// The reply does not follow the protocol.
    #[error("malformed reply from the planner server: {0}")]
    BadReply(String),
}

/// An error reply: the status, its detail and the server's text.
#[derive(Clone, Debug, PartialEq)]
pub struct Rejection {
    /// The status (never [`Status::Ok`]).
    pub status: Status,
    /// The status detail (see [`Status`]).
    pub detail: u32,
    /// The server's text (the reason of a failed reload), if any.
    pub text: Option<String>,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let d = self.detail;
        match self.status {
            Status::Ok => write!(f, "no error"),
            Status::UnknownKind => write!(f, "the server does not know request kind {d}"),
            Status::BadVersion => write!(
                f,
                "protocol version mismatch: request had version {d}, server speaks {PROTOCOL_VERSION}"
            ),
            Status::BadField => {
                match Field::from_u32(d) {
                    Some(field) => write!(f, "invalid request field `{}`", field.name())?,
                    None => write!(f, "invalid request field (code {d})")?,
                }
                match &self.text {
                    Some(t) => write!(f, ": {t}"),
                    None => Ok(()),
                }
            }
            Status::UnknownConfig => write!(f, "unknown configuration id {d}"),
            Status::StepLimitZero => write!(f, "the step limit must be at least 1"),
            Status::UnreachableOtherBaseFace => write!(
                f,
                "unreachable: the goal rests on another base face (no transition changes it)"
            ),
            Status::UnreachableOtherComponent => {
                write!(f, "unreachable: the goal is in another component of the graph")
            }
            Status::NotReachable => write!(f, "unreachable: no path leads from start to goal"),
            Status::StepLimitExceeded => {
                write!(f, "every plan to the goal needs more than {d} steps")
            }
            Status::ReloadFailed => write!(
                f,
                "reload failed ({}); the server keeps serving the old graph",
                self.text.as_deref().unwrap_or("no reason given")
            ),
            Status::NoConfigNearPose => {
                write!(f, "no configuration rests on base face {d}")
            }
            Status::Internal => write!(f, "the server could not build the reply; retry"),
            Status::NoCapture => write!(
                f,
                "no configuration captures the observed pose: every one's margin for the box is negative"
            ),
            Status::NoConfigInRegion => {
                write!(f, "no configuration's pose lies in the goal region")
            }
        }
    }
}

/// A reply as received: its header, and its steps copied out of shared memory.
#[derive(Clone, Debug)]
pub struct RawReply {
    /// The header (already checked: version, request id, known status).
    pub header: ReplyHeader,
    /// The status.
    pub status: Status,
    /// The payload.
    pub steps: Vec<PlanStep>,
    /// The round trip, from just before sending to just after receiving.
    pub latency: Duration,
}

/// A plan: the configurations s0..sn.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanReply {
    /// Every configuration of the plan, start first, goal last.
    pub configs: Vec<PlanStep>,
    /// Hash of the graph the plan was computed on.
    pub graph_hash: u64,
}

impl PlanReply {
    /// Number of steps (transitions), one less than the number of configurations.
    pub fn num_steps(&self) -> usize {
        self.configs.len().saturating_sub(1)
    }

    /// The configuration ids, start first.
    pub fn path(&self) -> Vec<u32> {
        self.configs.iter().map(|s| s.id).collect()
    }
}

/// Facts about the server and its graph.
#[derive(Clone, Debug, PartialEq)]
pub struct ServerInfo {
    /// Hash of the graph file.
    pub graph_hash: u64,
    /// Number of configurations.
    pub num_configs: u64,
    /// Number of edges.
    pub num_edges: u64,
    /// The server's version (major, minor, patch).
    pub server_version: (u32, u32, u32),
    /// The protocol version.
    pub protocol_version: u32,
    /// The graph file the server maps, if its path fits the reply.
    pub graph_path: Option<PathBuf>,
}

/// When a client asks to be woken with its reply, and how it waits for it (see
/// [`crate::wake`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WaitPolicy {
    /// Ask for a notification with every reply, not only when a long wait is expected
    /// (the server asleep, a Reload): for a client that would rather block than poll. Every
    /// asking request costs the server a notification after the reply.
    pub always_ask: bool,
    /// Poll this long for a reply that was asked to come with a notification, then block.
    pub block_after: Duration,
    /// Block at most this long at a time before looking at the reply (and whether the server
    /// is still there) again.
    pub block_slice: Duration,
}

impl Default for WaitPolicy {
    fn default() -> Self {
        WaitPolicy {
            always_ask: false,
            block_after: CLIENT_BLOCK_AFTER,
            block_slice: IDLE_WAIT,
        }
    }
}

/// A connection to the planner service.
pub struct PlannerClient {
    // Drop order: ports, then service, then node.
    port: ClientPort,
    wake: ClientWake,
    _service: PlannerService,
    _node: Node<ipc::Service>,
    service: String,
    timeout: Duration,
    wait: WaitPolicy,
    next_id: u64,
    /// Requests after which this client found the server asleep and notified it.
    server_wakeups: u64,
}

impl std::fmt::Debug for PlannerClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlannerClient")
            .field("service", &self.service)
            .field("timeout", &self.timeout)
            .field("wait", &self.wait)
            .finish_non_exhaustive()
    }
}

impl PlannerClient {
    /// Connects to the service, waiting up to `timeout` for a server to be there. The same
    /// `timeout` then bounds every call (see [`PlannerClient::set_timeout`]).
    pub fn connect(service: &str, timeout: Duration) -> Result<PlannerClient, ClientError> {
        let name = transport::service_name(service).map_err(ClientError::ServiceName)?;
        let setup = |reason: String| ClientError::Setup {
            service: service.to_string(),
            reason,
        };
        let node = transport::create_node("planner-client").map_err(setup)?;
        let start = Instant::now();
        let no_server = || ClientError::NoServer {
            service: service.to_string(),
            waited: start.elapsed(),
        };
        let mut backoff = Backoff::new(BackoffPolicy::CLIENT);
        let svc = loop {
            match transport::open_service(&node, &name) {
                Ok(s) => break s,
                Err(e) => {
                    if start.elapsed() >= timeout {
                        return Err(match e {
                            iceoryx2::service::builder::request_response::RequestResponseOpenError::DoesNotExist => no_server(),
                            other => setup(format!("cannot open the service: {other:?}")),
                        });
                    }
                    backoff.idle();
                }
            }
        };
        let port = svc
            .client_builder()
            .create()
            .map_err(|e| setup(format!("cannot create client port: {e:?}")))?;
        // The service can outlive its server (other clients keep it open): wait for a
        // server port, or the first call would only time out.
        while svc.dynamic_config().number_of_servers() == 0 {
            if start.elapsed() >= timeout {
                return Err(no_server());
            }
            backoff.idle();
        }
        // A server creates its wake-up services before its port, so they are there now;
        // the retries cover a server that is being replaced meanwhile.
        let wake = loop {
            match ClientWake::open(&node, service) {
                Ok(w) => break w,
                Err(e) => {
                    if start.elapsed() >= timeout {
                        return Err(setup(e.to_string()));
                    }
                    backoff.idle();
                }
            }
        };
        Ok(PlannerClient {
            port,
            wake,
            _service: svc,
            _node: node,
            service: service.to_string(),
            timeout,
            wait: WaitPolicy::default(),
            server_wakeups: 0,
            // Distinct per client, so that ids in logs are not all 1, 2, 3...
            next_id: (std::process::id() as u64) << 32,
        })
    }

    /// Whether this client wakes a sleeping server by its doorbell (one futex wake; see
    /// [`crate::doorbell`]), rather than by the event service.
    pub fn wakes_by_doorbell(&self) -> bool {
        self.wake.has_doorbell()
    }

    /// From now on wakes the server by the event, as a client in another language does.
    #[cfg(test)]
    pub(crate) fn wake_by_event(&mut self) {
        self.wake.forget_doorbell();
    }

    /// The service this client talks to.
    pub fn service(&self) -> &str {
        &self.service
    }

    /// Changes the timeout of later calls.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// How many of this client's requests found the server asleep (and woke it).
    pub fn server_wakeups(&self) -> u64 {
        self.server_wakeups
    }

    /// Changes how later calls wait for their replies.
    pub fn set_wait_policy(&mut self, wait: WaitPolicy) {
        self.wait = wait;
    }

    /// Sends a request as-is (any bytes, any fields) and waits for its reply. The reply is
    /// checked for protocol conformance, but an error status is returned as a reply, not as
    /// an error: this is the level the load test and the robustness tests work at.
    ///
    /// `request_id` in `wire` is overwritten with a fresh id.
    pub fn send_raw(&mut self, mut wire: WireRequest) -> Result<RawReply, ClientError> {
        self.next_id = self.next_id.wrapping_add(1);
        let request_id = self.next_id;
        wire.request_id = request_id;
        let ipc = |reason: String| ClientError::Ipc {
            service: self.service.clone(),
            reason,
        };
        let start = Instant::now();
        // A sleeping server is woken now, while the request is being written. Ask to be
        // woken with the reply only when it will be long in coming (the server must wake
        // first, or it is a reload); the server then pays a notification for it (see
        // `crate::wake`).
        let asleep = self.wake.sending();
        let wake_me = self.wait.always_ask || wire.kind == kind::RELOAD || asleep;
        let header = self.wake.header(wake_me);
        let mut request = self
            .port
            .loan_uninit()
            .map_err(|e| ipc(format!("send failed: {e:?}")))?;
        *request.user_header_mut() = header;
        let pending = request
            .write_payload(wire)
            .send()
            .map_err(|e| ipc(format!("send failed: {e:?}")))?;
        if pending.number_of_server_connections() == 0 {
            return Err(ClientError::NoServer {
                service: self.service.clone(),
                waited: Duration::ZERO,
            });
        }
        if self.wake.sent() || asleep {
            self.server_wakeups += 1;
        }
        // A server woken on this processor runs only once this client yields: yielding
        // before the first look lets it start at once, where the look (cold after a long
        // sleep) would come first.
        if asleep && self.wake.server_beside() {
            std::thread::yield_now();
        }
        let mut backoff = Backoff::new(if asleep {
            BackoffPolicy::CLIENT_YIELDING
        } else {
            BackoffPolicy::CLIENT
        });
        loop {
            let received = pending
                .receive()
                .map_err(|e| ipc(format!("receive failed: {e:?}")))?;
            if let Some(response) = received {
                let latency = start.elapsed();
                let header = *response.user_header();
                let steps = response.payload().to_vec();
                return check_reply(header, steps, &wire, latency);
            }
            if !pending.is_connected() {
                // The reply may have landed between the receive and this check.
                if let Some(response) = pending
                    .receive()
                    .map_err(|e| ipc(format!("receive failed: {e:?}")))?
                {
                    let latency = start.elapsed();
                    let header = *response.user_header();
                    let steps = response.payload().to_vec();
                    return check_reply(header, steps, &wire, latency);
                }
                return Err(ClientError::Dropped {
                    service: self.service.clone(),
                    request_id,
                });
            }
            let waited = start.elapsed();
            if waited >= self.timeout {
                return Err(ClientError::Timeout {
                    service: self.service.clone(),
                    timeout: self.timeout,
                    request_id,
                });
            }
            if wake_me && waited >= self.wait.block_after {
                // In slices, to notice a server that died without replying.
                self.wake
                    .block((self.timeout - waited).min(self.wait.block_slice));
            } else {
                backoff.idle();
            }
        }
    }

    /// Sends a request and turns an error status into [`ClientError::Rejected`].
    pub fn call(&mut self, request: &Request) -> Result<RawReply, ClientError> {
        let reply = self.send_raw(WireRequest::encode(request, 0))?;
        if reply.status != Status::Ok {
            return Err(ClientError::Rejected(Rejection {
                status: reply.status,
                detail: reply.header.detail,
                text: reply
                    .header
                    .text()
                    .filter(|t| !t.is_empty())
                    .map(str::to_string),
            }));
        }
        Ok(reply)
    }

    /// The shortest plan from `start` to `goal` with at most `max_steps` steps (`None`: no
    /// limit; `Some(0)` is refused by the server).
    ///
    /// A plan longer than one reply ([`schemas::ipc::MAX_REPLY_CONFIGS`] configurations)
    /// is fetched in parts and returned whole; if the server swaps its graph between two
    /// parts, the question is asked again from the start.
    pub fn plan(
        &mut self,
        start: u32,
        goal: Goal,
        max_steps: Option<u32>,
    ) -> Result<PlanReply, ClientError> {
        self.plan_from(Start::Config(start), goal, max_steps, false)
    }

    /// A plan from `start` (an id, or an observed pose box: the plan then begins with the
    /// configuration that captures it) to `goal`, robust when asked: among the plans with
    /// the fewest steps, one whose least margin is the largest. Every configuration of the
    /// reply carries its margin ([`PlanStep::margin`]).
    pub fn plan_from(
        &mut self,
        start: Start,
        goal: Goal,
        max_steps: Option<u32>,
        robust: bool,
    ) -> Result<PlanReply, ClientError> {
        let max_steps = max_steps.unwrap_or(u32::MAX);
        let reply = self.whole(|offset| Request::Plan {
            start,
            goal,
            max_steps,
            offset,
            robust,
        })?;
        if let Start::Config(start) = start {
            if reply.configs.first().map(|s| s.id) != Some(start) {
                return Err(ClientError::BadReply(format!(
                    "plan does not begin at the start configuration {start}"
                )));
            }
        }
        if let Goal::Config(goal) = goal {
            if reply.configs.last().map(|s| s.id) != Some(goal) {
                return Err(ClientError::BadReply(format!(
                    "plan does not end at the goal configuration {goal}"
                )));
            }
        }
        Ok(reply)
    }

    /// Every configuration that captures `observed`, widest margin first (each with the
    /// box's margin in [`PlanStep::margin`]); none is an empty list.
    pub fn captures(&mut self, observed: PoseBox) -> Result<PlanReply, ClientError> {
        self.whole(|offset| Request::Capture { observed, offset })
    }

    /// The whole answer to the request `ask(offset)` builds, fetched in parts; if the
    /// server swaps its graph between two parts, the question is asked again.
    fn whole(&mut self, ask: impl Fn(u32) -> Request) -> Result<PlanReply, ClientError> {
        // A reload between parts restarts the question; more than a few in a row means
        // the server reloads faster than the answer can be fetched.
        'attempt: for _ in 0..4 {
            let first = self.call(&ask(0))?;
            let (generation, total) = (first.header.generation, first.header.total as usize);
            let graph_hash = first.header.graph_hash;
            let mut configs = first.steps;
            while configs.len() < total {
                let part = self.call(&ask(configs.len() as u32))?;
                if part.header.generation != generation {
                    continue 'attempt;
                }
                if part.header.total as usize != total || part.steps.is_empty() {
                    return Err(ClientError::BadReply(format!(
                        "part at {} of a {total}-configuration answer says total {} with {} configurations",
                        configs.len(),
                        part.header.total,
                        part.steps.len()
                    )));
                }
                configs.extend_from_slice(&part.steps);
            }
            return Ok(PlanReply {
                configs,
                graph_hash,
            });
        }
        Err(ClientError::BadReply(
            "the server swapped graphs while every attempt to fetch the answer was under way"
                .into(),
        ))
    }

    /// The configuration with id `id`.
    pub fn describe(&mut self, id: u32) -> Result<PlanStep, ClientError> {
        let reply = self.call(&Request::Describe { id })?;
        single(reply)
    }

    /// The configuration nearest to `pose` (on the pose's base face).
    pub fn locate(&mut self, pose: Pose) -> Result<PlanStep, ClientError> {
        let reply = self.call(&Request::Locate { pose })?;
        single(reply)
    }

    /// Graph and server facts.
    pub fn info(&mut self) -> Result<ServerInfo, ClientError> {
        let reply = self.call(&Request::Info)?;
        Ok(server_info(&reply.header))
    }

    /// Asks the server to reopen its graph file; returns the facts of the graph now served.
    pub fn reload(&mut self) -> Result<ServerInfo, ClientError> {
        let reply = self.call(&Request::Reload)?;
        Ok(server_info(&reply.header))
    }
}

fn single(reply: RawReply) -> Result<PlanStep, ClientError> {
    match reply.steps.as_slice() {
        [one] => Ok(*one),
        other => Err(ClientError::BadReply(format!(
            "expected one configuration, got {}",
            other.len()
        ))),
    }
}

fn server_info(h: &ReplyHeader) -> ServerInfo {
    ServerInfo {
        graph_hash: h.graph_hash,
        num_configs: h.num_configs,
        num_edges: h.num_edges,
        server_version: decode_version(h.server_version),
        protocol_version: h.version,
        graph_path: h.text().filter(|t| !t.is_empty()).map(PathBuf::from),
    }
}

/// Checks what the server sent back: the reply crossed a process boundary too.
fn check_reply(
    header: ReplyHeader,
    steps: Vec<PlanStep>,
    wire: &WireRequest,
    latency: Duration,
) -> Result<RawReply, ClientError> {
    if header.version != PROTOCOL_VERSION {
        return Err(ClientError::BadReply(format!(
            "server speaks protocol version {}, this client {PROTOCOL_VERSION}",
            header.version
        )));
    }
    if header.request_id != wire.request_id {
        return Err(ClientError::BadReply(format!(
            "reply is for request {}, expected {}",
            header.request_id, wire.request_id
        )));
    }
    let status = Status::from_u32(header.status)
        .ok_or_else(|| ClientError::BadReply(format!("unknown status code {}", header.status)))?;
    if status != Status::Ok && (!steps.is_empty() || header.total != 0) {
        return Err(ClientError::BadReply(format!(
            "error reply ({}) carries configurations",
            status.name()
        )));
    }
    // The payload is the window [offset, offset + len) of a `total`-configuration answer,
    // as long as a reply can hold.
    let (total, offset) = (header.total as usize, header.offset as usize);
    let expected_len = total.saturating_sub(offset).min(MAX_REPLY_CONFIGS);
    if offset > total || (total > 0 && offset == total) || steps.len() != expected_len {
        return Err(ClientError::BadReply(format!(
            "reply holds {} configurations at offset {offset} of {total}",
            steps.len()
        )));
    }
    // A plan of n steps has n + 1 configurations; every other answer (a capture list, one
    // configuration) says 0 steps. The echo service follows the same rules, so the checks
    // cost both sides the same.
    let steps_of_total = if header.kind == kind::PLAN {
        total.saturating_sub(1)
    } else {
        0
    };
    if status == Status::Ok && total > 0 && header.steps as usize != steps_of_total {
        return Err(ClientError::BadReply(format!(
            "reply says {} steps but the answer has {total} configurations",
            header.steps
        )));
    }
    Ok(RawReply {
        header,
        status,
        steps,
        latency,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reply(kind: u32, steps: u32, total: u32) -> (ReplyHeader, Vec<PlanStep>, WireRequest) {
        let wire = WireRequest {
            kind,
            request_id: 7,
            ..WireRequest::default()
        };
        let header = ReplyHeader {
            version: PROTOCOL_VERSION,
            request_id: 7,
            kind,
            steps,
            total,
            ..ReplyHeader::default()
        };
        (header, vec![PlanStep::default(); total as usize], wire)
    }

    #[test]
    fn a_plan_says_its_steps_and_every_other_answer_zero() {
        let check = |(h, s, w): (ReplyHeader, Vec<PlanStep>, WireRequest)| {
            check_reply(h, s, &w, Duration::ZERO).is_ok()
        };
        assert!(check(reply(kind::PLAN, 21, 22)));
        assert!(!check(reply(kind::PLAN, 0, 22)));
        // A capture list of 22 configurations is no 21-step plan (the server says 0).
        assert!(check(reply(kind::CAPTURE, 0, 22)));
        assert!(!check(reply(kind::CAPTURE, 21, 22)));
        assert!(check(reply(kind::DESCRIBE, 0, 1)));
        assert!(!check(reply(kind::DESCRIBE, 1, 1)));
    }
}
