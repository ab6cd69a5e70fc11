//! Waking a blocked server (or client) when a request (or reply) arrives, without a system
//! call on the loaded path.
//!
//! Request/response ports cannot be waited on: iceoryx2 only blocks on event listeners. So
//! each planner service `S` comes with a doorbell ([`crate::doorbell`]: a futex word and a
//! count of sleeping servers in a shared page), which the server blocks on and the
//! planner's own clients ring, and three small iceoryx2 services, all created by the
//! server (which fixes their limits) and opened by every client:
//!
//! | service          | pattern                  | ports                                                   | limits |
//! |------------------|--------------------------|---------------------------------------------------------|--------|
//! | `S/wake/server`  | event                    | the server's relay's [`Listener`]; a [`Notifier`] per client, and the server's (to stop its relay) | 2 listeners, 66 notifiers |
//! | `S/wake/client`  | event                    | a [`Listener`] per client; the server's [`Notifier`]    | 64 listeners, 2 notifiers |
//! | `S/wake/state`   | publish-subscribe, `u64` | the server's [`Publisher`] of [`SERVER_AWAKE`] / [`SERVER_SLEEPING`]; a [`Subscriber`] per client | 2 publishers, 64 subscribers, history 1, buffer 2, safe overflow |
//!
//! (2 servers and 64 clients, 128 nodes, as for `S` itself: see [`crate::transport`]. The
//! event services send no events for notifiers coming and going.)
//!
//! and every request carries a [`WakeHeader`] (the request user header of `S`).
//!
//! The state is published, not kept in a blackboard entry: iceoryx2 0.10 never frees a
//! blackboard entry whose writer was killed (issue #2008, `HandleAlreadyExists`), and the
//! clients keep the service alive, so a restarted server could never write it again. A
//! killed publisher is simply cleaned up, and the new one reaches the old subscribers.
//!
//! # Waking the server
//!
//! The server polls while it is busy (see [`crate::transport::BackoffPolicy`]); once it has
//! been idle for [`crate::transport::BackoffPolicy::SERVER`]`.yield_until` it blocks
//! ([`ServerIdle`], [`ServerWake::sleep`]):
//!
//! 1. it reads the doorbell's ring count and counts itself among its sleepers,
//! 2. publishes [`SERVER_SLEEPING`] (unless that is already its last word),
//! 3. issues a sequentially consistent fence,
//! 4. looks at its request queue once more (`has_requests`), and only if it is empty
//! 5. waits on the doorbell (`FUTEX_WAIT` for a ring count other than the one it read), at
//!    most [`IDLE_WAIT`] (so that shutdown, reload and dead-node cleanup still run), then
//!    leaves the sleepers and issues another fence before it looks at the queue.
//!
//! It publishes [`SERVER_AWAKE`] once the replies of the batch that woke it are out (in
//! [`ServerWake::hand_over`], or when it next runs out of work), so that the reply to the
//! request that woke it does not wait for the publishing.
//!
//! A client ([`ClientWake`]) sends its request, issues a sequentially consistent fence, then
//! reads the doorbell's count of sleepers and rings it if that is not zero (one
//! `FUTEX_WAKE`). (It also looks just before sending, and if the server sleeps, rings at
//! once, so that the server's wake-up overlaps the writing of the request; a server woken
//! by a ring polls for [`NOTIFIED_GRACE`] before it may block again. Not when the server
//! sleeps on the client's own processor (the doorbell's `sleeps_on`): it cannot run
//! before the client yields, so that ring would overlap nothing and cost a second one
//! after sending. That is an optimisation: the argument below rests on the look after
//! sending alone.)
//!
//! Clients in other languages, and a Rust client that cannot open the doorbell, use the
//! iceoryx2 services instead: they read the published state and notify `S/wake/server`
//! if the latest says [`SERVER_SLEEPING`], or if none has arrived yet (a subscriber gets
//! the history once the server next looks for new subscribers: on its next publish, or
//! within [`IDLE_WAIT`]). A relay thread in the server blocks on that event's listener and
//! rings the doorbell for every notification, so the server itself blocks on one thing.
//! That path costs a second thread wake-up, and the published state lags the count a
//! little (AWAKE comes after the hand-over), which only costs needless notifications.
//!
//! Why a doorbell, when iceoryx2 has events: after 50 ms asleep everything is cold, and on
//! this kind of VM the event's datagram (a socket send, a receive and a drain inside
//! iceoryx2) took twice what a futex does; a paced round trip of the echo halved
//! (docs/performance.md).
//!
//! **No wake-up is lost.** Both sides store first (the server its place among the
//! sleepers, and its state; the client its request), fence, then load what the other
//! stored. With sequentially consistent fences between the store and the load on each
//! side, at least one side sees the other's store (the store-buffering case of the memory
//! model: the fences are totally ordered, and the side whose fence comes second sees
//! everything stored before the first). So either the client sees a sleeper and rings, or
//! the server's last look finds the request and it does not block. A ring before the
//! server actually blocks is not lost either: it changed the count the server read before
//! counting itself a sleeper, so the futex wait returns at once; and the fence after the
//! wait orders the client's request (stored before the client's fence and its ring)
//! before the server's next look. Through the relay the same holds: the client's request
//! comes before its notification, the notification before the relay's ring; a ring that
//! came before the server read the count is seen by that (sequentially consistent) read,
//! and then so is the request, by the look after it. The remaining outcomes only cost a
//! spurious wake-up: a client that sees a sleeper after the server woke rings needlessly,
//! and the server's next wait returns at once, finds nothing, and waits again.
//!
//! While the server is busy nobody is counted asleep, and a client's whole cost is the
//! fence and one load of the doorbell's shared line: no system call, no shared cache line
//! written.
//!
//! # Waking a client
//!
//! A client decides **before** sending whether it may block for the reply, and says so in
//! the request: [`WakeHeader::flags`] = [`WAKE_ME`] and its listener's id. The server then
//! notifies that listener after it has sent the reply to that request (and on shutdown,
//! every listener). Since the request is what tells the server, there is no race at all:
//! the server cannot send the reply before it has read the header. The notifications of a
//! batch of replies go out once the batch is answered, after the server has yielded the
//! processor once ([`ServerWake::hand_over`]): a client that found the server asleep often
//! shares its processor with it (the scheduler woke the server there), and then reads its
//! reply during that yield, before a notification it no longer needs costs the server a
//! system call. A client asks when
//! it expects a long wait: the server was asleep when it looked (the reply then comes
//! after the server's wake-up), or the request is a Reload (answered once the new graph
//! is loaded). It still polls first (spin, then yield) and only blocks after
//! [`CLIENT_BLOCK_AFTER`], so the common case never pays for its own wake-up; it blocks in
//! slices of at most [`IDLE_WAIT`] and looks at the reply each time, so a stale
//! notification left from an earlier request only costs one extra look. A client that did
//! not ask never blocks: it polls with [`crate::transport::BackoffPolicy::CLIENT`], which
//! is what a busy server calls for. So the loaded path costs the server nothing either.
//!
//! # Clients in other languages (Python, C)
//!
//! A client must do what [`ClientWake`] does; the iceoryx2 bindings have all it takes.
//!
//! Once, after the service `S` has a server:
//!
//! 1. Open `S` with request payload `WireRequest`, request header [`WakeHeader`] (type name
//!    `planner-ipc/WakeHeader/v1`; 24 bytes: `u32 flags`, `u32 cpu`, `u64 listener_hi`,
//!    `u64 listener_lo`), response payload `[PlanStep]` and response header `ReplyHeader`;
//!    create a client port.
//! 2. Open the event service `S/wake/server` and create a notifier. (The doorbell is the
//!    Rust client's faster way in; the server relays the event to it.)
//! 3. Open the publish-subscribe service `S/wake/state` (payload `u64`) and create a
//!    subscriber. Its state is "unknown", to be treated as sleeping.
//! 4. Only to be woken with replies: open the event service `S/wake/client`, create a
//!    listener, and keep its id (`listener.id().value()`, 128 bits).
//!
//! For every request:
//!
//! 1. Fill the header: to be woken with the reply, `flags` = [`WAKE_ME`] (1) and the
//!    listener's id, high 64 bits in `listener_hi`, low in `listener_lo`; otherwise zeros.
//!    `cpu` may hold the processor the client sends from plus one (`sched_getcpu() + 1`
//!    in C), which a server about to sleep takes as a hint ([`crate::affinity`]); 0 gives
//!    none.
//! 2. Send the request.
//! 3. Take every sample the subscriber has (keep the last value), and if the state is
//!    [`SERVER_SLEEPING`] (1) or still unknown, notify `S/wake/server` (any event id). The
//!    look must come after the send: in C, put `atomic_thread_fence(memory_order_seq_cst)`
//!    between them. Python has no fence; a Python client should instead notify after every
//!    request. That is correct too, and cheap while the server is busy (iceoryx2 sends no
//!    datagram while an earlier notification is still pending); once the server sleeps it
//!    costs the datagram that wakes it.
//! 4. Wait for the reply by polling `receive()` on the pending response. A client that set
//!    [`WAKE_ME`] may block on its listener instead (`timed_wait`, in slices no longer
//!    than it is willing to miss a dead server by), and must look at `receive()` after
//!    every return, whatever woke it: a notification can be left over from an earlier
//!    reply. A client that did not set [`WAKE_ME`] gets no notification and must not block
//!    on its listener.

use std::cell::{Cell, RefCell};
use std::sync::atomic::{fence, AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::event::PortFactory as EventFactory;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use thiserror::Error;

use crate::affinity::{current_cpu_hint, FollowClient};
use crate::doorbell::{Doorbell, Rung};
use crate::transport::{Backoff, BackoffPolicy, ServerPort, MAX_CLIENTS, MAX_NODES, MAX_SERVERS};

/// State value: the server polls and will see a request without being notified.
pub const SERVER_AWAKE: u64 = 0;
/// State value: the server blocks (or is about to): notify `S/wake/server` after sending.
pub const SERVER_SLEEPING: u64 = 1;
/// [`WakeHeader::flags`] bit: notify my listener after sending the reply to this request.
pub const WAKE_ME: u32 = 1;

/// The longest a server (or a client waiting for a reply) blocks before it looks around:
/// bounds how late a shutdown, reload or dead-node cleanup is noticed while idle, and a
/// waiting client's check that its server is still there. Ten wake-ups a second cost an
/// idle server a few microseconds each.
pub const IDLE_WAIT: Duration = Duration::from_millis(100);

/// How long a client that asked to be woken polls for its reply before it blocks. Longer
/// than a server's wake-up plus a query (tens of microseconds), so that blocking is left
/// for replies that are late anyway and does not add a second wake-up to every reply.
pub const CLIENT_BLOCK_AFTER: Duration = Duration::from_millis(1);

/// The longest the relay thread blocks before it looks at its stop flag (which comes
/// with a notification, so this only bounds a stop whose notification failed).
const RELAY_WAIT: Duration = Duration::from_secs(1);

/// How long a server woken by a notification polls before it may block again: a client
/// wakes a sleeping server just before it sends (so that the wake-up overlaps the
/// sending), and its request then arrives within microseconds. Short, because a stale
/// notification (one sent while the server was already waking) also buys this much polling.
pub const NOTIFIED_GRACE: Duration = Duration::from_micros(200);

/// States a subscriber of `S/wake/state` holds before it is read (the server publishes two
/// per sleep; only the latest matters, the oldest is replaced).
const STATE_BUFFER: usize = 2;

/// The request user header: whether, and whom, to notify once the reply is sent.
///
/// Every bit pattern is valid: an unknown flag is ignored, and an id that matches no
/// listener notifies nobody.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("planner-ipc/WakeHeader/v1")]
pub struct WakeHeader {
    /// [`WAKE_ME`] or zero.
    pub flags: u32,
    /// The processor the client sent from, plus one ([`current_cpu_hint`]); 0 if unknown.
    /// A hint only: a server about to sleep waits on that processor
    /// ([`crate::affinity`]). Every value is valid.
    pub cpu: u32,
    /// The high 64 bits of the id (`UniqueListenerId::value()`) of the client's listener on
    /// `S/wake/client`.
    pub listener_hi: u64,
    /// The low 64 bits of that id.
    pub listener_lo: u64,
}

// The size and field offsets the module docs give clients in other languages.
const _: () = assert!(
    std::mem::size_of::<WakeHeader>() == 24
        && std::mem::offset_of!(WakeHeader, flags) == 0
        && std::mem::offset_of!(WakeHeader, cpu) == 4
        && std::mem::offset_of!(WakeHeader, listener_hi) == 8
        && std::mem::offset_of!(WakeHeader, listener_lo) == 16
);

impl WakeHeader {
    /// The listener to notify, if the request asks for it.
    pub fn wake_listener(&self) -> Option<u128> {
        (self.flags & WAKE_ME != 0)
            .then(|| (u128::from(self.listener_hi) << 64) | u128::from(self.listener_lo))
    }
}

/// The names of the wake-up services of a planner service.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WakeNames {
    /// The event service clients notify to wake the server.
    pub server: String,
    /// The event service the server notifies to wake a client.
    pub client: String,
    /// The publish-subscribe service of the server's state.
    pub state: String,
}

impl WakeNames {
    /// The names for planner service `service`.
    pub fn of(service: &str) -> WakeNames {
        WakeNames {
            server: format!("{service}/wake/server"),
            client: format!("{service}/wake/client"),
            state: format!("{service}/wake/state"),
        }
    }
}

/// Why the wake-up services could not be set up.
#[derive(Debug, Error)]
#[error("wake-up service `{service}`: {reason}")]
pub struct WakeError {
    /// The service.
    pub service: String,
    /// iceoryx2's reason.
    pub reason: String,
}

fn name(service: &str) -> Result<ServiceName, WakeError> {
    ServiceName::new(service).map_err(|e| WakeError {
        service: service.to_string(),
        reason: format!("invalid service name: {e:?}"),
    })
}

fn err(service: &str) -> impl Fn(String) -> WakeError + '_ {
    move |reason| WakeError {
        service: service.to_string(),
        reason,
    }
}

/// Opens an event service, creating it with these limits if need be (servers only).
fn event_service(
    node: &Node<ipc::Service>,
    service: &str,
    listeners: usize,
    notifiers: usize,
) -> Result<EventFactory<ipc::Service>, WakeError> {
    node.service_builder(&name(service)?)
        .event()
        .max_listeners(listeners)
        .max_notifiers(notifiers)
        .max_nodes(MAX_NODES)
        // Port comings and goings are not requests: they must not wake anybody.
        .disable_notifier_created_event()
        .disable_notifier_dropped_event()
        .disable_notifier_dead_event()
        .open_or_create()
        .map_err(|e| err(service)(format!("cannot open or create: {e:?}")))
}

/// Opens an existing event service (clients: the server's limits hold).
fn open_event_service(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<EventFactory<ipc::Service>, WakeError> {
    node.service_builder(&name(service)?)
        .event()
        .open()
        .map_err(|e| err(service)(format!("cannot open: {e:?}")))
}

/// Opens the state service, creating it with its limits if need be (servers only).
fn state_service(
    node: &Node<ipc::Service>,
    service: &str,
) -> Result<PubSubFactory<ipc::Service, u64, ()>, WakeError> {
    node.service_builder(&name(service)?)
        .publish_subscribe::<u64>()
        .max_publishers(MAX_SERVERS)
        .max_subscribers(MAX_CLIENTS)
        .max_nodes(MAX_NODES)
        // A new subscriber gets the current state.
        .history_size(1)
        .subscriber_max_buffer_size(STATE_BUFFER)
        // A client that does not read (it sends nothing) must not hold the server up.
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| err(service)(format!("cannot open or create: {e:?}")))
}

/// The server's side: the doorbell it blocks on, the relay from the event, the state it
/// publishes, and the notifier for clients.
pub struct ServerWake {
    doorbell: Arc<Doorbell>,
    // Stops (and joins) the relay, whose node outlives it, before the services go.
    _relay: Relay,
    // Ports before their services.
    state: Publisher<ipc::Service, u64, ()>,
    clients: Notifier<ipc::Service>,
    _state_service: PubSubFactory<ipc::Service, u64, ()>,
    _server_event: EventFactory<ipc::Service>,
    _client_event: EventFactory<ipc::Service>,
    /// The state last published.
    published: Cell<u64>,
    /// The listeners of clients whose replies were sent since the last hand-over and
    /// which asked to be woken ([`ServerWake::replied`]).
    to_wake: RefCell<Vec<u128>>,
    /// When a failure was last logged (at most once a second).
    last_failure: Cell<Option<Instant>>,
    /// The processor of the client answered last, where the thread waits when it blocks.
    follow: FollowClient,
}

impl Drop for ServerWake {
    fn drop(&mut self) {
        // A server that stops with no client left takes its doorbell with it (the next
        // server makes a new one, which new clients open). With clients left it stays:
        // they keep it mapped, and a restarted server must reuse it to be rung by them.
        // (The relay's own notifier is one of the notifiers counted.)
        if self._server_event.dynamic_config().number_of_notifiers() <= 1 {
            let _ = std::fs::remove_file(self.doorbell.path());
        }
    }
}

impl std::fmt::Debug for ServerWake {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServerWake")
            .field("published", &self.published.get())
            .finish_non_exhaustive()
    }
}

/// What ended a [`ServerWake::sleep`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Slept {
    /// The last look found requests (or other work): the server did not block.
    WorkWaiting,
    /// A notification arrived (a request, or a stale notification: look and see).
    Notified,
    /// Nothing arrived within the timeout.
    TimedOut,
    /// The wait was interrupted (a signal) or failed; the server looks around.
    Interrupted,
}

impl ServerWake {
    /// Opens (creating where need be) the wake-up services of planner service `service`,
    /// creates the server's ports and publishes [`SERVER_AWAKE`].
    ///
    /// Call it before creating the server port, so that a client that sees the server
    /// port finds these services too.
    pub fn create(node: &Node<ipc::Service>, service: &str) -> Result<ServerWake, WakeError> {
        let names = WakeNames::of(service);
        // Every client's notifier, and each server's own (which stops its relay).
        let server_event =
            event_service(node, &names.server, MAX_SERVERS, MAX_CLIENTS + MAX_SERVERS)?;
        let client_event = event_service(node, &names.client, MAX_CLIENTS, MAX_SERVERS)?;
        let state_service = state_service(node, &names.state)?;
        let state = state_service
            .publisher_builder()
            .create()
            .map_err(|x| err(&names.state)(format!("cannot create the publisher: {x:?}")))?;
        let doorbell = Doorbell::create(service)
            .map(Arc::new)
            .map_err(|x| err(&names.server)(x.to_string()))?;
        let relay = Relay::spawn(&server_event, &names.server, doorbell.clone())?;
        let clients = client_event
            .notifier_builder()
            .create()
            .map_err(|x| err(&names.client)(format!("cannot create the notifier: {x:?}")))?;
        let wake = ServerWake {
            doorbell,
            _relay: relay,
            state,
            clients,
            _state_service: state_service,
            _server_event: server_event,
            _client_event: client_event,
            published: Cell::new(SERVER_SLEEPING),
            to_wake: RefCell::new(Vec::with_capacity(MAX_CLIENTS)),
            last_failure: Cell::new(None),
            follow: FollowClient::new(),
        };
        // Clients left by a server killed while asleep believe it still sleeps: right
        // (they notify) until they hear otherwise.
        wake.publish(SERVER_AWAKE);
        Ok(wake)
    }

    fn warn_at_most_every_second(&self, what: &str, error: &dyn std::fmt::Debug) {
        if self
            .last_failure
            .get()
            .is_none_or(|t| t.elapsed() > Duration::from_secs(1))
        {
            tracing::warn!(error = ?error, "{what}");
            self.last_failure.set(Some(Instant::now()));
        }
    }

    fn publish(&self, state: u64) {
        match self.state.send_copy(state) {
            Ok(_) => self.published.set(state),
            // Clients then keep their last word; a stale SLEEPING only costs them needless
            // notifications, and the sleep path retries (see `sleep`).
            Err(e) => self.warn_at_most_every_second("publishing the server state failed", &e),
        }
    }

    /// Blocks until a client notifies or `timeout` passes, unless the last look at `port`
    /// finds a request or `work_waiting` says there is something else to do. See the
    /// module documentation for why no request can arrive unnoticed meanwhile.
    pub fn sleep(
        &self,
        port: &ServerPort,
        timeout: Duration,
        work_waiting: impl FnOnce() -> bool,
    ) -> Slept {
        // Counted among the sleepers first: clients of the doorbell ring from now on.
        let seq = self.doorbell.going_to_sleep();
        if self.published.get() != SERVER_SLEEPING {
            self.publish(SERVER_SLEEPING);
        } else {
            // Already said; hand the history to clients that subscribed since.
            let _ = self.state.update_connections();
        }
        if self.published.get() != SERVER_SLEEPING {
            // Could not say it: blocking now could leave a request of a client in another
            // language waiting for the timeout.
            self.doorbell.woke();
            std::thread::sleep(timeout.min(Duration::from_millis(1)));
            return Slept::Interrupted;
        }
        // Orders the count and the publishing above before the loads below; pairs with
        // the fence a client issues between sending and reading the count (or the state).
        fence(Ordering::SeqCst);
        // An error from the port means a connection failed: let the loop receive and log.
        let requests = port.has_requests().unwrap_or(true);
        if requests || work_waiting() {
            self.doorbell.woke();
            return Slept::WorkWaiting;
        }
        // Off the loaded path: the server has been idle for a millisecond.
        self.follow.before_blocking();
        self.doorbell.set_sleeps_on(self.follow.confined_hint());
        let slept = match self.doorbell.wait(seq, timeout) {
            Rung::Rang => Slept::Notified,
            Rung::TimedOut => Slept::TimedOut,
            Rung::Interrupted => Slept::Interrupted,
        };
        self.doorbell.woke();
        // Orders the client's request (stored before its ring, which ended this wait)
        // before the loop's next look at the queue.
        fence(Ordering::SeqCst);
        slept
    }

    /// Call when out of work: says [`SERVER_AWAKE`] if the last word was SLEEPING (so
    /// that clients stop notifying), else hands the history to new subscribers; gives a
    /// thread that waited on its client's processor its own set back once it has answered
    /// ([`FollowClient::after_work`]). Cheap when there is nothing to do (two loads).
    pub fn awake(&self) {
        self.follow.after_work();
        if self.published.get() == SERVER_SLEEPING {
            self.publish(SERVER_AWAKE);
        } else {
            let _ = self.state.update_connections();
        }
    }

    /// Call after sending the reply to a request with this header: the client's listener
    /// is notified at the next [`ServerWake::hand_over`] if the request asked for it, and
    /// the client's processor is where the server waits when it next blocks.
    pub fn replied(&self, header: &WakeHeader) {
        self.follow.answered(header.cpu);
        if let Some(id) = header.wake_listener() {
            self.to_wake.borrow_mut().push(id);
        }
    }

    /// Call once a batch of requests is answered: if a reply went to a client that asked
    /// to be woken, yields the processor once (the client most likely shares it: it reads
    /// its reply now), says [`SERVER_AWAKE`] (such a client found this server asleep), then
    /// notifies those clients' listeners. Costs one load when no client asked (a busy
    /// server's case).
    pub fn hand_over(&self) {
        if self.to_wake.borrow().is_empty() {
            return;
        }
        // The yield comes first so that the reply is read before the publishing, which
        // after a long sleep costs as much as the reply itself. A client that sends again
        // during the yield still finds SLEEPING and asks to be woken once more; the
        // AWAKE published next ends that after one round.
        std::thread::yield_now();
        self.awake();
        let mut to_wake = self.to_wake.borrow_mut();
        self.clients.for_each_listener(|monofier, details| {
            if to_wake.contains(&details.listener_id.value()) {
                // A client that is gone has nothing to wake; iceoryx2 drops the connection.
                let _ = monofier.notify();
            }
            CallbackProgression::Continue
        });
        to_wake.clear();
    }

    /// Wakes every client that may block (the server drops the requests it still holds).
    pub fn wake_all_clients(&self) {
        let _ = self.clients.notify();
    }
}

/// The idle side of a serving loop (the planner's and the echo's): poll (spin, then yield)
/// for [`BackoffPolicy::SERVER`]`.yield_until` after the last request, then block on the
/// listener until a client notifies ([`ServerWake::sleep`]).
#[derive(Debug)]
pub struct ServerIdle {
    backoff: Backoff,
    /// Poll at least until then (after a notification).
    poll_until: Option<Instant>,
}

impl Default for ServerIdle {
    fn default() -> Self {
        ServerIdle::new()
    }
}

impl ServerIdle {
    /// Idle tracking that starts out busy.
    pub fn new() -> ServerIdle {
        ServerIdle {
            backoff: Backoff::new(BackoffPolicy::SERVER),
            poll_until: None,
        }
    }

    /// A request arrived: the next idle period starts with polling again.
    pub fn busy(&mut self) {
        self.backoff.reset();
        self.poll_until = None;
    }

    /// How long the loop has been idle (blocked time included).
    pub fn idle_for(&self) -> Duration {
        self.backoff.idle_for()
    }

    /// Nothing to do: polls once, or, idle long enough and `may_block`, blocks on `wake`
    /// for at most `timeout` (see [`ServerWake::sleep`] for `work_waiting`). Returns how
    /// a block ended, `None` if it polled.
    pub fn idle(
        &mut self,
        wake: &ServerWake,
        port: &ServerPort,
        timeout: Duration,
        may_block: bool,
        work_waiting: impl FnOnce() -> bool,
    ) -> Option<Slept> {
        let polling = self.backoff.idle_for() < BackoffPolicy::SERVER.yield_until
            || self.poll_until.is_some_and(|t| Instant::now() < t);
        if polling || !may_block {
            wake.awake();
            // Past the yield stage (only while `!may_block`) this sleeps a little.
            self.backoff.idle();
            return None;
        }
        let slept = wake.sleep(port, timeout, work_waiting);
        if slept == Slept::Notified {
            self.poll_until = Some(Instant::now() + NOTIFIED_GRACE);
        }
        Some(slept)
    }
}

/// Wakes the server of planner service `service` once, so that an idle one looks at a
/// flag just set in its process (a stop, say) without waiting for its idle wait to end:
/// rings its doorbell, or, if that cannot be opened, notifies its event from a node of
/// its own.
///
/// The doorbell comes first because it leaves nothing behind for the server to count: a
/// server that stops keeps its doorbell while the event has notifiers other than its
/// relay's, and a notifier that outlived its notification by a few microseconds made a
/// stopping server that it had just woken keep the file.
pub fn wake_server(service: &str) -> Result<(), WakeError> {
    if let Ok(bell) = Doorbell::open(service) {
        bell.ring();
        return Ok(());
    }
    let names = WakeNames::of(service);
    let e = err(&names.server);
    let node = crate::transport::create_node("planner-wake").map_err(&e)?;
    let event = open_event_service(&node, &names.server)?;
    let notifier = event
        .notifier_builder()
        .create()
        .map_err(|x| e(format!("cannot create the notifier: {x:?}")))?;
    notifier
        .notify()
        .map_err(|x| e(format!("cannot notify: {x:?}")))?;
    Ok(())
}

/// The thread that rings a server's doorbell for every notification of `S/wake/server`:
/// clients in other languages (and [`wake_server`] without a doorbell) wake the server
/// through the event.
struct Relay {
    stop: Arc<AtomicBool>,
    // Notifies the relay's listener, so that a stop is seen at once.
    notifier: Notifier<ipc::Service>,
    thread: Option<JoinHandle<()>>,
}

impl Relay {
    /// Starts the relay (its own node and listener on `event`, named `name`) and returns
    /// once it listens.
    fn spawn(
        event: &EventFactory<ipc::Service>,
        name: &str,
        doorbell: Arc<Doorbell>,
    ) -> Result<Relay, WakeError> {
        let e = err(name);
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|x| e(format!("cannot create the relay's notifier: {x:?}")))?;
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let thread = {
            let stop = stop.clone();
            let name = name.to_string();
            std::thread::Builder::new()
                .name("wake-relay".into())
                .spawn(move || relay(&name, &doorbell, &stop, ready_tx))
                .map_err(|x| e(format!("cannot start the relay thread: {x}")))?
        };
        let started = ready_rx
            .recv()
            .unwrap_or_else(|_| Err("the relay thread died while starting".into()));
        let relay = Relay {
            stop,
            notifier,
            thread: Some(thread),
        };
        started.map_err(&e)?;
        Ok(relay)
    }
}

impl Drop for Relay {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        // If this fails, the relay still sees the flag within RELAY_WAIT.
        let _ = self.notifier.notify();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

fn relay(
    name: &str,
    doorbell: &Doorbell,
    stop: &AtomicBool,
    ready: mpsc::Sender<Result<(), String>>,
) {
    let setup = || -> Result<_, String> {
        let node = crate::transport::create_node("planner-wake-relay")?;
        let event = open_event_service(&node, name).map_err(|x| x.reason)?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|x| format!("cannot create the relay's listener: {x:?}"))?;
        Ok((listener, event, node))
    };
    // Listener before its service before the node.
    let (listener, _event, _node) = match setup() {
        Ok(v) => v,
        Err(reason) => {
            let _ = ready.send(Err(reason));
            return;
        }
    };
    let _ = ready.send(Ok(()));
    let mut last_failure: Option<Instant> = None;
    while !stop.load(Ordering::SeqCst) {
        match listener.timed_wait(|_| {}, RELAY_WAIT) {
            Ok(0) | Err(ListenerWaitError::InterruptSignal) => {}
            // The notifier stored its request (or flag) before notifying: the ring comes
            // after it, as the doorbell's waiter needs.
            Ok(_) => doorbell.ring(),
            Err(e) => {
                if last_failure.is_none_or(|t| t.elapsed() > Duration::from_secs(1)) {
                    tracing::warn!(error = ?e, "the wake-up relay could not wait");
                    last_failure = Some(Instant::now());
                }
                // The server still wakes every idle wait; not a busy loop meanwhile.
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
}

/// A client's side: the server's state, a notifier to wake the server, and a listener the
/// server notifies when asked to.
pub struct ClientWake {
    /// The server's doorbell; `None` if it has none this client can open (the event and
    /// the state then do its work).
    doorbell: Option<Doorbell>,
    // Ports before their services.
    state: Subscriber<ipc::Service, u64, ()>,
    server: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    _state_service: PubSubFactory<ipc::Service, u64, ()>,
    _server_event: EventFactory<ipc::Service>,
    _client_event: EventFactory<ipc::Service>,
    listener_id: u128,
    /// The server's latest state; `None` until one arrives.
    last: Option<u64>,
}

impl std::fmt::Debug for ClientWake {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClientWake")
            .field("listener_id", &self.listener_id)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl ClientWake {
    /// Opens the wake-up services of planner service `service` (a server created them).
    pub fn open(node: &Node<ipc::Service>, service: &str) -> Result<ClientWake, WakeError> {
        let names = WakeNames::of(service);
        let server_event = open_event_service(node, &names.server)?;
        let client_event = open_event_service(node, &names.client)?;
        let e = err(&names.state);
        let state_service = node
            .service_builder(&name(&names.state)?)
            .publish_subscribe::<u64>()
            .open()
            .map_err(|x| e(format!("cannot open: {x:?}")))?;
        let state = state_service
            .subscriber_builder()
            .buffer_size(STATE_BUFFER)
            .create()
            .map_err(|x| e(format!("cannot create the subscriber: {x:?}")))?;
        let server = server_event
            .notifier_builder()
            .create()
            .map_err(|x| err(&names.server)(format!("cannot create the notifier: {x:?}")))?;
        let listener = client_event
            .listener_builder()
            .create()
            .map_err(|x| err(&names.client)(format!("cannot create the listener: {x:?}")))?;
        let listener_id = listener.id().value();
        let doorbell = Doorbell::open(service)
            .inspect_err(|e| tracing::debug!(error = %e, "no doorbell: waking the server by event"))
            .ok();
        Ok(ClientWake {
            doorbell,
            state,
            server,
            listener,
            _state_service: state_service,
            _server_event: server_event,
            _client_event: client_event,
            listener_id,
            last: None,
        })
    }

    /// The server's latest state, `None` until one has arrived (or after a failure to
    /// receive). Costs a look at an empty queue unless the state changed.
    pub fn server_state(&mut self) -> Option<u64> {
        loop {
            match self.state.receive() {
                Ok(Some(sample)) => self.last = Some(*sample.payload()),
                Ok(None) => return self.last,
                Err(_) => {
                    self.last = None;
                    return None;
                }
            }
        }
    }

    /// Whether the server's latest state says it sleeps, or is unknown: either way the
    /// server must be notified.
    pub fn server_sleeping(&mut self) -> bool {
        self.server_state() != Some(SERVER_AWAKE)
    }

    /// The header of a request: asks for a notification with the reply if `wake_me`, and
    /// names the processor it is sent from.
    pub fn header(&self, wake_me: bool) -> WakeHeader {
        let cpu = current_cpu_hint();
        if !wake_me {
            return WakeHeader {
                cpu,
                ..WakeHeader::default()
            };
        }
        WakeHeader {
            flags: WAKE_ME,
            cpu,
            listener_hi: (self.listener_id >> 64) as u64,
            listener_lo: self.listener_id as u64,
        }
    }

    /// Call just before sending a request: if the server sleeps, notifies it already, so
    /// that its wake-up (tens of microseconds) overlaps the sending, unless it sleeps on
    /// this client's processor; returns whether it sleeps. An optimisation only:
    /// [`ClientWake::sent`] is what no wake-up can get past.
    pub fn sending(&mut self) -> bool {
        // A server asleep on this client's processor cannot run before the client yields,
        // so ringing now overlaps nothing, and the look after sending would ring again
        // (the server has not run to leave the sleepers): that look alone rings.
        if self.server_beside() && self.doorbell.as_ref().is_some_and(|b| b.sleepers() > 0) {
            return true;
        }
        self.wake_if_sleeping()
    }

    /// Rings the doorbell (or notifies the event) if the server sleeps or may.
    fn wake_if_sleeping(&mut self) -> bool {
        if let Some(bell) = &self.doorbell {
            if bell.sleepers() == 0 {
                return false;
            }
            bell.ring();
            return true;
        }
        if !self.server_sleeping() {
            return false;
        }
        // No listener (the server is gone) or a failure both surface as the reply timing
        // out, with the reason the caller reports.
        let _ = self.server.notify();
        true
    }

    /// Whether the server sleeps (or slept last) on this client's processor, as its
    /// doorbell says; `false` without a doorbell.
    pub fn server_beside(&self) -> bool {
        self.doorbell.as_ref().is_some_and(|bell| {
            let on = bell.sleeps_on();
            on != 0 && on == current_cpu_hint()
        })
    }

    /// Whether this client wakes the server by its doorbell (else by the event).
    pub fn has_doorbell(&self) -> bool {
        self.doorbell.is_some()
    }

    /// From now on wakes the server by the event and reads the published state, as a
    /// client in another language does (tests of the relay).
    #[cfg(test)]
    pub(crate) fn forget_doorbell(&mut self) {
        self.doorbell = None;
    }

    /// Whether a server blocks (or is about to) for requests: the doorbell's count, or
    /// without a doorbell the latest state. (The published state lags: a server says
    /// AWAKE only once it has handed its replies over.)
    pub fn server_asleep(&mut self) -> bool {
        match &self.doorbell {
            Some(bell) => bell.sleepers() > 0,
            None => self.server_state() == Some(SERVER_SLEEPING),
        }
    }

    /// Call right after sending a request: notifies the server if it sleeps. Returns
    /// whether it did.
    pub fn sent(&mut self) -> bool {
        // Orders the request's store before the count's (or state's) load; pairs with the
        // server's fence between counting itself a sleeper and its last look at the queue.
        fence(Ordering::SeqCst);
        self.wake_if_sleeping()
    }

    /// Blocks until the server notifies this client or `timeout` passes. The caller looks
    /// for its reply afterwards, whatever woke it.
    pub fn block(&self, timeout: Duration) {
        match self.listener.timed_wait(|_| {}, timeout) {
            Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
            // Not a busy loop if the listener keeps failing; the reply's timeout still
            // ends the wait.
            Err(_) => std::thread::sleep(timeout.min(Duration::from_millis(1))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::client::WaitPolicy;
    use crate::echo::EchoServer;
    use crate::test_support::{connect, remove_doorbell, unique_service, Observer};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};
    use schemas::ipc::{Goal, Request, Start, WireRequest};

    /// Longer than any test: a request whose wake-up was lost would wait this long, and
    /// time out instead.
    const FOREVER: Duration = Duration::from_secs(3600);

    fn echo_request(steps: u32) -> WireRequest {
        let mut wire = WireRequest::encode(
            &Request::Plan {
                start: Start::Config(0),
                goal: Goal::Config(1),
                max_steps: u32::MAX,
                offset: 0,
                robust: false,
            },
            0,
        );
        wire.echo_len = steps;
        wire
    }

    #[test]
    fn the_header_carries_the_listener_id_only_when_asking() {
        let id = 0x0123_4567_89ab_cdef_fedc_ba98_7654_3210u128;
        let header = WakeHeader {
            flags: WAKE_ME,
            cpu: 7,
            listener_hi: (id >> 64) as u64,
            listener_lo: id as u64,
        };
        assert_eq!(header.wake_listener(), Some(id));
        assert_eq!(WakeHeader { flags: 0, ..header }.wake_listener(), None);
        assert_eq!(WakeHeader::default().wake_listener(), None);
        assert_eq!(std::mem::size_of::<WakeHeader>(), 24);
    }

    #[test]
    fn wake_service_names_derive_from_the_service() {
        let names = WakeNames::of("planner/plan");
        assert_eq!(names.server, "planner/plan/wake/server");
        assert_eq!(names.client, "planner/plan/wake/client");
        assert_eq!(names.state, "planner/plan/wake/state");
    }

    #[test]
    fn an_idle_server_is_woken_by_a_request() {
        let service = unique_service("woken");
        let echo = EchoServer::spawn_with(&service, FOREVER).expect("echo");
        let mut client = connect(&service);
        let mut observer = Observer::new(&service);
        assert_eq!(
            client.send_raw(echo_request(2)).expect("reply").steps.len(),
            2
        );
        let before = client.server_wakeups();
        observer.wait_until_asleep();
        // The server blocks for an hour unless the client wakes it.
        let reply = client.send_raw(echo_request(3)).expect("the server woke");
        assert_eq!(reply.steps.len(), 3);
        assert_eq!(client.server_wakeups(), before + 1);
        // Stopping wakes it too.
        assert_eq!(echo.stop(), 2);
        remove_doorbell(&service);
    }

    #[test]
    fn as_many_clients_as_the_service_admits_can_wake_the_server() {
        let service = unique_service("full");
        let echo = EchoServer::spawn_with(&service, FOREVER).expect("echo");
        // The observer is a client of the wake-up services too: the last one admitted.
        let mut clients: Vec<_> = (1..MAX_CLIENTS).map(|_| connect(&service)).collect();
        let mut observer = Observer::new(&service);
        observer.wait_until_asleep();
        // The last client wakes it, by its doorbell and by the event alike.
        let last = clients.last_mut().expect("clients");
        assert_eq!(
            last.send_raw(echo_request(2)).expect("woken").steps.len(),
            2
        );
        last.wake_by_event();
        observer.wait_until_asleep();
        assert_eq!(
            last.send_raw(echo_request(3)).expect("relayed").steps.len(),
            3
        );
        assert_eq!(echo.stop(), 2);
        drop(clients);
        drop(observer);
        // The server stopped under its clients, so it kept the doorbell for the next one.
        remove_doorbell(&service);
    }

    #[test]
    fn a_server_that_stops_without_clients_removes_its_doorbell() {
        let service = unique_service("tidy");
        let echo = EchoServer::spawn(&service).expect("echo");
        let bell = crate::doorbell::path_of(&service);
        assert!(bell.exists(), "{} made", bell.display());
        {
            let mut client = connect(&service);
            client.send_raw(echo_request(1)).expect("reply");
        }
        assert_eq!(echo.stop(), 1);
        assert!(!bell.exists(), "{} left behind", bell.display());
        // Every time, also stopped asleep: the stop's own wake-up is not counted as a client.
        for round in 0..20 {
            let echo = EchoServer::spawn(&service).expect("echo");
            {
                let mut client = connect(&service);
                let mut observer = Observer::new(&service);
                client.send_raw(echo_request(1)).expect("reply");
                if round % 2 == 0 {
                    observer.wait_until_asleep();
                }
            }
            assert_eq!(echo.stop(), 1);
            assert!(
                !bell.exists(),
                "{} left behind in round {round}",
                bell.display()
            );
        }
        // With a client left, the doorbell stays for the next server.
        let echo = EchoServer::spawn(&service).expect("echo again");
        let client = connect(&service);
        assert_eq!(echo.stop(), 0);
        assert!(bell.exists(), "{} removed under a client", bell.display());
        drop(client);
        let _ = std::fs::remove_file(&bell);
    }

    #[test]
    fn an_idle_server_is_woken_by_the_event_through_its_relay() {
        let service = unique_service("relayed");
        let echo = EchoServer::spawn_with(&service, FOREVER).expect("echo");
        let mut client = connect(&service);
        assert!(client.wakes_by_doorbell(), "the server made a doorbell");
        client.wake_by_event();
        let mut observer = Observer::new(&service);
        for steps in 1..=3 {
            observer.wait_until_asleep();
            let reply = client
                .send_raw(echo_request(steps))
                .expect("the server woke");
            assert_eq!(reply.steps.len(), steps as usize);
        }
        assert_eq!(client.server_wakeups(), 3);
        assert_eq!(echo.stop(), 3);
        remove_doorbell(&service);
    }

    #[test]
    fn a_client_that_blocks_for_its_reply_is_woken() {
        let service = unique_service("client-woken");
        let echo = EchoServer::spawn_with(&service, FOREVER).expect("echo");
        let mut client = connect(&service);
        // Block at once, and for as long as the timeout: only the server's notification
        // can end the wait before it.
        client.set_wait_policy(WaitPolicy {
            always_ask: true,
            block_after: Duration::ZERO,
            block_slice: FOREVER,
        });
        for steps in 1..50 {
            let reply = client
                .send_raw(echo_request(steps))
                .expect("woken with the reply");
            assert_eq!(reply.steps.len(), steps as usize);
        }
        assert_eq!(echo.stop(), 49);
        remove_doorbell(&service);
    }

    /// Sends `requests` echo requests from a client of its own, each after a gap drawn
    /// around the server's stage boundaries (spin and yield, the moment it blocks, asleep);
    /// returns how many found the server asleep. The client blocks for its reply as long
    /// as its timeout allows: when `always_ask`, for every reply, right away; otherwise
    /// when the server was asleep, after polling a random while.
    fn sporadic_client(
        service: &str,
        seed: u64,
        requests: u64,
        always_ask: bool,
        by_event: bool,
    ) -> u64 {
        let block = crate::transport::BackoffPolicy::SERVER
            .yield_until
            .as_micros() as u64;
        let mut client = connect(service);
        if by_event {
            client.wake_by_event();
        }
        let mut rng = StdRng::seed_from_u64(seed);
        for i in 0..requests {
            let gap = match rng.gen_range(0..10) {
                0..=2 => rng.gen_range(0..30),
                3..=6 => rng.gen_range(block * 7 / 10..block * 13 / 10),
                _ => rng.gen_range(block..3 * block),
            };
            client.set_wait_policy(WaitPolicy {
                always_ask,
                block_after: if always_ask {
                    Duration::ZERO
                } else {
                    Duration::from_micros(rng.gen_range(0..100))
                },
                block_slice: FOREVER,
            });
            std::thread::sleep(Duration::from_micros(gap));
            let steps = 1 + (i % 7) as u32;
            match client.send_raw(echo_request(steps)) {
                Ok(reply) => assert_eq!(reply.steps.len(), steps as usize),
                Err(e) => panic!("client {seed}, request {i}: {e}"),
            }
        }
        client.server_wakeups()
    }

    /// Many sporadic requests, from one client and then from several at once; the server's
    /// idle wait is an hour and the clients block for as long as their timeout, so a single
    /// lost wake-up (of the server or of a client) fails the test with a timeout.
    #[test]
    fn no_wake_up_is_lost_around_the_sleep_boundaries() {
        let service = unique_service("stress");
        let echo = EchoServer::spawn_with(&service, FOREVER).expect("echo");
        // Alone, a client's gap is the server's idle time: many requests arrive just as
        // the server goes to sleep.
        let alone = 1500;
        let wakeups = sporadic_client(&service, 1, alone, false, false);
        assert!(
            wakeups > alone / 4,
            "{wakeups} wake-ups for {alone} requests"
        );
        // Alone again, waking the server by the event through its relay, as clients in
        // other languages do.
        let wakeups = sporadic_client(&service, 2, alone, false, true);
        assert!(
            wakeups > alone / 4,
            "{wakeups} wake-ups by event for {alone} requests"
        );
        // Together, one of them asking for every reply, one waking by the event.
        let threads: Vec<_> = (0..3u64)
            .map(|t| {
                let service = service.clone();
                std::thread::spawn(move || sporadic_client(&service, 10 + t, 800, t == 0, t == 2))
            })
            .collect();
        for t in threads {
            t.join().expect("client thread");
        }
        assert_eq!(echo.stop(), 2 * alone + 3 * 800);
    }
}
