//! The bridge: executes a plan's schedule on a [`Controller`], one command at a time.
//!
//! # Guarantees
//!
//! * Command `seq + 1` is sent only after command `seq` was acknowledged as done; when its
//!   deadline passes instead (or anything else goes wrong) the run stops. So no command is
//!   skipped, none is sent twice, and nothing is sent after a failure. The executor holds
//!   a latch that makes this true even if a caller ignored the failure and called again.
//! * Acknowledgements are matched by session and seq: a late or duplicated ack of an
//!   earlier command is counted and ignored, never taken for the current one; an ack for a
//!   command never sent is a protocol violation.
//! * Everything received is validated ([`Ack::validate`], [`State::validate`]) before use.
//!
//! # Cancelling
//!
//! With a cancel flag ([`Executor::set_cancel`]) set, the run stops at once: between two
//! commands nothing more is sent; during one, a [`CommandKind::Halt`] (the one command
//! that may overtake the command in flight) makes the controller stop the motion where it
//! is and hold it ([`Fault::Cancelled`]). Either way the gripper ends in the safe state
//! below, and the run can be resumed after its last completed step.
//!
//! # Deadlines
//!
//! A command's deadline is `duration × time_scale × 1.5 + ack_timeout` after it was sent,
//! `time_scale` being what the controller reports (1 for hardware). Independently, a
//! controller that sends no state report for `heartbeat_timeout` is declared lost, which
//! catches a dead controller during a long motion.
//!
//! # Safe state
//!
//! On any failure the bridge sends nothing more. The controller is left holding the jaw
//! and every pin where they are: a refused command never started (the controller checks
//! before moving), an e-stopped one halted in place, and a timed-out one is whatever the
//! controller did — the bridge cannot know, which is why it stops. The failure names the
//! step and command, and the run can be resumed after the last completed step
//! ([`Executor::run`] with `completed > 0`): the step is redone from its phase 1, which is
//! safe wherever it was interrupted, because every command has an absolute target and the
//! object, caged by the next configuration's pins, stays in its inescapable region.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use planner_core::Gripper;
use schemas::controller::{
    flags, Ack, AckStatus, Command, CommandKind, FaultCode, State, CONTROLLER_PROTOCOL_VERSION,
    NO_SCHEDULE_SEQ,
};
use schemas::executor::{Outcome, Reason};
use schemas::ipc::{PlanStep, Pose};
use serde::{Deserialize, Serialize};

use crate::controller::Controller;
use crate::schedule::{
    build_schedule, capture_commands, place_command, Schedule, CAPTURE_STEP, NO_CONFIG,
};
use crate::transport::POLL;
use gripper_sim::geometry::ObjectModel;
use planner_core::pose;
use planner_server::transport::Backoff;

/// Tuning of the executor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExecOptions {
    /// Added to every command's deadline.
    pub ack_timeout: Duration,
    /// Multiplies a command's nominal (scaled) duration in its deadline.
    pub deadline_factor: f64,
    /// Longest silence (no state report) before the controller counts as lost.
    pub heartbeat_timeout: Duration,
    /// How long to wait for the controller's first state report.
    pub connect_timeout: Duration,
    /// Re-place the object at the start configuration even if the (simulated) controller
    /// already holds it.
    pub force_place: bool,
}

impl Default for ExecOptions {
    fn default() -> Self {
        ExecOptions {
            ack_timeout: Duration::from_secs(1),
            deadline_factor: 1.5,
            heartbeat_timeout: Duration::from_millis(500),
            connect_timeout: Duration::from_secs(5),
            force_place: false,
        }
    }
}

/// What went wrong.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Fault {
    /// No acknowledgement before the deadline.
    Timeout {
        /// The deadline, milliseconds after sending.
        deadline_ms: f64,
    },
    /// No state report for too long: the controller died or hangs.
    ControllerLost {
        /// Milliseconds since the last report.
        silent_ms: f64,
    },
    /// The controller refused the command.
    Refused {
        /// The fault code's name.
        code: String,
        /// The controller's reason.
        reason: String,
    },
    /// An emergency stop.
    EStop {
        /// The controller's words, if any.
        reason: String,
    },
    /// After a step, the object is not where the plan put it.
    PoseMismatch {
        /// The planned pose.
        expected: PoseJson,
        /// The pose the controller reports.
        actual: PoseJson,
        /// The pose error (metric of [`gripper_sim::geometry`]).
        error: f64,
        /// The tolerance.
        tolerance: f64,
    },
    /// The controller's state does not allow starting (or resuming) here.
    StartState {
        /// Why.
        reason: String,
    },
    /// The transport failed (the command may not have been delivered).
    Transport {
        /// Why.
        reason: String,
    },
    /// The controller broke the protocol (malformed report, ack for an unsent command).
    Protocol {
        /// Why.
        reason: String,
    },
    /// The run was cancelled ([`Executor::set_cancel`]).
    Cancelled {
        /// A command was in motion and the controller stopped it (acknowledged it
        /// Halted); false if none was moving, or it ended before the Halt arrived.
        halted: bool,
        /// The controller acknowledged the Halt (false if none was needed, or none came
        /// before the deadline).
        confirmed: bool,
    },
}

impl Fault {
    /// The outcome vocabulary's reason for this fault (`None` for a cancel, which is an
    /// outcome of its own).
    pub fn reason(&self) -> Option<Reason> {
        Some(match self {
            Fault::Timeout { .. } | Fault::ControllerLost { .. } => Reason::ControllerTimeout,
            Fault::Refused { .. } => Reason::RejectedCommand,
            Fault::EStop { .. } => Reason::EStop,
            Fault::PoseMismatch { .. } => Reason::PoseMismatch,
            Fault::StartState { .. } => Reason::StartState,
            Fault::Transport { .. } | Fault::Protocol { .. } => Reason::ControllerError,
            Fault::Cancelled { .. } => return None,
        })
    }

    /// The outcome of a run that stopped on this fault.
    pub fn outcome(&self) -> Outcome {
        match self {
            Fault::Cancelled { .. } => Outcome::Cancelled,
            _ => Outcome::Failed,
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Timeout { deadline_ms } => {
                write!(f, "controller timeout: no acknowledgement within {deadline_ms:.0} ms")
            }
            Fault::ControllerLost { silent_ms } => write!(
                f,
                "controller lost: no state report for {silent_ms:.0} ms (died or hangs)"
            ),
            Fault::Refused { code, reason } => write!(f, "command refused ({code}): {reason}"),
            Fault::EStop { reason } => write!(f, "emergency stop: {reason}"),
            Fault::PoseMismatch {
                error, tolerance, ..
            } => write!(
                f,
                "pose mismatch: the object is {error:.3e} from the planned pose (tolerance {tolerance:.3e})"
            ),
            Fault::StartState { reason } => write!(f, "cannot start: {reason}"),
            Fault::Transport { reason } => write!(f, "transport failure: {reason}"),
            Fault::Protocol { reason } => write!(f, "protocol violation: {reason}"),
            Fault::Cancelled { halted: true, .. } => {
                write!(f, "cancelled: the command in motion was halted")
            }
            Fault::Cancelled {
                halted: false,
                confirmed: true,
            } => write!(f, "cancelled: the command in motion had ended; halt confirmed"),
            Fault::Cancelled { .. } => {
                write!(f, "cancelled between two commands: nothing was moving")
            }
        }
    }
}

/// A pose, for reports (the command line's shape of a pose: lengths in the mesh's units,
/// θ in radians wrapped to (−π, π]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// Base face.
    pub base_face: u32,
    /// Gripper x of the base face's centroid.
    pub x: f64,
    /// Gripper y of the base face's centroid.
    pub y: f64,
    /// θ, wrapped to (−π, π].
    pub theta: f64,
}

impl From<Pose> for PoseJson {
    fn from(p: Pose) -> PoseJson {
        PoseJson {
            base_face: p.base_face,
            x: p.x,
            y: p.y,
            theta: planner_core::pose::wrap_angle(p.theta),
        }
    }
}

/// A failed run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// The step that failed (1-based; the first step to run if it failed before any
    /// command of it; 0 for the capture of a plan that starts with one).
    pub step: usize,
    /// Steps completed (so the run resumes with `--resume-from` this).
    pub completed_steps: usize,
    /// The schedule number of the command that failed, if a command did.
    pub schedule_seq: Option<u32>,
    /// The command's phase (1..=4), if a command failed.
    pub phase: Option<u32>,
    /// What went wrong.
    pub fault: Fault,
}

/// One command as sent.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SentCommand {
    /// Session seq.
    pub seq: u64,
    /// Schedule number (`u32::MAX` for a Place).
    pub schedule_seq: u32,
    /// Step (0 for a Place).
    pub step: u32,
    /// Microseconds from the run's reference instant to sending.
    pub sent_us: f64,
    /// Microseconds from sending to its acknowledgement (None if it never came).
    pub round_trip_us: Option<f64>,
    /// Controller's compute time (µs).
    pub compute_us: u64,
    /// Controller's (scaled) motion time (µs).
    pub motion_us: u64,
    /// The command's nominal duration (s).
    pub nominal_duration: f64,
}

/// What happened in one step (or in the capture: step 0).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport {
    /// The step (1-based; 0 for the capture).
    pub step: usize,
    /// Its source configuration ([`NO_CONFIG`] for the capture).
    pub from: u32,
    /// Its target configuration.
    pub to: u32,
    /// The pose the controller reported at the end (if it knows).
    pub pose: Option<PoseJson>,
    /// Its error from the planned pose.
    pub pose_error: Option<f64>,
    /// Wall-clock milliseconds.
    pub elapsed_ms: f64,
}

/// A progress event, for the command line's per-step display.
#[derive(Clone, Debug)]
pub enum Event<'a> {
    /// The object was placed at the start configuration (simulator).
    Placed(u32),
    /// The capture of the object lying on the plate by this configuration starts.
    CaptureStarted(u32),
    /// The capture is done: the object is held at the first configuration's pose.
    Captured(&'a StepReport),
    /// A step is about to start.
    StepStarted {
        /// The step.
        step: usize,
        /// Of.
        total: usize,
        /// From configuration.
        from: u32,
        /// To configuration.
        to: u32,
    },
    /// A command was sent (it is in motion until [`Event::CommandDone`]).
    CommandSent {
        /// The step (0 for a Place).
        step: usize,
        /// The phase (1..=4; 0 for a Place).
        phase: u32,
        /// The schedule number.
        schedule_seq: u32,
        /// The session seq.
        seq: u64,
    },
    /// A command was acknowledged as done.
    CommandDone {
        /// The step (0 for a Place).
        step: usize,
        /// The phase.
        phase: u32,
        /// The schedule number.
        schedule_seq: u32,
        /// The session seq.
        seq: u64,
        /// The acknowledgement (the pose and jaw it reports).
        ack: &'a Ack,
    },
    /// A step is complete.
    StepDone(&'a StepReport),
}

/// Everything a run produced.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    /// The session id used.
    pub session: u64,
    /// Steps of the plan.
    pub total_steps: usize,
    /// Steps completed before this run started.
    pub resumed_after: usize,
    /// Steps completed in all.
    pub completed_steps: usize,
    /// The capture, when the plan started with one and this run did it.
    pub capture: Option<StepReport>,
    /// The outcome: `None` on success.
    pub failure: Option<Failure>,
    /// The final pose reported by the controller (on success, if known).
    pub final_pose: Option<PoseJson>,
    /// The final pose's error from the goal's planned pose.
    pub final_pose_error: Option<f64>,
    /// Per step.
    pub steps: Vec<StepReport>,
    /// Every command sent, in order.
    pub sent: Vec<SentCommand>,
    /// Acknowledgements ignored (late, duplicated or of another session).
    pub ignored_acks: usize,
    /// The pose tolerance applied (length).
    pub pose_tolerance: f64,
    /// Microseconds from the reference instant to the first command sent.
    pub first_command_us: Option<f64>,
}

/// A plan ready to execute: its configurations, the gripper, the object, the schedule.
pub struct PlanContext {
    /// s0..sn.
    pub plan: Vec<PlanStep>,
    /// Whether the plan starts by capturing the object from the plate with s0 (the
    /// object lies in a box s0 captures, no pin set) rather than with the object held
    /// at s0.
    pub capture: bool,
    /// The gripper.
    pub gripper: Gripper,
    /// The object.
    pub model: ObjectModel,
    /// The schedule.
    pub schedule: Schedule,
}

impl PlanContext {
    /// Builds the schedule of `plan`.
    pub fn new(plan: Vec<PlanStep>, gripper: Gripper, model: ObjectModel) -> PlanContext {
        let schedule = build_schedule(&plan, &gripper);
        PlanContext {
            plan,
            capture: false,
            gripper,
            model,
            schedule,
        }
    }

    /// The same for a plan that starts by capturing the object lying on the plate: `plan`
    /// begins with the capturing configuration (`model.md`, "Capture and robustness").
    pub fn with_capture(plan: Vec<PlanStep>, gripper: Gripper, model: ObjectModel) -> PlanContext {
        PlanContext {
            capture: true,
            ..PlanContext::new(plan, gripper, model)
        }
    }

    /// Number of steps.
    pub fn steps(&self) -> usize {
        self.plan.len().saturating_sub(1)
    }
}

enum Waited {
    Done(Ack),
    Failed(Fault),
}

/// Executes schedules on one controller; one session per executor.
pub struct Executor<C: Controller> {
    controller: C,
    opts: ExecOptions,
    session: u64,
    next_seq: u64,
    latched: bool,
    last_state: Option<State>,
    last_state_at: Instant,
    reference: Instant,
    sent: Vec<SentCommand>,
    ignored_acks: usize,
    cancel: Option<Arc<AtomicBool>>,
}

/// A session id that differs between runs (time and process id mixed), never zero.
pub fn new_session_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let mut x = nanos ^ ((std::process::id() as u64) << 40) ^ 0x9e37_79b9_7f4a_7c15;
    // splitmix64 finaliser: nearby times give unrelated ids.
    x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    x ^= x >> 31;
    x.max(1)
}

impl<C: Controller> Executor<C> {
    /// An executor for `controller`; `reference` is the instant that reported times count
    /// from (the command line passes the moment it asked for the plan).
    pub fn new(controller: C, opts: ExecOptions, reference: Instant) -> Executor<C> {
        Executor {
            controller,
            opts,
            session: new_session_id(),
            next_seq: 1,
            latched: false,
            last_state: None,
            last_state_at: Instant::now(),
            reference,
            sent: Vec::new(),
            ignored_acks: 0,
            cancel: None,
        }
    }

    /// Starts a new session on the same controller (a new session id, seq from 1, no
    /// latch, no commands sent), keeping the last state report so that the next run need
    /// not wait for one; `reference` is the instant reported times count from. A run
    /// after a failure or a cancel needs this.
    pub fn renew(&mut self, reference: Instant) {
        self.session = new_session_id();
        self.next_seq = 1;
        self.latched = false;
        self.reference = reference;
        self.sent.clear();
        self.ignored_acks = 0;
    }

    /// Watches `flag`: once it is set, the run stops (see [`Fault::Cancelled`]). A command
    /// in motion is halted: the only command sent after the flag is seen is a
    /// [`CommandKind::Halt`].
    pub fn set_cancel(&mut self, flag: Arc<AtomicBool>) {
        self.cancel = Some(flag);
    }

    fn cancel_requested(&self) -> bool {
        self.cancel
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// Takes in any state reports and returns the newest one if it is younger than the
    /// heartbeat timeout (an idle executor calls this to keep its view current).
    pub fn refresh_state(&mut self) -> Option<State> {
        // An e-stop shows in the report's flags; it is not a fault while nothing runs.
        let _ = self.poll_state();
        self.last_state
            .filter(|_| self.last_state_at.elapsed() < self.opts.heartbeat_timeout)
    }

    /// The controller.
    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// Gives the controller back (to resume on it with a new executor, i.e. a new
    /// session).
    pub fn into_controller(self) -> C {
        self.controller
    }

    /// The session id.
    pub fn session(&self) -> u64 {
        self.session
    }

    fn us_since_reference(&self, t: Instant) -> f64 {
        t.saturating_duration_since(self.reference).as_secs_f64() * 1e6
    }

    /// Takes in any state reports; returns a fault if one is malformed or says e-stop.
    fn poll_state(&mut self) -> Result<(), Fault> {
        let state = self.controller.try_state().map_err(|e| Fault::Transport {
            reason: e.to_string(),
        })?;
        if let Some(s) = state {
            s.validate().map_err(|e| Fault::Protocol {
                reason: format!("malformed state report: {e}"),
            })?;
            self.last_state_at = Instant::now();
            self.last_state = Some(s);
            if s.has(flags::ESTOP) {
                return Err(Fault::EStop {
                    reason: "the controller reports an active emergency stop".into(),
                });
            }
        }
        Ok(())
    }

    /// Waits for the controller's first state report (at most `connect_timeout`), so that
    /// a later [`Executor::run`] starts without waiting for one.
    pub fn prime(&mut self) -> Result<(), Fault> {
        self.wait_first_state().map(|_| ())
    }

    /// Sets the instant that reported times count from.
    pub fn set_reference(&mut self, reference: Instant) {
        self.reference = reference;
    }

    fn wait_first_state(&mut self) -> Result<State, Fault> {
        // A report younger than the heartbeat timeout is as good as a new one.
        if let Some(s) = self.last_state {
            if self.last_state_at.elapsed() < self.opts.heartbeat_timeout {
                self.poll_state()?;
                return Ok(self.last_state.unwrap_or(s));
            }
        }
        let start = Instant::now();
        let mut backoff = Backoff::new(POLL);
        loop {
            self.poll_state()?;
            if let Some(s) = self.last_state {
                return Ok(s);
            }
            if start.elapsed() >= self.opts.connect_timeout {
                return Err(Fault::ControllerLost {
                    silent_ms: start.elapsed().as_secs_f64() * 1e3,
                });
            }
            backoff.idle();
        }
    }

    /// Sends `command` (its seq is assigned here; `on_sent` sees it once it is out) and
    /// waits for its acknowledgement.
    fn exchange(&mut self, mut command: Command, on_sent: &mut dyn FnMut(u64)) -> Waited {
        if self.latched {
            // Unreachable through `run`, which stops at the first failure; kept so that no
            // code path can ever send after one.
            return Waited::Failed(Fault::Protocol {
                reason: "the executor is latched after a failure".into(),
            });
        }
        command.session = self.session;
        command.seq = self.next_seq;
        let scale = self.last_state.map_or(1.0, |s| {
            if s.time_scale.is_finite() {
                s.time_scale.max(0.0)
            } else {
                1.0
            }
        });
        let deadline = self.opts.ack_timeout
            + Duration::from_secs_f64(
                (command.duration * scale * self.opts.deadline_factor).clamp(0.0, 1e7),
            );
        let sent_at = Instant::now();
        if let Err(e) = self.controller.send(&command) {
            return Waited::Failed(Fault::Transport {
                reason: e.to_string(),
            });
        }
        // From here on the command counts as sent, whatever happens.
        self.next_seq += 1;
        self.sent.push(SentCommand {
            seq: command.seq,
            schedule_seq: command.schedule_seq,
            step: command.step,
            sent_us: self.us_since_reference(sent_at),
            round_trip_us: None,
            compute_us: 0,
            motion_us: 0,
            nominal_duration: command.duration,
        });
        on_sent(command.seq);
        let mut backoff = Backoff::new(POLL);
        loop {
            if self.cancel_requested() {
                return Waited::Failed(self.halt(&command));
            }
            loop {
                let ack = match self.controller.try_ack() {
                    Ok(Some(a)) => a,
                    Ok(None) => break,
                    Err(e) => {
                        return Waited::Failed(Fault::Transport {
                            reason: e.to_string(),
                        })
                    }
                };
                let (status, fault) = match ack.validate() {
                    Ok(v) => v,
                    Err(e) => {
                        return Waited::Failed(Fault::Protocol {
                            reason: format!("malformed acknowledgement: {e}"),
                        })
                    }
                };
                if ack.session != self.session || ack.seq < command.seq {
                    self.ignored_acks += 1;
                    continue;
                }
                if ack.seq > command.seq {
                    return Waited::Failed(Fault::Protocol {
                        reason: format!(
                            "acknowledgement for seq {} which was never sent (waiting for {})",
                            ack.seq, command.seq
                        ),
                    });
                }
                let rtt = sent_at.elapsed().as_secs_f64() * 1e6;
                if let Some(last) = self.sent.last_mut() {
                    last.round_trip_us = Some(rtt);
                    last.compute_us = ack.compute_us;
                    last.motion_us = ack.motion_us;
                }
                let text = ack.text().unwrap_or("").to_string();
                return match status {
                    // A Duplicate for the current seq means the controller saw this command
                    // twice (a transport repeat); it carries the original outcome.
                    AckStatus::Done | AckStatus::Duplicate => Waited::Done(ack),
                    AckStatus::Refused => Waited::Failed(Fault::Refused {
                        code: fault.map_or("unknown", FaultCode::name).to_string(),
                        reason: text,
                    }),
                    AckStatus::EStop => Waited::Failed(Fault::EStop { reason: text }),
                    AckStatus::Halted => Waited::Failed(Fault::Protocol {
                        reason: format!("command {} was halted, and no Halt was sent", ack.seq),
                    }),
                };
            }
            if let Err(f) = self.poll_state() {
                return Waited::Failed(f);
            }
            let silent = self.last_state_at.elapsed();
            if silent >= self.opts.heartbeat_timeout {
                return Waited::Failed(Fault::ControllerLost {
                    silent_ms: silent.as_secs_f64() * 1e3,
                });
            }
            if sent_at.elapsed() >= deadline {
                return Waited::Failed(Fault::Timeout {
                    deadline_ms: deadline.as_secs_f64() * 1e3,
                });
            }
            backoff.idle();
        }
    }

    /// Checks that the controller may start a capture: nothing pressed, no pin out, and
    /// (on a simulator) an object on the plate. Where the object lies is not checked: on a
    /// real cell only the observed box is known, and whether the capture brings the
    /// object to the configuration's pose is checked after it, as after every step.
    fn capture_check(state: &State) -> Result<(), Fault> {
        if state.has(flags::ESTOP) {
            return Err(Fault::EStop {
                reason: "the emergency stop is pressed".into(),
            });
        }
        if state.extended_total > 0 {
            return Err(Fault::StartState {
                reason: format!(
                    "{} pins are extended; a capture starts with every pin retracted",
                    state.extended_total
                ),
            });
        }
        if state.has(flags::SIMULATED) && !state.has(flags::HAS_OBJECT) {
            return Err(Fault::StartState {
                reason: "the simulated controller holds no object (start it with \
                         --object-pose BASE,X,Y,THETA)"
                    .into(),
            });
        }
        Ok(())
    }

    /// The pose in `ack` (if the controller knows it) against `b`'s planned pose: the
    /// pose and its error, or a mismatch beyond the tolerance.
    fn check_pose(
        ctx: &PlanContext,
        ack: Option<Ack>,
        b: &PlanStep,
    ) -> Result<Option<(Pose, f64)>, Fault> {
        let Some(ack) = ack.filter(|a| a.flags & flags::POSE_KNOWN != 0) else {
            return Ok(None);
        };
        let actual = Pose {
            base_face: ack.base_face,
            x: ack.x,
            y: ack.y,
            theta: ack.theta,
        };
        let expected = pose::of_step(b);
        let error = ctx.model.pose_error(&actual, &expected);
        // A NaN error (a corrupt pose) must fail too.
        if error.is_nan() || error > ctx.model.pose_tolerance() {
            return Err(Fault::PoseMismatch {
                expected: expected.into(),
                actual: actual.into(),
                error,
                tolerance: ctx.model.pose_tolerance(),
            });
        }
        Ok(Some((actual, error)))
    }

    /// Stops `moving` (sent, not yet acknowledged) with a Halt and waits, at most
    /// `ack_timeout`, for the controller to acknowledge both.
    fn halt(&mut self, moving: &Command) -> Fault {
        let halt = Command {
            version: CONTROLLER_PROTOCOL_VERSION,
            kind: CommandKind::Halt as u32,
            session: self.session,
            seq: self.next_seq,
            schedule_seq: NO_SCHEDULE_SEQ,
            step: moving.step,
            phase: moving.phase,
            ..Command::default()
        };
        let sent_at = Instant::now();
        if self.controller.send(&halt).is_err() {
            // Nobody listens: nothing can be moving on this channel's behalf any more.
            return Fault::Cancelled {
                halted: false,
                confirmed: false,
            };
        }
        self.next_seq += 1;
        self.sent.push(SentCommand {
            seq: halt.seq,
            schedule_seq: NO_SCHEDULE_SEQ,
            step: halt.step,
            sent_us: self.us_since_reference(sent_at),
            round_trip_us: None,
            compute_us: 0,
            motion_us: 0,
            nominal_duration: 0.0,
        });
        let (mut moving_status, mut confirmed) = (None, false);
        let mut backoff = Backoff::new(POLL);
        while sent_at.elapsed() < self.opts.ack_timeout && !(confirmed && moving_status.is_some()) {
            match self.controller.try_ack() {
                Ok(Some(ack)) if ack.session == self.session => {
                    let status = ack.validate().ok().map(|(s, _)| s);
                    if ack.seq == moving.seq {
                        moving_status = status;
                    } else if ack.seq == halt.seq {
                        confirmed = status == Some(AckStatus::Done);
                        if let Some(last) = self.sent.last_mut() {
                            last.round_trip_us = Some(sent_at.elapsed().as_secs_f64() * 1e6);
                        }
                    } else {
                        self.ignored_acks += 1;
                    }
                }
                Ok(Some(_)) => self.ignored_acks += 1,
                Ok(None) => backoff.idle(),
                Err(_) => break,
            }
        }
        let _ = self.poll_state();
        Fault::Cancelled {
            halted: moving_status == Some(AckStatus::Halted),
            confirmed,
        }
    }

    /// Checks that the controller may start after `completed` steps; returns whether the
    /// object must be placed first.
    fn start_check(
        &self,
        ctx: &PlanContext,
        state: &State,
        completed: usize,
    ) -> Result<bool, Fault> {
        if state.has(flags::ESTOP) {
            return Err(Fault::EStop {
                reason: "the emergency stop is pressed".into(),
            });
        }
        let here = &ctx.plan[completed];
        let pose_known = state.has(flags::POSE_KNOWN);
        if state.has(flags::SIMULATED) && (self.opts.force_place || !pose_known) {
            return Ok(true);
        }
        let start_fault = |reason: String| Fault::StartState { reason };
        // Pins out must belong to this configuration or the next one (a step that was
        // interrupted); anything else means the gripper is not where the plan is.
        let next = ctx.plan.get(completed + 1);
        let h = ctx.gripper.height_step;
        for p in state.extended_pins() {
            let allowed = |s: &PlanStep| {
                s.pins
                    .iter()
                    .any(|&[q, r, k]| (q, r) == (p.q, p.r) && p.extension <= k as f64 * h + 1e-9)
            };
            if !allowed(here) && !next.is_some_and(allowed) {
                return Err(start_fault(format!(
                    "pin ({}, {}) is extended to {:.4}, which neither configuration {} nor the \
                     next one uses",
                    p.q, p.r, p.extension, here.id
                )));
            }
        }
        if state.extended_total as usize > state.pin_count as usize {
            return Err(start_fault(format!(
                "{} pins are extended",
                state.extended_total
            )));
        }
        if pose_known {
            let pose = Pose {
                base_face: state.base_face,
                x: state.x,
                y: state.y,
                theta: state.theta,
            };
            let error = ctx.model.pose_error(&pose, &pose::of_step(here));
            let caged = next.is_some_and(|b| {
                ctx.model.in_v(
                    &ctx.gripper,
                    b,
                    &pose,
                    b.jaw_usable,
                    ctx.model.penetration_tolerance(),
                )
            });
            if error > ctx.model.pose_tolerance() && !caged {
                return Err(start_fault(format!(
                    "the object is {error:.3e} from configuration {}'s pose and not inside the \
                     next configuration's inescapable region",
                    here.id
                )));
            }
        } else {
            // Hardware that does not know the pose: at least the jaw must be consistent.
            let lo = here.jaw - 1e-6 * ctx.model.size();
            if state.jaw < lo {
                return Err(start_fault(format!(
                    "the jaw is at {:.4}, below configuration {}'s δ0 = {:.4}",
                    state.jaw, here.id, here.jaw
                )));
            }
        }
        Ok(false)
    }

    /// Runs the plan of `ctx` from after step `completed` (0: from the start) to the end,
    /// stopping at the first failure. `observe` sees progress.
    pub fn run(
        &mut self,
        ctx: &PlanContext,
        completed: usize,
        observe: &mut dyn FnMut(Event),
    ) -> RunReport {
        let total = ctx.steps();
        let mut report = RunReport {
            session: self.session,
            total_steps: total,
            resumed_after: completed,
            completed_steps: completed,
            capture: None,
            failure: None,
            final_pose: None,
            final_pose_error: None,
            steps: Vec::new(),
            sent: Vec::new(),
            ignored_acks: 0,
            pose_tolerance: ctx.model.pose_tolerance(),
            first_command_us: None,
        };
        let result = self.run_inner(ctx, completed, observe, &mut report);
        if let Err(failure) = result {
            self.latched = true;
            report.failure = Some(failure);
        }
        report.sent = self.sent.clone();
        report.ignored_acks = self.ignored_acks;
        report.first_command_us = self.sent.first().map(|s| s.sent_us);
        report
    }

    /// Runs the capture of `ctx` (the object on the plate, the jaw at `jaw_now`) and
    /// checks that it ends at s0's pose.
    fn capture(
        &mut self,
        ctx: &PlanContext,
        jaw_now: f64,
        observe: &mut dyn FnMut(Event),
    ) -> Result<StepReport, Failure> {
        let started = Instant::now();
        let b = &ctx.plan[0];
        observe(Event::CaptureStarted(b.id));
        let fail = |cmd: Option<&Command>, fault: Fault| Failure {
            step: CAPTURE_STEP as usize,
            completed_steps: 0,
            schedule_seq: cmd.map(|c| c.schedule_seq),
            phase: cmd.map(|c| c.phase),
            fault,
        };
        let mut last_ack = None;
        let step = CAPTURE_STEP as usize;
        for sc in capture_commands(b, jaw_now, &ctx.gripper) {
            let cmd = sc.to_wire(self.session, 0);
            if self.cancel_requested() {
                // Between two commands nothing moves: stop before this one.
                let f = Fault::Cancelled {
                    halted: false,
                    confirmed: false,
                };
                return Err(fail(Some(&cmd), f));
            }
            let (phase, schedule_seq) = (cmd.phase, cmd.schedule_seq);
            let sent = &mut |seq| {
                observe(Event::CommandSent {
                    step,
                    phase,
                    schedule_seq,
                    seq,
                })
            };
            match self.exchange(cmd, sent) {
                Waited::Done(ack) => {
                    observe(Event::CommandDone {
                        step,
                        phase,
                        schedule_seq,
                        seq: ack.seq,
                        ack: &ack,
                    });
                    last_ack = Some(ack);
                }
                Waited::Failed(f) => return Err(fail(Some(&cmd), f)),
            }
        }
        let checked = Self::check_pose(ctx, last_ack, b).map_err(|f| fail(None, f))?;
        Ok(StepReport {
            step: CAPTURE_STEP as usize,
            from: NO_CONFIG,
            to: b.id,
            pose: checked.map(|(p, _)| p.into()),
            pose_error: checked.map(|(_, e)| e),
            elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
        })
    }

    fn run_inner(
        &mut self,
        ctx: &PlanContext,
        completed: usize,
        observe: &mut dyn FnMut(Event),
        report: &mut RunReport,
    ) -> Result<(), Failure> {
        let total = ctx.steps();
        let fail = |step: usize, done: usize, cmd: Option<&Command>, fault: Fault| Failure {
            step,
            completed_steps: done,
            schedule_seq: cmd.map(|c| c.schedule_seq),
            phase: cmd.map(|c| c.phase),
            fault,
        };
        if self.latched {
            return Err(fail(
                completed + 1,
                completed,
                None,
                Fault::Protocol {
                    reason: "this executor already failed; use a new one (a new session)".into(),
                },
            ));
        }
        if completed > total {
            return Err(fail(
                completed,
                completed,
                None,
                Fault::StartState {
                    reason: format!("cannot resume after step {completed} of a {total}-step plan"),
                },
            ));
        }
        let state = self
            .wait_first_state()
            .map_err(|f| fail(completed + 1, completed, None, f))?;
        let mut last_pose = None;
        if ctx.capture && completed == 0 {
            // The object lies on the plate: capture it with s0 instead of placing it.
            Self::capture_check(&state).map_err(|f| fail(0, 0, None, f))?;
            let step_report = self.capture(ctx, state.jaw, observe)?;
            last_pose = step_report.pose.zip(step_report.pose_error);
            observe(Event::Captured(&step_report));
            report.capture = Some(step_report);
        } else if self
            .start_check(ctx, &state, completed)
            .map_err(|f| fail(completed + 1, completed, None, f))?
        {
            let here = &ctx.plan[completed];
            let cmd = place_command(here, self.session, 0);
            match self.exchange(cmd, &mut |_| {}) {
                Waited::Done(_) => observe(Event::Placed(here.id)),
                Waited::Failed(f) => return Err(fail(completed + 1, completed, Some(&cmd), f)),
            }
        }
        for step in completed + 1..=total {
            let started = Instant::now();
            let (a, b) = (&ctx.plan[step - 1], &ctx.plan[step]);
            observe(Event::StepStarted {
                step,
                total,
                from: a.id,
                to: b.id,
            });
            let mut last_ack = None;
            for sc in ctx.schedule.step_commands(step) {
                let cmd = sc.to_wire(self.session, 0);
                if self.cancel_requested() {
                    // Between two commands nothing moves: stop before this one.
                    let f = Fault::Cancelled {
                        halted: false,
                        confirmed: false,
                    };
                    return Err(fail(step, step - 1, Some(&cmd), f));
                }
                let (phase, schedule_seq) = (cmd.phase, cmd.schedule_seq);
                let sent = &mut |seq| {
                    observe(Event::CommandSent {
                        step,
                        phase,
                        schedule_seq,
                        seq,
                    })
                };
                match self.exchange(cmd, sent) {
                    Waited::Done(ack) => {
                        observe(Event::CommandDone {
                            step,
                            phase,
                            schedule_seq,
                            seq: ack.seq,
                            ack: &ack,
                        });
                        last_ack = Some(ack);
                    }
                    Waited::Failed(f) => return Err(fail(step, step - 1, Some(&cmd), f)),
                }
            }
            let mut step_report = StepReport {
                step,
                from: a.id,
                to: b.id,
                pose: None,
                pose_error: None,
                elapsed_ms: 0.0,
            };
            let checked =
                Self::check_pose(ctx, last_ack, b).map_err(|f| fail(step, step - 1, None, f))?;
            if let Some((actual, error)) = checked {
                step_report.pose = Some(actual.into());
                step_report.pose_error = Some(error);
                last_pose = Some((actual.into(), error));
            }
            step_report.elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
            report.completed_steps = step;
            observe(Event::StepDone(&step_report));
            report.steps.push(step_report);
        }
        if let Some((p, e)) = last_pose {
            report.final_pose = Some(p);
            report.final_pose_error = Some(e);
        } else if let Some(s) = self.last_state.filter(|s| s.has(flags::POSE_KNOWN)) {
            // A zero-step plan (or resumed at the end): report what the controller holds.
            let p = Pose {
                base_face: s.base_face,
                x: s.x,
                y: s.y,
                theta: s.theta,
            };
            report.final_pose = Some(p.into());
            report.final_pose_error = ctx
                .plan
                .last()
                .map(|g| ctx.model.pose_error(&p, &pose::of_step(g)));
        }
        Ok(())
    }
}

/// The state file of a run: enough to resume it after the last completed step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Start configuration of the plan.
    pub from: u32,
    /// Goal configuration.
    pub to: u32,
    /// The plan's configuration ids, s0..sn.
    pub path: Vec<u32>,
    /// Hash of the graph the plan came from (in the file: 16 hex digits, as every JSON
    /// document of the command lines writes it).
    #[serde(with = "hex_hash")]
    pub graph_hash: u64,
    /// Whether the plan starts by capturing the object from the plate (redone on a resume
    /// while no step is complete).
    #[serde(default)]
    pub capture: bool,
    /// Steps completed.
    pub completed_steps: usize,
    /// "running", "succeeded" or "failed".
    pub status: String,
    /// The failing step, if failed.
    pub failed_step: Option<usize>,
    /// Why, if failed.
    pub reason: Option<String>,
}

impl RunRecord {
    /// Writes the record to `path` atomically (a temporary file renamed over it), so that
    /// a crash while writing never leaves a half-written state file.
    pub fn write(&self, path: &std::path::Path) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = std::path::PathBuf::from(tmp);
        std::fs::write(&tmp, text + "\n")?;
        std::fs::rename(&tmp, path)
    }

    /// Reads a record written by [`RunRecord::write`].
    pub fn read(path: &std::path::Path) -> std::io::Result<RunRecord> {
        let text = std::fs::read_to_string(path)?;
        serde_json::from_str(&text).map_err(std::io::Error::other)
    }
}

/// A graph hash in JSON as 16 lower-case hex digits (`cli_contract::doc::graph_hash`);
/// state files written before it, with the hash as a number, are still read.
mod hex_hash {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(hash: &u64, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{hash:016x}"))
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Either {
        Hex(String),
        Number(u64),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        match Either::deserialize(d)? {
            Either::Number(n) => Ok(n),
            Either::Hex(s) => u64::from_str_radix(&s, 16).map_err(|e| {
                serde::de::Error::custom(format!("graph_hash `{s}` is not 16 hex digits: {e}"))
            }),
        }
    }
}
