//! The iceoryx2 services of an executor, both ends: the names and limits of
//! `schemas::executor`'s services, and [`ExecutorClient`] and [`ProgressWatch`], what the
//! command-line clients (`gripper-bridge submit | cancel | status | watch`) use.
//!
//! | service               | pattern           | created by          | limits |
//! |-----------------------|-------------------|---------------------|--------|
//! | `NAME/exec/request`   | request-response  | the executor        | 2 servers, 32 clients, 1 request in flight per client |
//! | `NAME/exec/wake`      | event             | either (same limits) | 2 listeners, 32 notifiers |
//! | `NAME/exec/progress`  | publish-subscribe | either (same limits) | 2 publishers, 16 subscribers, buffer [`PROGRESS_BUFFER`], history 0, safe overflow |
//! | `NAME/exec/notify`    | event             | either (same limits) | 16 listeners, 2 notifiers |
//!
//! A client sends its request and then notifies `NAME/exec/wake`: the idle executor blocks
//! on that listener instead of polling (requests come at human or cell-controller rates,
//! so the notification's system call costs nothing that matters). The executor notifies
//! `NAME/exec/notify` after every progress message, so that a watcher blocks too. A
//! watcher that falls more than [`PROGRESS_BUFFER`] messages behind loses the oldest (the
//! executor never waits for a watcher); `msg_seq` shows the gap.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::port_factory::request_response::PortFactory as RrFactory;
use planner_server::transport::{create_node, Backoff, BackoffPolicy};
use schemas::executor::{
    ExecProgress, ExecReply, ExecRequest, ExecWireError, RequestKind, EXECUTOR_PROTOCOL_VERSION,
};
use thiserror::Error;

/// The executor name used unless told otherwise.
pub const DEFAULT_EXECUTOR: &str = "gripper/executor";

/// Progress messages a subscriber's buffer holds (a 24-step plan publishes about 300).
pub const PROGRESS_BUFFER: usize = 1024;

const MAX_CLIENTS: usize = 32;
const MAX_WATCHERS: usize = 16;
const MAX_NODES: usize = 64;

/// The request-response service.
pub type RequestService = RrFactory<ipc::Service, ExecRequest, (), ExecReply, ()>;
/// The progress service.
pub type ProgressService = PubSubFactory<ipc::Service, ExecProgress, ()>;

/// A failure of the executor's transport.
#[derive(Debug, Error)]
pub enum ExecIpcError {
    /// No executor serves the name.
    #[error("no executor serves `{name}` (waited {waited:?})")]
    NoExecutor {
        /// The executor name.
        name: String,
        /// How long it was waited for.
        waited: Duration,
    },
    /// The executor did not answer in time.
    #[error("the executor `{name}` did not answer within {timeout:?}")]
    Timeout {
        /// The executor name.
        name: String,
        /// The timeout.
        timeout: Duration,
    },
    /// The executor's reply is malformed.
    #[error("malformed reply from the executor `{name}`: {source}")]
    BadReply {
        /// The executor name.
        name: String,
        /// What is wrong.
        #[source]
        source: ExecWireError,
    },
    /// iceoryx2 failed.
    #[error("executor transport `{name}`: {reason}")]
    Ipc {
        /// The executor name.
        name: String,
        /// What failed.
        reason: String,
    },
}

pub(crate) fn ipc_err(name: &str, what: &str, e: impl std::fmt::Debug) -> ExecIpcError {
    ExecIpcError::Ipc {
        name: name.to_string(),
        reason: format!("{what}: {e:?}"),
    }
}

fn service_name(name: &str, suffix: &str) -> Result<ServiceName, ExecIpcError> {
    let full = format!("{name}/exec/{suffix}");
    ServiceName::new(&full).map_err(|e| ipc_err(name, &format!("invalid service name `{full}`"), e))
}

/// Creates (executor) the request-response service.
pub(crate) fn create_request_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<RequestService, ExecIpcError> {
    node.service_builder(&service_name(name, "request")?)
        .request_response::<ExecRequest, ExecReply>()
        .max_clients(MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_servers(2)
        .max_active_requests_per_client(2)
        .max_response_buffer_size(2)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .open_or_create()
        .map_err(|e| ipc_err(name, "cannot open or create the request service", e))
}

/// Opens an event service (both sides create it with the same limits).
pub(crate) fn event_service(
    node: &Node<ipc::Service>,
    name: &str,
    suffix: &str,
    listeners: usize,
    notifiers: usize,
) -> Result<EventFactory<ipc::Service>, ExecIpcError> {
    node.service_builder(&service_name(name, suffix)?)
        .event()
        .max_listeners(listeners)
        .max_notifiers(notifiers)
        .max_nodes(MAX_NODES)
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create()
        .map_err(|e| ipc_err(name, &format!("cannot open or create `{suffix}`"), e))
}

/// `NAME/exec/wake`.
pub(crate) fn wake_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<EventFactory<ipc::Service>, ExecIpcError> {
    event_service(node, name, "wake", 2, MAX_CLIENTS)
}

/// `NAME/exec/notify`.
pub(crate) fn notify_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<EventFactory<ipc::Service>, ExecIpcError> {
    event_service(node, name, "notify", MAX_WATCHERS, 2)
}

/// `NAME/exec/progress`.
pub(crate) fn progress_service(
    node: &Node<ipc::Service>,
    name: &str,
) -> Result<ProgressService, ExecIpcError> {
    node.service_builder(&service_name(name, "progress")?)
        .publish_subscribe::<ExecProgress>()
        .max_publishers(2)
        .max_subscribers(MAX_WATCHERS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(PROGRESS_BUFFER)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| ipc_err(name, "cannot open or create the progress service", e))
}

/// How a client waits for a reply: spin a little, yield, then sleep at most 0.5 ms.
const CLIENT_POLL: BackoffPolicy = BackoffPolicy {
    spin: Duration::from_micros(5),
    yield_until: Duration::from_millis(1),
    sleep_min: Duration::from_micros(50),
    sleep_max: Duration::from_micros(500),
};

/// A client of an executor's request service.
pub struct ExecutorClient {
    // Ports before services before the node.
    port: Client<ipc::Service, ExecRequest, (), ExecReply, ()>,
    wake: Notifier<ipc::Service>,
    _wake_service: EventFactory<ipc::Service>,
    _service: RequestService,
    _node: Node<ipc::Service>,
    name: String,
    timeout: Duration,
    next_id: u64,
}

impl std::fmt::Debug for ExecutorClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExecutorClient")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl ExecutorClient {
    /// Connects to executor `name`, waiting up to `timeout` for it; the same timeout bounds
    /// every request.
    pub fn connect(name: &str, timeout: Duration) -> Result<ExecutorClient, ExecIpcError> {
        let node = create_node("gripper-exec-client").map_err(|e| ipc_err(name, "node", e))?;
        let start = Instant::now();
        let no_executor = || ExecIpcError::NoExecutor {
            name: name.to_string(),
            waited: start.elapsed(),
        };
        let sname = service_name(name, "request")?;
        let mut backoff = Backoff::new(BackoffPolicy::CLIENT);
        // Clients only open: "no executor" must not look like silence.
        let service = loop {
            match node
                .service_builder(&sname)
                .request_response::<ExecRequest, ExecReply>()
                .open()
            {
                Ok(s) => break s,
                Err(_) if start.elapsed() < timeout => backoff.idle(),
                Err(_) => return Err(no_executor()),
            }
        };
        while service.dynamic_config().number_of_servers() == 0 {
            if start.elapsed() >= timeout {
                return Err(no_executor());
            }
            backoff.idle();
        }
        let port = service
            .client_builder()
            .create()
            .map_err(|e| ipc_err(name, "client port", e))?;
        let wake_service = wake_service(&node, name)?;
        let wake = wake_service
            .notifier_builder()
            .create()
            .map_err(|e| ipc_err(name, "wake notifier", e))?;
        Ok(ExecutorClient {
            port,
            wake,
            _wake_service: wake_service,
            _service: service,
            _node: node,
            name: name.to_string(),
            timeout,
            next_id: (std::process::id() as u64) << 32,
        })
    }

    /// Sends `request` (its id is set here) and waits for the reply, which is validated.
    pub fn request(&mut self, mut request: ExecRequest) -> Result<ExecReply, ExecIpcError> {
        self.next_id += 1;
        request.request_id = self.next_id;
        request.version = EXECUTOR_PROTOCOL_VERSION;
        let start = Instant::now();
        let pending = self
            .port
            .send_copy(request)
            .map_err(|e| ipc_err(&self.name, "send", e))?;
        if pending.number_of_server_connections() == 0 {
            return Err(ExecIpcError::NoExecutor {
                name: self.name.clone(),
                waited: Duration::ZERO,
            });
        }
        self.wake
            .notify()
            .map_err(|e| ipc_err(&self.name, "wake the executor", e))?;
        let mut backoff = Backoff::new(CLIENT_POLL);
        loop {
            if let Some(r) = pending
                .receive()
                .map_err(|e| ipc_err(&self.name, "receive", e))?
            {
                let reply = *r.payload();
                reply.validate().map_err(|source| ExecIpcError::BadReply {
                    name: self.name.clone(),
                    source,
                })?;
                if reply.request_id != request.request_id {
                    continue;
                }
                return Ok(reply);
            }
            if start.elapsed() >= self.timeout {
                return Err(ExecIpcError::Timeout {
                    name: self.name.clone(),
                    timeout: self.timeout,
                });
            }
            backoff.idle();
        }
    }

    /// A request of `kind` with no arguments (Cancel, Resume, Status).
    pub fn simple(&mut self, kind: RequestKind) -> Result<ExecReply, ExecIpcError> {
        self.request(ExecRequest::new(kind))
    }
}

/// A subscriber to an executor's progress.
pub struct ProgressWatch {
    subscriber: Subscriber<ipc::Service, ExecProgress, ()>,
    listener: Listener<ipc::Service>,
    _notify: EventFactory<ipc::Service>,
    _service: ProgressService,
    _node: Node<ipc::Service>,
    name: String,
}

impl ProgressWatch {
    /// Subscribes to executor `name`'s progress (the executor need not run yet: messages
    /// published from now on arrive).
    pub fn open(name: &str) -> Result<ProgressWatch, ExecIpcError> {
        let node = create_node("gripper-exec-watch").map_err(|e| ipc_err(name, "node", e))?;
        let service = progress_service(&node, name)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err(name, "progress subscriber", e))?;
        let notify = notify_service(&node, name)?;
        let listener = notify
            .listener_builder()
            .create()
            .map_err(|e| ipc_err(name, "progress listener", e))?;
        Ok(ProgressWatch {
            subscriber,
            listener,
            _notify: notify,
            _service: service,
            _node: node,
            name: name.to_string(),
        })
    }

    /// The next message, waiting at most `timeout` for one (`None`: none came). Malformed
    /// messages are an error.
    pub fn next(&mut self, timeout: Duration) -> Result<Option<ExecProgress>, ExecIpcError> {
        let start = Instant::now();
        loop {
            if let Some(s) = self
                .subscriber
                .receive()
                .map_err(|e| ipc_err(&self.name, "receive progress", e))?
            {
                let p = *s.payload();
                p.validate().map_err(|source| ExecIpcError::BadReply {
                    name: self.name.clone(),
                    source,
                })?;
                return Ok(Some(p));
            }
            let left = timeout.saturating_sub(start.elapsed());
            if left.is_zero() {
                return Ok(None);
            }
            // The executor notifies after publishing: a notification that came before
            // this wait is pending and returns it at once. The slice bounds the wait for a
            // notification lost with a dead executor.
            let _ = self
                .listener
                .timed_wait(|_| {}, left.min(Duration::from_millis(100)));
        }
    }
}
