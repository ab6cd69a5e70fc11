//! The iceoryx2 transport between the bridge and a controller.
//!
//! A controller named `NAME` has three publish-subscribe services:
//!
//! | service         | payload   | publisher  | subscriber | buffer | history |
//! |-----------------|-----------|------------|------------|--------|---------|
//! | `NAME/command`  | `Command` | bridge     | controller | 16     | 0       |
//! | `NAME/ack`      | `Ack`     | controller | bridge     | 16     | 0       |
//! | `NAME/state`    | `State`   | controller | bridge     | 4      | 0       |
//!
//! No history: a controller that (re)starts must never see commands sent to its
//! predecessor, and a bridge must never take an old acknowledgement for a new one. So a
//! command only counts as delivered when iceoryx2 reports that a subscriber received it
//! (`send` returns the number of receivers), and the bridge waits for a state report
//! before sending anything. At most one command is in flight, so the buffers never
//! overflow in normal operation; should one (a stuck peer), overflow is "safe" (oldest
//! replaced) so neither side can block the other.
//!
//! Both sides create the services with the same settings (`open_or_create`), so either may
//! start first, and both clean up after dead nodes first, so that a controller killed with
//! SIGKILL can be restarted under the same name. Each side refuses to start if a live peer
//! of its own kind already uses the name (two controllers would both execute every
//! command; two bridges would interleave their sessions).

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;
use iceoryx2::service::port_factory::PortFactory as _;
use planner_server::transport::{create_node, Backoff, BackoffPolicy};
use schemas::controller::{Ack, Command, State};

use crate::controller::{Controller, ControllerError};

/// The controller name used unless told otherwise.
pub const DEFAULT_CONTROLLER: &str = "gripper/sim";

/// Most nodes on one of the services (bridge, controller, leftovers of dead ones).
const MAX_NODES: usize = 16;
/// Publishers or subscribers per service: one live one, plus room for a dead one not yet
/// cleaned up.
const MAX_PORTS: usize = 2;

type Factory<T> = PortFactory<ipc::Service, T, ()>;

/// How the bridge and the controller wait between polls: spin briefly, then yield, then
/// sleep at most 200 µs (well below any command's deadline).
pub const POLL: BackoffPolicy = BackoffPolicy {
    spin: Duration::from_micros(20),
    yield_until: Duration::from_millis(2),
    sleep_min: Duration::from_micros(20),
    sleep_max: Duration::from_micros(200),
};

fn ipc_err(controller: &str, what: &str, e: impl std::fmt::Debug) -> ControllerError {
    ControllerError::Transport {
        controller: controller.to_string(),
        reason: format!("{what}: {e:?}"),
    }
}

fn service<T>(
    node: &Node<ipc::Service>,
    controller: &str,
    suffix: &str,
    buffer: usize,
) -> Result<Factory<T>, ControllerError>
where
    T: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let full = format!("{controller}/{suffix}");
    let name = ServiceName::new(&full)
        .map_err(|e| ipc_err(controller, &format!("invalid service name `{full}`"), e))?;
    node.service_builder(&name)
        .publish_subscribe::<T>()
        .max_publishers(MAX_PORTS)
        .max_subscribers(MAX_PORTS)
        .max_nodes(MAX_NODES)
        .subscriber_max_buffer_size(buffer)
        .history_size(0)
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| ipc_err(controller, &format!("cannot open or create `{full}`"), e))
}

struct Services {
    command: Factory<Command>,
    ack: Factory<Ack>,
    state: Factory<State>,
}

fn open_services(
    node_name: &str,
    controller: &str,
) -> Result<(Node<ipc::Service>, Services), ControllerError> {
    let node = create_node(node_name).map_err(|e| ipc_err(controller, "node", e))?;
    // A peer killed with SIGKILL leaves its ports registered; clean them up so that the
    // services open and the "already in use" checks below see only live peers.
    let _ = node.try_cleanup_dead_nodes();
    let services = Services {
        command: service(&node, controller, "command", 16)?,
        ack: service(&node, controller, "ack", 16)?,
        state: service(&node, controller, "state", 4)?,
    };
    Ok((node, services))
}

/// The bridge's end: implements [`Controller`] over iceoryx2.
pub struct IpcController {
    // Ports before services before the node (drop order).
    commands: Publisher<ipc::Service, Command, ()>,
    acks: Subscriber<ipc::Service, Ack, ()>,
    states: Subscriber<ipc::Service, State, ()>,
    _services: Services,
    _node: Node<ipc::Service>,
    name: String,
}

impl std::fmt::Debug for IpcController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpcController")
            .field("name", &self.name)
            .finish_non_exhaustive()
    }
}

impl IpcController {
    /// Connects to controller `name`, waiting up to `timeout` for it to listen.
    pub fn connect(name: &str, timeout: Duration) -> Result<IpcController, ControllerError> {
        let (node, services) = open_services("gripper-bridge", name)?;
        if services.command.dynamic_config().number_of_publishers() > 0 {
            return Err(ipc_err(
                name,
                "another bridge is driving this controller",
                "a live command publisher exists",
            ));
        }
        let acks = services
            .ack
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err(name, "ack subscriber", e))?;
        let states = services
            .state
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err(name, "state subscriber", e))?;
        let commands = services
            .command
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err(name, "command publisher", e))?;
        let start = Instant::now();
        let mut backoff = Backoff::new(POLL);
        while services.command.dynamic_config().number_of_subscribers() == 0 {
            if start.elapsed() >= timeout {
                return Err(ControllerError::NotListening(name.to_string()));
            }
            backoff.idle();
        }
        Ok(IpcController {
            commands,
            acks,
            states,
            _services: services,
            _node: node,
            name: name.to_string(),
        })
    }
}

impl Controller for IpcController {
    fn name(&self) -> &str {
        &self.name
    }

    fn send(&mut self, command: &Command) -> Result<(), ControllerError> {
        let receivers = self
            .commands
            .send_copy(*command)
            .map_err(|e| ipc_err(&self.name, "send", e))?;
        if receivers == 0 {
            return Err(ControllerError::NotListening(self.name.clone()));
        }
        Ok(())
    }

    fn try_ack(&mut self) -> Result<Option<Ack>, ControllerError> {
        Ok(self
            .acks
            .receive()
            .map_err(|e| ipc_err(&self.name, "receive ack", e))?
            .map(|s| *s.payload()))
    }

    fn try_state(&mut self) -> Result<Option<State>, ControllerError> {
        let mut newest = None;
        while let Some(s) = self
            .states
            .receive()
            .map_err(|e| ipc_err(&self.name, "receive state", e))?
        {
            newest = Some(*s.payload());
        }
        Ok(newest)
    }
}

/// The controller's end: receives commands, publishes acknowledgements and state.
pub struct ControllerEndpoint {
    commands: Subscriber<ipc::Service, Command, ()>,
    acks: Publisher<ipc::Service, Ack, ()>,
    states: Publisher<ipc::Service, State, ()>,
    _services: Services,
    _node: Node<ipc::Service>,
    name: String,
}

impl ControllerEndpoint {
    /// Serves as controller `name`; refused if a live controller already does.
    pub fn create(name: &str) -> Result<ControllerEndpoint, ControllerError> {
        let (node, services) = open_services("gripper-sim", name)?;
        if services.command.dynamic_config().number_of_subscribers() > 0 {
            return Err(ipc_err(
                name,
                "another controller already serves this name",
                "a live command subscriber exists",
            ));
        }
        let commands = services
            .command
            .subscriber_builder()
            .create()
            .map_err(|e| ipc_err(name, "command subscriber", e))?;
        let acks = services
            .ack
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err(name, "ack publisher", e))?;
        let states = services
            .state
            .publisher_builder()
            .create()
            .map_err(|e| ipc_err(name, "state publisher", e))?;
        Ok(ControllerEndpoint {
            commands,
            acks,
            states,
            _services: services,
            _node: node,
            name: name.to_string(),
        })
    }

    /// The controller's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The next command received, if any.
    pub fn try_command(&mut self) -> Result<Option<Command>, ControllerError> {
        Ok(self
            .commands
            .receive()
            .map_err(|e| ipc_err(&self.name, "receive command", e))?
            .map(|s| *s.payload()))
    }

    /// Publishes an acknowledgement (a bridge that is gone is not an error).
    pub fn send_ack(&mut self, ack: &Ack) -> Result<(), ControllerError> {
        self.acks
            .send_copy(*ack)
            .map(|_| ())
            .map_err(|e| ipc_err(&self.name, "send ack", e))
    }

    /// Publishes a state report.
    pub fn send_state(&mut self, state: &State) -> Result<(), ControllerError> {
        self.states
            .send_copy(*state)
            .map(|_| ())
            .map_err(|e| ipc_err(&self.name, "send state", e))
    }
}
