//! The controller interface the bridge drives, and an in-process simulated controller.
//!
//! A [`Controller`] is a pair of one-way channels: commands out, acknowledgements and state
//! reports in. It never blocks and never interprets anything: waiting, deadlines,
//! sequence checks and validation of what comes back are the bridge's job
//! ([`crate::bridge`]), so that every transport (iceoryx2 in [`crate::transport`], the
//! in-process [`LocalController`] here) gets exactly the same guarantees.

use std::collections::VecDeque;

use schemas::controller::{Ack, Command, State};
use thiserror::Error;

use gripper_sim::simcore::{Received, SimCore};

/// A transport failure.
#[derive(Debug, Error)]
pub enum ControllerError {
    /// Nobody received the command: no controller is listening on the channel.
    #[error("no controller is listening on `{0}`: the command was not delivered")]
    NotListening(String),
    /// The transport failed.
    #[error("controller transport `{controller}` failed: {reason}")]
    Transport {
        /// The controller's name.
        controller: String,
        /// What failed.
        reason: String,
    },
}

/// Commands one way, acknowledgements and state reports the other.
pub trait Controller {
    /// The controller's name (for messages).
    fn name(&self) -> &str;

    /// Delivers `command`. An error means it was not delivered.
    fn send(&mut self, command: &Command) -> Result<(), ControllerError>;

    /// The next acknowledgement received, if any (does not block).
    fn try_ack(&mut self) -> Result<Option<Ack>, ControllerError>;

    /// The newest state report received since the last call, if any (does not block).
    fn try_state(&mut self) -> Result<Option<State>, ControllerError>;
}

/// A simulated controller in the same process: every command executes at once (time
/// scale 0), including the injected faults that need no timing (drop, reject, duplicate,
/// nudge; an injected e-stop stops the motion halfway, a crash stops all answers).
pub struct LocalController {
    core: SimCore,
    acks: VecDeque<Ack>,
    dead: bool,
    /// Every command delivered, in order (what the tests inspect).
    pub received: Vec<Command>,
}

impl LocalController {
    /// Wraps a simulated controller.
    pub fn new(core: SimCore) -> LocalController {
        LocalController {
            core,
            acks: VecDeque::new(),
            dead: false,
            received: Vec::new(),
        }
    }

    /// The controller's logic and world.
    pub fn core(&self) -> &SimCore {
        &self.core
    }

    fn handle(&mut self, command: &Command) {
        match self.core.receive(command) {
            Received::Ignore => {}
            Received::Reply(a) => self.acks.push_back(*a),
            Received::Crash => self.dead = true,
            Received::Start(job) => {
                let last = job.trajectory.samples.len().saturating_sub(1);
                let (index, estopped) = match job.estop {
                    Some(_) => (last / 2, true),
                    None => (last, false),
                };
                let ack = self.core.finish(&job, index, estopped, 0);
                self.acks.push_back(ack);
                if job.duplicate {
                    self.handle(&job.command);
                }
            }
        }
    }
}

impl Controller for LocalController {
    fn name(&self) -> &str {
        "local"
    }

    fn send(&mut self, command: &Command) -> Result<(), ControllerError> {
        if self.dead {
            // A crashed controller's channel still takes messages; nobody answers.
            return Ok(());
        }
        self.received.push(*command);
        self.handle(command);
        Ok(())
    }

    fn try_ack(&mut self) -> Result<Option<Ack>, ControllerError> {
        Ok(self.acks.pop_front())
    }

    fn try_state(&mut self) -> Result<Option<State>, ControllerError> {
        if self.dead {
            return Ok(None);
        }
        Ok(Some(self.core.state(None)))
    }
}
