//! The simulated controller as a process: [`SimCore`] behind a [`ControllerEndpoint`],
//! with motions played out in (scaled) real time.
//!
//! One thread polls for commands, executes one at a time and publishes a state report
//! every [`SimProcessOptions::state_period`], also while a motion plays (that is the
//! heartbeat the bridge watches). With time scale 0 every motion is instantaneous — the
//! same simulation and the same checks, only no waiting — which is what the tests use; 1
//! is real time.
//!
//! An emergency stop (SIGUSR1, or injected with `estop@SEQ`) halts the motion where it is
//! (the world is committed at that point of the trajectory), acknowledges the command as
//! [`schemas::controller::AckStatus::EStop`], reports the stop as pressed for a while
//! (1 s for SIGUSR1, the injected hold time otherwise) and latches the session.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use planner_server::transport::Backoff;

use crate::controller::ControllerError;
use crate::transport::{ControllerEndpoint, POLL};
use gripper_sim::simcore::{Job, Received, SimCore};
use schemas::controller::{AckStatus, Command, CommandKind};

/// How the process runs.
#[derive(Clone, Debug)]
pub struct SimProcessOptions {
    /// The controller name (iceoryx2 service prefix).
    pub controller: String,
    /// Real seconds per nominal second of motion (0: instantaneous).
    pub time_scale: f64,
    /// Interval between state reports.
    pub state_period: Duration,
}

/// Flags set by signal handlers.
#[derive(Clone, Debug, Default)]
pub struct SimSignals {
    /// Stop serving.
    pub shutdown: Arc<AtomicBool>,
    /// Press the emergency stop (consumed when seen).
    pub estop: Arc<AtomicBool>,
}

/// Counters reported when the process stops.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct SimStats {
    /// Commands received.
    pub received: u64,
    /// Commands executed to the end.
    pub executed: u64,
    /// Commands refused.
    pub refused: u64,
}

/// How long a SIGUSR1 e-stop stays pressed.
const SIGNAL_ESTOP_HOLD: Duration = Duration::from_secs(1);

struct Loop<'a> {
    core: SimCore,
    ep: ControllerEndpoint,
    opts: &'a SimProcessOptions,
    signals: &'a SimSignals,
    last_state: Instant,
    estop_release: Option<Instant>,
    stats: SimStats,
    /// Commands that arrived during a motion (other than a Halt), in order.
    pending: VecDeque<Command>,
}

impl Loop<'_> {
    fn tick_estop(&mut self) {
        if self.signals.estop.swap(false, Ordering::SeqCst) {
            self.core.set_estop(true);
            self.estop_release = Some(Instant::now() + SIGNAL_ESTOP_HOLD);
        }
        if self.estop_release.is_some_and(|t| Instant::now() >= t) {
            self.core.set_estop(false);
            self.estop_release = None;
        }
    }

    fn maybe_state(&mut self, during: Option<(&Job, usize)>) -> Result<(), ControllerError> {
        if self.last_state.elapsed() >= self.opts.state_period {
            let s = self.core.state(during);
            self.ep.send_state(&s)?;
            self.last_state = Instant::now();
        }
        Ok(())
    }

    /// Waits `d` while keeping the heartbeat going.
    fn wait(&mut self, d: Duration) -> Result<(), ControllerError> {
        let until = Instant::now() + d;
        while Instant::now() < until && !self.signals.shutdown.load(Ordering::SeqCst) {
            self.tick_estop();
            self.maybe_state(None)?;
            std::thread::sleep(Duration::from_millis(1).min(until - Instant::now()));
        }
        Ok(())
    }

    fn play(&mut self, job: &Job) -> Result<(), ControllerError> {
        let traj = &job.trajectory;
        let last = traj.samples.len().saturating_sub(1);
        let scale = self.opts.time_scale;
        let real = traj.duration() * scale;
        let start = Instant::now();
        let mut stopped_at = None;
        let mut halt = None;
        loop {
            self.tick_estop();
            // A Halt may arrive while this moves; anything else waits its turn.
            if let Some(cmd) = self.ep.try_command()? {
                self.stats.received += 1;
                if cmd.validate() == Ok(CommandKind::Halt) && cmd.session == job.command.session {
                    halt = Some(cmd);
                } else {
                    self.pending.push_back(cmd);
                }
            }
            let elapsed = start.elapsed().as_secs_f64();
            let index = if scale > 0.0 {
                traj.index_at(elapsed / scale)
            } else {
                last
            };
            if job.estop.is_some() && elapsed >= 0.5 * real {
                stopped_at = Some(traj.index_at(0.5 * traj.duration()));
                break;
            }
            if self.core.estop_pressed() {
                stopped_at = Some(index);
                break;
            }
            if let Some(h) = halt {
                let motion_us = start.elapsed().as_micros() as u64;
                let ack = self.core.halt(job, index, motion_us);
                self.ep.send_ack(&ack)?;
                self.handle(&h)?;
                return Ok(());
            }
            if elapsed >= real {
                break;
            }
            self.maybe_state(Some((job, index)))?;
            let left = Duration::from_secs_f64((real - elapsed).max(0.0));
            std::thread::sleep(left.min(Duration::from_millis(1)));
        }
        let motion_us = start.elapsed().as_micros() as u64;
        let ack = match stopped_at {
            Some(index) => {
                let ack = self.core.finish(job, index, true, motion_us);
                self.core.set_estop(true);
                let hold = job.estop.unwrap_or(SIGNAL_ESTOP_HOLD);
                self.estop_release = Some(Instant::now() + hold);
                self.stats.refused += 1;
                ack
            }
            None => {
                self.stats.executed += 1;
                self.core.finish(job, last, false, motion_us)
            }
        };
        if !job.ack_delay.is_zero() {
            self.wait(job.ack_delay)?;
        }
        self.ep.send_ack(&ack)?;
        if job.duplicate {
            // The transport delivers the command a second time: the controller must
            // recognise it and not move again.
            if let Received::Reply(a) = self.core.receive(&job.command) {
                self.ep.send_ack(&a)?;
            }
        }
        Ok(())
    }

    /// Takes one command through the controller's rules and acts on the verdict.
    fn handle(&mut self, cmd: &Command) -> Result<(), ControllerError> {
        match self.core.receive(cmd) {
            Received::Ignore => {}
            Received::Reply(a) => {
                if a.status != AckStatus::Done as u32 {
                    self.stats.refused += 1;
                }
                self.ep.send_ack(&a)?;
            }
            Received::Crash => {
                // An injected crash: die the way a real one would, leaving
                // iceoryx2 resources behind for the next start to clean up.
                std::process::abort();
            }
            Received::Start(job) => self.play(&job)?,
        }
        // Report the new state right away rather than at the next period.
        self.last_state = Instant::now() - self.opts.state_period;
        Ok(())
    }

    fn run(&mut self) -> Result<(), ControllerError> {
        let mut backoff = Backoff::new(POLL);
        while !self.signals.shutdown.load(Ordering::SeqCst) {
            self.tick_estop();
            let next = match self.pending.pop_front() {
                Some(c) => Some(c),
                None => self.ep.try_command()?.inspect(|_| self.stats.received += 1),
            };
            if let Some(cmd) = next {
                backoff.reset();
                self.handle(&cmd)?;
            }
            self.maybe_state(None)?;
            backoff.idle();
        }
        Ok(())
    }
}

/// Serves as controller `opts.controller` until `signals.shutdown` is set.
pub fn serve(
    core: SimCore,
    opts: &SimProcessOptions,
    signals: &SimSignals,
    ready: &mut dyn FnMut(),
) -> Result<SimStats, ControllerError> {
    let ep = ControllerEndpoint::create(&opts.controller)?;
    ready();
    let mut l = Loop {
        core,
        ep,
        opts,
        signals,
        last_state: Instant::now() - opts.state_period,
        estop_release: None,
        stats: SimStats::default(),
        pending: VecDeque::new(),
    };
    l.run()?;
    Ok(l.stats)
}
