//! What the planner server, the echo service and their clients agree on: the iceoryx2
//! service type, its limits, and how a port polls for the next message. How an idle port
//! stops polling and blocks, and how the other side wakes it, is in [`crate::wake`].
//!
//! # Service limits
//!
//! iceoryx2's defaults (8 clients, 20 nodes) are sized for examples. The creator of a
//! service fixes its limits for good, and here the creator is always a server
//! ([`create_service`]); clients only open ([`open_service`]) and so accept whatever the
//! server chose:
//!
//! | limit                            | value | why                                                    |
//! |----------------------------------|-------|--------------------------------------------------------|
//! | `max_clients`                    | 64    | load tests run tens of clients, each with its own port |
//! | `max_nodes`                      | 128   | every client is its own node; headroom for dead ones   |
//! | `max_servers`                    | 2     | one live server; the second slot keeps a crashed server that is not yet cleaned up from locking the service (a second *live* server is refused by the server itself) |
//! | `max_active_requests_per_client` | 4     | a client waits for each reply; a request it gave up on may still sit at the server while it sends the next |
//! | `max_response_buffer_size`       | 4     | one reply per server and request, with room for a stale one |
//! | `max_borrowed_responses_per_pending_response` | 2 | a client holds one reply at a time   |
//! | reply slice                      | [`MAX_REPLY_CONFIGS`] configurations, static | see below |
//! | preallocated replies             | [`PREALLOCATED_REPLIES`] | see below                 |
//!
//! Reply slices are static, not growable. iceoryx2 sizes the bookkeeping of every
//! server-to-client connection as (segments) x (channels per client) x (reply chunks). A
//! growable segment reserves 255 segments; a client has 2 x (4 + 4) + 2 = 18 channels; and
//! iceoryx2's worst-case chunk formula gives 64 x 8 x 8 = 4096 reply chunks: ~2 x 10^7
//! flags per connection, which the server clears whenever a client goes away, stalling
//! every other client (stalls of most of a second in a load test: `docs/performance.md`,
//! "Waiting and scheduling in the server"). With one static segment
//! and the reply chunks capped at [`PREALLOCATED_REPLIES`] it is 18 x 512 ~ 10^4 flags:
//! microseconds. Long plans still go out whole, in parts (see `schemas::ipc`). The cap is
//! ample for clients that take their replies (every [`crate::client::PlannerClient`]
//! does): 64 clients each holding the most a client can (its response buffer and borrows)
//! need 384 chunks. Beyond that no reply can be loaned until chunks come back, and the
//! requests meanwhile get no answer (their clients time out); the server keeps running.
//!
//! Overflow stays "safe" (the oldest queued message is replaced) so that a stuck or dead
//! peer can never block the other side; the server additionally discards replies that a
//! client cannot take.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::request_response::{
    RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::request_response::PortFactory as RrPortFactory;
use schemas::ipc::{PlanStep, ReplyHeader, WireRequest};

pub use crate::wake::WakeHeader;

/// The service the planner serves on unless told otherwise.
pub const DEFAULT_SERVICE: &str = "planner/plan";

/// Most clients a service accepts at once.
pub const MAX_CLIENTS: usize = 64;
/// Most nodes that may open a service at once.
pub const MAX_NODES: usize = 128;
/// Most server ports on one service (see the module docs for why 2).
pub const MAX_SERVERS: usize = 2;
/// Requests a client may have in flight.
pub const MAX_ACTIVE_REQUESTS_PER_CLIENT: usize = 4;
/// Replies a client's buffer holds before the oldest is replaced.
pub const MAX_RESPONSE_BUFFER: usize = 4;
/// Reply chunks the server preallocates (fewer than iceoryx2's worst-case formula; see the
/// module docs).
pub const PREALLOCATED_REPLIES: usize = 512;
pub use schemas::ipc::MAX_REPLY_CONFIGS;

/// The iceoryx2 service of the planner (and of the echo baseline): a [`WireRequest`] with a
/// [`WakeHeader`] in, a [`ReplyHeader`] and a slice of [`PlanStep`]s out.
pub type PlannerService =
    RrPortFactory<ipc::Service, WireRequest, WakeHeader, [PlanStep], ReplyHeader>;
/// A server port of [`PlannerService`].
pub type ServerPort = Server<ipc::Service, WireRequest, WakeHeader, [PlanStep], ReplyHeader>;
/// A client port of [`PlannerService`].
pub type ClientPort = Client<ipc::Service, WireRequest, WakeHeader, [PlanStep], ReplyHeader>;

/// Keeps iceoryx2 to errors (it warns, for one, on every start that it found no config
/// file), unless `IOX2_LOG_LEVEL` says otherwise. The log level is process-wide, so the
/// binaries call this, not the library.
pub fn quiet_ipc_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// Parses a service name, with the reason if iceoryx2 refuses it.
pub fn service_name(name: &str) -> Result<ServiceName, String> {
    ServiceName::new(name).map_err(|e| format!("invalid service name `{name}`: {e:?}"))
}

/// A node that leaves signals to the application: the server handles SIGINT/SIGTERM/SIGHUP
/// itself (signal-hook), and a library client must not install handlers behind its host's
/// back.
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, String> {
    let node_name =
        NodeName::new(name).map_err(|e| format!("invalid node name `{name}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create iceoryx2 node: {e:?}"))
}

/// Opens the service, creating it with the limits of the module docs if it does not exist.
/// Only servers call this: the creator fixes the limits.
pub fn create_service(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<PlannerService, RequestResponseOpenOrCreateError> {
    node.service_builder(name)
        .request_response::<WireRequest, [PlanStep]>()
        .request_user_header::<WakeHeader>()
        .response_user_header::<ReplyHeader>()
        .max_clients(MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        .max_servers(MAX_SERVERS)
        .max_active_requests_per_client(MAX_ACTIVE_REQUESTS_PER_CLIENT)
        .max_response_buffer_size(MAX_RESPONSE_BUFFER)
        .max_borrowed_responses_per_pending_response(2)
        .enable_safe_overflow_for_requests(true)
        .enable_safe_overflow_for_responses(true)
        .open_or_create()
}

/// Opens an existing service (clients never create one: a service created by a client
/// would carry the client's idea of the limits, and "no server" would look like silence).
pub fn open_service(
    node: &Node<ipc::Service>,
    name: &ServiceName,
) -> Result<PlannerService, RequestResponseOpenError> {
    node.service_builder(name)
        .request_response::<WireRequest, [PlanStep]>()
        .request_user_header::<WakeHeader>()
        .response_user_header::<ReplyHeader>()
        .open()
}

/// Creates a server port with static reply slices of [`MAX_REPLY_CONFIGS`] configurations.
pub fn create_server_port(service: &PlannerService) -> Result<ServerPort, String> {
    service
        .server_builder()
        .initial_max_slice_len(MAX_REPLY_CONFIGS)
        .allocation_strategy(AllocationStrategy::Static)
        .override_response_preallocation(|n| n.min(PREALLOCATED_REPLIES))
        // A client that stopped reading must not stall everybody else.
        .backpressure_strategy(BackpressureStrategy::DiscardData)
        .create()
        .map_err(|e| format!("cannot create server port: {e:?}"))
}

/// How a polling loop waits when there is nothing to do: spin, then yield, then sleep with a
/// doubling interval. See `ARCHITECTURE.md`, "Request scheduling in planner-server".
///
/// The planner server and the echo use only the spin and yield stages of
/// [`BackoffPolicy::SERVER`]: where it would start sleeping, they block until a client
/// wakes them ([`crate::wake`]), and sleep only while a reload is being loaded (its result
/// comes without a notification). Clients sleep while they wait for a server to appear,
/// and for a reply they did not ask to be woken with (the server was busy when they sent).
///
/// The spins are short on purpose. On a loaded machine the scheduler at times puts a
/// client and the server on the same core; then neither can make progress while the
/// other spins, and every microsecond of spin is added to the round trip (the runs that
/// showed it: `docs/performance.md`, "Waiting and scheduling in the server"). A yield
/// costs little when nothing else wants the core (it returns at once), and hands the
/// core over when something does.
#[derive(Clone, Copy, Debug)]
pub struct BackoffPolicy {
    /// Busy-poll this long after the last message (lowest latency under load).
    pub spin: Duration,
    /// Then yield the CPU between polls until this much idle time has passed.
    pub yield_until: Duration,
    /// Then sleep, starting with this interval...
    pub sleep_min: Duration,
    /// ...doubling up to this one (the worst added latency once idle).
    pub sleep_max: Duration,
}

impl BackoffPolicy {
    /// The server's policy. It yields for a millisecond before blocking, not longer: a
    /// server that yields in a loop is always runnable, and on a machine with more busy
    /// threads than cores it crowds the others (a longer window made the load test's echo
    /// phase, which follows the plan phase, worse: `docs/performance.md`).
    pub const SERVER: BackoffPolicy = BackoffPolicy {
        spin: Duration::from_micros(5),
        yield_until: Duration::from_millis(1),
        sleep_min: Duration::from_micros(50),
        sleep_max: Duration::from_millis(1),
    };

    /// A client waiting for its reply: spin briefly, then poll with a yield between polls
    /// (which returns at once on an idle core and lets the server run on a shared one).
    pub const CLIENT: BackoffPolicy = BackoffPolicy {
        spin: Duration::from_micros(5),
        yield_until: Duration::from_millis(5),
        sleep_min: Duration::from_micros(20),
        sleep_max: Duration::from_micros(500),
    };

    /// A client that has just woken a sleeping server: [`BackoffPolicy::CLIENT`] without
    /// the spin. The server's wake-up takes tens of microseconds, and the scheduler often
    /// runs it on the client's processor, which a spinning client would keep from it.
    pub const CLIENT_YIELDING: BackoffPolicy = BackoffPolicy {
        spin: Duration::ZERO,
        ..BackoffPolicy::CLIENT
    };
}

/// The state of one idle period of a polling loop.
#[derive(Debug)]
pub struct Backoff {
    policy: BackoffPolicy,
    idle_since: Option<Instant>,
    sleep: Duration,
}

impl Backoff {
    /// A backoff that starts out busy.
    pub fn new(policy: BackoffPolicy) -> Backoff {
        Backoff {
            policy,
            idle_since: None,
            sleep: policy.sleep_min,
        }
    }

    /// Something arrived: the next idle period starts with spinning again.
    pub fn reset(&mut self) {
        self.idle_since = None;
        self.sleep = self.policy.sleep_min;
    }

    /// How long the loop has been idle.
    pub fn idle_for(&self) -> Duration {
        self.idle_since.map_or(Duration::ZERO, |t| t.elapsed())
    }

    /// Nothing arrived: wait a little, according to how long the loop has been idle.
    pub fn idle(&mut self) {
        let since = *self.idle_since.get_or_insert_with(Instant::now);
        let idle = since.elapsed();
        if idle < self.policy.spin {
            std::hint::spin_loop();
        } else if idle < self.policy.yield_until {
            std::thread::yield_now();
        } else {
            std::thread::sleep(self.sleep);
            self.sleep = (self.sleep * 2).min(self.policy.sleep_max);
        }
    }
}
