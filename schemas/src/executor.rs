//! Messages of the executor service (`gripper-bridge executor --name NAME`): goals in,
//! replies and progress out.
//!
//! An executor named `NAME` serves three iceoryx2 services:
//!
//! | service              | pattern           | payload                          |
//! |----------------------|-------------------|----------------------------------|
//! | `NAME/exec/request`  | request-response  | [`ExecRequest`] → [`ExecReply`]  |
//! | `NAME/exec/wake`     | event             | (a client notifies after sending a request) |
//! | `NAME/exec/progress` | publish-subscribe | [`ExecProgress`]                 |
//!
//! Like every wire type of the project these are plain `#[repr(C)]` integers and floats
//! without padding (every bit pattern is a value), tags are `u32`s checked on receipt
//! ([`ExecRequest::validate`], [`ExecReply::validate`], [`ExecProgress::validate`]), and
//! the type names carry [`EXECUTOR_PROTOCOL_VERSION`].
//!
//! # One outcome vocabulary
//!
//! Every run ends [`Outcome::Succeeded`], [`Outcome::Failed`] (with a [`Reason`]) or
//! [`Outcome::Cancelled`]; the same codes appear in the last [`ExecProgress`] of a goal
//! ([`ProgressKind::Finished`]), in [`ExecReply`] to a status request, and as names
//! ([`Outcome::name`], [`Reason::name`]) in the command line's JSON.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Version of the executor protocol; bumped whenever a layout or a meaning changes.
pub const EXECUTOR_PROTOCOL_VERSION: u32 = 1;

/// Capacity of the text of a reply.
pub const REPLY_TEXT_LEN: usize = 256;

/// Capacity of the text of a progress message.
pub const PROGRESS_TEXT_LEN: usize = 160;

/// "No configuration": an unknown configuration, or a field that does not apply.
pub const NO_CONFIG: u32 = u32::MAX;

/// Declares a `u32`-coded enum with `from_u32` and `name`.
macro_rules! code_enum {
    ($(#[$m:meta])* $name:ident { $($(#[$vm:meta])* $v:ident = $n:literal => $s:literal),* $(,)? }) => {
        $(#[$m])*
        #[repr(u32)]
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
        pub enum $name { $($(#[$vm])* $v = $n),* }

        impl $name {
            /// The value with this code, if any (the code comes from another process).
            pub fn from_u32(code: u32) -> Option<$name> {
                match code { $($n => Some($name::$v),)* _ => None }
            }

            /// A short, stable name (the JSON of the command line uses it).
            pub fn name(self) -> &'static str {
                match self { $($name::$v => $s),* }
            }

            /// Every value, in code order.
            pub const ALL: &'static [$name] = &[$($name::$v),*];
        }
    };
}

code_enum! {
    /// What an [`ExecRequest`] asks.
    RequestKind {
        /// Plan from the start to the goal and execute it.
        Submit = 1 => "submit",
        /// Stop the running goal now.
        Cancel = 2 => "cancel",
        /// Continue the last cancelled or failed goal after its last completed step.
        Resume = 3 => "resume",
        /// The executor's state.
        Status = 4 => "status",
    }
}

code_enum! {
    /// Where a submitted goal starts, the values of [`ExecRequest::start_kind`].
    StartKind {
        /// Where the executor knows the object is (the last configuration it completed).
        Current = 0 => "current",
        /// Configuration `start`.
        Config = 1 => "config",
        /// An observed pose with its uncertainty (`observed_*`): the plan begins with the
        /// configuration that captures it.
        Observed = 2 => "observed",
    }
}

code_enum! {
    /// Where a submitted goal ends, the values of [`ExecRequest::goal_kind`].
    GoalKind {
        /// Configuration `goal`.
        Config = 1 => "config",
        /// The configuration nearest to the pose `goal_*` (tolerances unused).
        Pose = 2 => "pose",
        /// Any configuration in the pose box `goal_*` (a pose with tolerances).
        Region = 3 => "region",
    }
}

/// Bits of [`ExecRequest::flags`].
pub mod request_flags {
    /// Among the shortest plans, one with the widest least margin.
    pub const ROBUST: u32 = 1;
    /// Every defined bit.
    pub const ALL: u32 = ROBUST;
}

/// A request to the executor.
///
/// `start_*` and `goal_*` are used by [`RequestKind::Submit`] only (zero otherwise).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-executor/ExecRequest/v1")]
pub struct ExecRequest {
    /// [`EXECUTOR_PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`RequestKind`].
    pub kind: u32,
    /// Chosen by the client, echoed in the reply.
    pub request_id: u64,
    /// One of [`StartKind`].
    pub start_kind: u32,
    /// The start configuration ([`StartKind::Config`]).
    pub start: u32,
    /// One of [`GoalKind`].
    pub goal_kind: u32,
    /// The goal configuration ([`GoalKind::Config`]).
    pub goal: u32,
    /// Bits of [`request_flags`].
    pub flags: u32,
    /// Base face of the observed pose.
    pub observed_base_face: u32,
    /// Base face of the goal pose.
    pub goal_base_face: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Observed pose: x.
    pub observed_x: f64,
    /// Observed pose: y.
    pub observed_y: f64,
    /// Observed pose: θ.
    pub observed_theta: f64,
    /// Observed pose: half-width of the uncertainty in x.
    pub observed_dx: f64,
    /// Observed pose: half-width in y.
    pub observed_dy: f64,
    /// Observed pose: half-width in θ.
    pub observed_dtheta: f64,
    /// Goal pose: x.
    pub goal_x: f64,
    /// Goal pose: y.
    pub goal_y: f64,
    /// Goal pose: θ.
    pub goal_theta: f64,
    /// Goal tolerance in x ([`GoalKind::Region`]).
    pub goal_dx: f64,
    /// Goal tolerance in y.
    pub goal_dy: f64,
    /// Goal tolerance in θ.
    pub goal_dtheta: f64,
}

/// Why a received message is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExecWireError {
    /// `version` is not [`EXECUTOR_PROTOCOL_VERSION`].
    BadVersion(u32),
    /// A tag field holds no known code.
    UnknownCode(&'static str, u32),
    /// Unknown bits in a flags field.
    UnknownFlags(u32),
    /// A number is NaN or infinite, or a tolerance negative.
    BadNumber(&'static str),
    /// A length field is out of range or the text is not UTF-8.
    BadText,
}

impl core::fmt::Display for ExecWireError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ExecWireError::BadVersion(v) => write!(
                f,
                "executor protocol version {v}, expected {EXECUTOR_PROTOCOL_VERSION}"
            ),
            ExecWireError::UnknownCode(field, c) => write!(f, "unknown {field} code {c}"),
            ExecWireError::UnknownFlags(b) => write!(f, "unknown flag bits {b:#x}"),
            ExecWireError::BadNumber(field) => write!(f, "field `{field}` is not a valid number"),
            ExecWireError::BadText => write!(f, "text length out of range or not UTF-8"),
        }
    }
}

impl std::error::Error for ExecWireError {}

fn check_version(v: u32) -> Result<(), ExecWireError> {
    if v == EXECUTOR_PROTOCOL_VERSION {
        Ok(())
    } else {
        Err(ExecWireError::BadVersion(v))
    }
}

fn code<T>(field: &'static str, v: u32, f: impl Fn(u32) -> Option<T>) -> Result<T, ExecWireError> {
    f(v).ok_or(ExecWireError::UnknownCode(field, v))
}

impl ExecRequest {
    /// A request of `kind` with every other field zero (start: the current configuration).
    pub fn new(kind: RequestKind) -> ExecRequest {
        ExecRequest {
            version: EXECUTOR_PROTOCOL_VERSION,
            kind: kind as u32,
            ..ExecRequest::default()
        }
    }

    /// Checks a request received from another process and returns its kind.
    pub fn validate(&self) -> Result<RequestKind, ExecWireError> {
        check_version(self.version)?;
        let kind = code("request kind", self.kind, RequestKind::from_u32)?;
        if kind != RequestKind::Submit {
            return Ok(kind);
        }
        let start = code("start kind", self.start_kind, StartKind::from_u32)?;
        let goal = code("goal kind", self.goal_kind, GoalKind::from_u32)?;
        if self.flags & !request_flags::ALL != 0 {
            return Err(ExecWireError::UnknownFlags(
                self.flags & !request_flags::ALL,
            ));
        }
        let finite = |name: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(ExecWireError::BadNumber(name))
            }
        };
        let half_width = |name: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(ExecWireError::BadNumber(name))
            }
        };
        if start == StartKind::Observed {
            finite("observed_x", self.observed_x)?;
            finite("observed_y", self.observed_y)?;
            finite("observed_theta", self.observed_theta)?;
            half_width("observed_dx", self.observed_dx)?;
            half_width("observed_dy", self.observed_dy)?;
            half_width("observed_dtheta", self.observed_dtheta)?;
        }
        if goal != GoalKind::Config {
            finite("goal_x", self.goal_x)?;
            finite("goal_y", self.goal_y)?;
            finite("goal_theta", self.goal_theta)?;
            half_width("goal_dx", self.goal_dx)?;
            half_width("goal_dy", self.goal_dy)?;
            half_width("goal_dtheta", self.goal_dtheta)?;
        }
        Ok(kind)
    }
}

code_enum! {
    /// The answer to a request, the values of [`ExecReply::status`].
    ReplyStatus {
        /// Done: a Submit or Resume accepted (`goal_id` names it), a Cancel under way, a
        /// Status answered.
        Ok = 1 => "ok",
        /// A Submit or Resume while a goal runs: refused, not queued (`goal_id` is the
        /// running goal).
        Busy = 2 => "busy",
        /// A Cancel with no goal running.
        NotRunning = 3 => "not_running",
        /// A Resume with nothing to resume: the last goal succeeded, or there was none.
        NothingToResume = 4 => "nothing_to_resume",
        /// A Submit from the current configuration, which the executor does not know.
        StartUnknown = 5 => "start_unknown",
        /// The request is malformed (`text` says why).
        BadRequest = 6 => "bad_request",
        /// The executor is shutting down.
        ShuttingDown = 7 => "shutting_down",
    }
}

code_enum! {
    /// What the executor is doing, the values of [`ExecReply::state`].
    ExecState {
        /// Waiting for a goal.
        Idle = 1 => "idle",
        /// Asking the planner for the plan of a goal.
        Planning = 2 => "planning",
        /// Executing a plan.
        Running = 3 => "running",
        /// A cancel was asked and the run is stopping.
        Cancelling = 4 => "cancelling",
    }
}

code_enum! {
    /// How a goal ended (0 in a field: not ended, or no goal yet).
    Outcome {
        /// The object is at the goal.
        Succeeded = 1 => "succeeded",
        /// The run stopped on a fault ([`Reason`] says which).
        Failed = 2 => "failed",
        /// The run stopped on a Cancel.
        Cancelled = 3 => "cancelled",
    }
}

code_enum! {
    /// Why a goal failed (0 in a field: it did not).
    Reason {
        /// The planner found no plan, or could not be asked.
        Planner = 1 => "planner",
        /// A command was not acknowledged before its deadline, or the controller stopped
        /// reporting its state.
        ControllerTimeout = 2 => "controller_timeout",
        /// The controller refused a command.
        RejectedCommand = 3 => "rejected_command",
        /// After a step the object was not where the plan put it.
        PoseMismatch = 4 => "pose_mismatch",
        /// An emergency stop.
        EStop = 5 => "e_stop",
        /// The controller's state does not allow starting (or resuming) there.
        StartState = 6 => "start_state",
        /// The controller broke the protocol or its transport failed.
        ControllerError = 7 => "controller_error",
    }
}

/// Bits of [`ExecReply::flags`].
pub mod reply_flags {
    /// `configuration` is where the object is (the last configuration completed).
    pub const CONFIG_KNOWN: u32 = 1;
    /// The last goal can be resumed (it was cancelled or failed after a plan).
    pub const RESUMABLE: u32 = 2;
    /// The last goal stopped in the middle of a step (`step`, `phase`): the gripper is
    /// between `configuration` and the step's target.
    pub const INTERRUPTED: u32 = 4;
    /// The controller reported its state within the heartbeat timeout.
    pub const CONTROLLER_ALIVE: u32 = 8;
    /// `base_face`, `x`, `y`, `theta` hold the controller's reported object pose.
    pub const POSE_KNOWN: u32 = 16;
    /// Every defined bit.
    pub const ALL: u32 = CONFIG_KNOWN | RESUMABLE | INTERRUPTED | CONTROLLER_ALIVE | POSE_KNOWN;
}

/// The executor's answer to one request; for every kind it also carries the state.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-executor/ExecReply/v1")]
pub struct ExecReply {
    /// [`EXECUTOR_PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`ReplyStatus`].
    pub status: u32,
    /// The request's id.
    pub request_id: u64,
    /// The goal accepted (Submit, Resume), the running one (Busy, Cancel), else the
    /// running or last goal (0: none yet).
    pub goal_id: u64,
    /// One of [`ExecState`].
    pub state: u32,
    /// How the last goal ended, one of [`Outcome`] (0 while it runs or if none).
    pub outcome: u32,
    /// Why it failed, one of [`Reason`] (0 unless failed).
    pub reason: u32,
    /// Where the object is (with [`reply_flags::CONFIG_KNOWN`]), else [`NO_CONFIG`].
    pub configuration: u32,
    /// The step running, or where the last goal stopped (1-based; 0: none).
    pub step: u32,
    /// Steps of the plan (0: not planned yet).
    pub steps: u32,
    /// The phase running, or where the last goal stopped (1..=4; 0: none).
    pub phase: u32,
    /// Steps completed.
    pub completed_steps: u32,
    /// Bits of [`reply_flags`].
    pub flags: u32,
    /// Reported object pose: base face.
    pub base_face: u32,
    /// The command's number in the schedule (running, or where the goal stopped;
    /// `u32::MAX`: none).
    pub schedule_seq: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Reported object pose: x.
    pub x: f64,
    /// Reported object pose: y.
    pub y: f64,
    /// Reported object pose: θ.
    pub theta: f64,
    /// Reported jaw separation.
    pub jaw: f64,
    /// Bytes used in `text`.
    pub text_len: u32,
    /// Reserved, zero.
    pub reserved2: u32,
    /// UTF-8: why a request was refused, or the last goal's fault.
    pub text: [u8; REPLY_TEXT_LEN],
}

impl Default for ExecReply {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

/// Stores `s` in `buf`, cut at a character boundary; returns the length used.
fn put_text(buf: &mut [u8], s: &str) -> u32 {
    let mut n = s.len().min(buf.len());
    while !s.is_char_boundary(n) {
        n -= 1;
    }
    buf[..n].copy_from_slice(&s.as_bytes()[..n]);
    buf[n..].fill(0);
    n as u32
}

fn get_text(buf: &[u8], len: u32) -> Option<&str> {
    let n = len as usize;
    if n > buf.len() {
        return None;
    }
    core::str::from_utf8(&buf[..n]).ok()
}

/// A reply or progress message after validation: its codes as enums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decoded<K> {
    /// The status (reply) or kind (progress).
    pub kind: K,
    /// The state (reply) or, for a progress message, [`ExecState::Running`].
    pub state: ExecState,
    /// The outcome, if ended.
    pub outcome: Option<Outcome>,
    /// The reason, if failed.
    pub reason: Option<Reason>,
}

fn optional<T>(
    field: &'static str,
    v: u32,
    f: impl Fn(u32) -> Option<T>,
) -> Result<Option<T>, ExecWireError> {
    if v == 0 {
        Ok(None)
    } else {
        code(field, v, f).map(Some)
    }
}

impl ExecReply {
    /// Stores `s` in `text` (cut if it does not fit).
    pub fn set_text(&mut self, s: &str) {
        self.text_len = put_text(&mut self.text, s);
    }

    /// The text, if `text_len` is in range and the bytes are UTF-8.
    pub fn text(&self) -> Option<&str> {
        get_text(&self.text, self.text_len)
    }

    /// Checks a reply received from another process.
    pub fn validate(&self) -> Result<Decoded<ReplyStatus>, ExecWireError> {
        check_version(self.version)?;
        let kind = code("reply status", self.status, ReplyStatus::from_u32)?;
        let state = code("state", self.state, ExecState::from_u32)?;
        let outcome = optional("outcome", self.outcome, Outcome::from_u32)?;
        let reason = optional("reason", self.reason, Reason::from_u32)?;
        if self.flags & !reply_flags::ALL != 0 {
            return Err(ExecWireError::UnknownFlags(self.flags & !reply_flags::ALL));
        }
        if self.text().is_none() {
            return Err(ExecWireError::BadText);
        }
        Ok(Decoded {
            kind,
            state,
            outcome,
            reason,
        })
    }
}

code_enum! {
    /// What a progress message reports, the values of [`ExecProgress::kind`].
    ProgressKind {
        /// A goal was accepted (Submit or Resume).
        Accepted = 1 => "accepted",
        /// Its plan is known: `steps` steps from `from_config` to `to_config`; execution
        /// starts after `completed_steps`.
        Planned = 2 => "planned",
        /// The object was placed at `to_config` (simulated controllers only).
        Placed = 3 => "placed",
        /// Step `step` (`from_config` → `to_config`) starts.
        StepStarted = 4 => "step_started",
        /// A command was sent: `step`, `phase`, `schedule_seq`, `command_seq`.
        CommandSent = 5 => "command_sent",
        /// That command was acknowledged as done; the pose is the one reported with it.
        CommandDone = 6 => "command_done",
        /// Step `step` is complete; the pose is the one reported at its end.
        StepDone = 7 => "step_done",
        /// The goal ended: `outcome`, `reason`, and where (`step`, `phase`).
        Finished = 8 => "finished",
        /// The capture of the object lying on the plate by `to_config` starts (a plan from
        /// an observed pose; its commands are reported as step 0).
        CaptureStarted = 9 => "capture_started",
        /// The capture is done: the object is held at `to_config`'s pose (the pose is the
        /// one reported at its end).
        Captured = 10 => "captured",
    }
}

/// Bits of [`ExecProgress::flags`].
pub mod progress_flags {
    /// `base_face`, `x`, `y`, `theta` hold the controller's reported object pose.
    pub const POSE_KNOWN: u32 = 1;
    /// `text` describes a fault.
    pub const FAULT: u32 = 2;
    /// Every defined bit.
    pub const ALL: u32 = POSE_KNOWN | FAULT;
}

/// One progress message of the executor.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-executor/ExecProgress/v1")]
pub struct ExecProgress {
    /// [`EXECUTOR_PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`ProgressKind`].
    pub kind: u32,
    /// The goal.
    pub goal_id: u64,
    /// Numbers every message the executor publishes, 1, 2, 3, ... without gaps (a
    /// subscriber that sees a gap lost messages).
    pub msg_seq: u64,
    /// When it was published: nanoseconds since the Unix epoch (for latency measurement
    /// on one machine).
    pub sent_unix_ns: u64,
    /// Microseconds from the goal's request to this message.
    pub since_request_us: u64,
    /// The controller's seq of the command (session-wide; 0: none).
    pub command_seq: u64,
    /// Step (1-based; 0: none).
    pub step: u32,
    /// Steps of the plan (0: not planned yet).
    pub steps: u32,
    /// Phase (1..=4; 0: none).
    pub phase: u32,
    /// The command's number in the schedule (`u32::MAX`: none).
    pub schedule_seq: u32,
    /// Source configuration of the step or plan ([`NO_CONFIG`]: none).
    pub from_config: u32,
    /// Target configuration of the step or plan ([`NO_CONFIG`]: none).
    pub to_config: u32,
    /// Steps completed.
    pub completed_steps: u32,
    /// One of [`Outcome`] ([`ProgressKind::Finished`]; else 0).
    pub outcome: u32,
    /// One of [`Reason`] (failed; else 0).
    pub reason: u32,
    /// Bits of [`progress_flags`].
    pub flags: u32,
    /// Reported pose: base face.
    pub base_face: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Reported pose: x.
    pub x: f64,
    /// Reported pose: y.
    pub y: f64,
    /// Reported pose: θ.
    pub theta: f64,
    /// Reported jaw separation.
    pub jaw: f64,
    /// Bytes used in `text`.
    pub text_len: u32,
    /// Reserved, zero.
    pub reserved2: u32,
    /// UTF-8: the fault, if any.
    pub text: [u8; PROGRESS_TEXT_LEN],
}

impl Default for ExecProgress {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

impl ExecProgress {
    /// Stores `s` in `text` (cut if it does not fit).
    pub fn set_text(&mut self, s: &str) {
        self.text_len = put_text(&mut self.text, s);
    }

    /// The text, if `text_len` is in range and the bytes are UTF-8.
    pub fn text(&self) -> Option<&str> {
        get_text(&self.text, self.text_len)
    }

    /// Checks a message received from another process.
    pub fn validate(&self) -> Result<Decoded<ProgressKind>, ExecWireError> {
        check_version(self.version)?;
        let kind = code("progress kind", self.kind, ProgressKind::from_u32)?;
        let outcome = optional("outcome", self.outcome, Outcome::from_u32)?;
        let reason = optional("reason", self.reason, Reason::from_u32)?;
        if self.flags & !progress_flags::ALL != 0 {
            return Err(ExecWireError::UnknownFlags(
                self.flags & !progress_flags::ALL,
            ));
        }
        if self.text().is_none() {
            return Err(ExecWireError::BadText);
        }
        Ok(Decoded {
            kind,
            state: ExecState::Running,
            outcome,
            reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layouts_have_no_padding() {
        // Pod refuses padding; the sizes pin the wire format down.
        assert_eq!(core::mem::size_of::<ExecRequest>(), 144);
        assert_eq!(core::mem::size_of::<ExecReply>(), 112 + REPLY_TEXT_LEN);
        assert_eq!(
            core::mem::size_of::<ExecProgress>(),
            136 + PROGRESS_TEXT_LEN
        );
    }

    #[test]
    fn codes_round_trip_and_zero_is_none() {
        for k in RequestKind::ALL {
            assert_eq!(RequestKind::from_u32(*k as u32), Some(*k));
        }
        for o in Outcome::ALL {
            assert_eq!(Outcome::from_u32(*o as u32), Some(*o));
        }
        for r in Reason::ALL {
            assert_eq!(Reason::from_u32(*r as u32), Some(*r));
        }
        assert_eq!(Outcome::from_u32(0), None);
        assert_eq!(Reason::from_u32(0), None);
        assert_eq!(Reason::from_u32(Reason::ALL.len() as u32 + 1), None);
        for k in ProgressKind::ALL {
            assert_eq!(ProgressKind::from_u32(*k as u32), Some(*k));
        }
        assert_eq!(
            ProgressKind::from_u32(ProgressKind::ALL.len() as u32 + 1),
            None
        );
    }

    #[test]
    fn requests_are_checked_on_receipt() {
        let mut r = ExecRequest::new(RequestKind::Submit);
        assert_eq!(
            r.validate(),
            Err(ExecWireError::UnknownCode("goal kind", 0))
        );
        r.goal_kind = GoalKind::Config as u32;
        assert_eq!(r.validate(), Ok(RequestKind::Submit));
        r.start_kind = 3;
        assert_eq!(
            r.validate(),
            Err(ExecWireError::UnknownCode("start kind", 3))
        );
        r.start_kind = StartKind::Observed as u32;
        r.observed_dx = -1.0;
        assert_eq!(r.validate(), Err(ExecWireError::BadNumber("observed_dx")));
        r.observed_dx = 0.1;
        r.flags = 8;
        assert_eq!(r.validate(), Err(ExecWireError::UnknownFlags(8)));
        assert_eq!(
            ExecRequest::default().validate(),
            Err(ExecWireError::BadVersion(0))
        );
        // The goal and start of a Cancel are not looked at.
        assert_eq!(
            ExecRequest::new(RequestKind::Cancel).validate(),
            Ok(RequestKind::Cancel)
        );
    }

    #[test]
    fn replies_and_progress_are_checked_on_receipt() {
        let mut r = ExecReply {
            version: EXECUTOR_PROTOCOL_VERSION,
            status: ReplyStatus::Ok as u32,
            state: ExecState::Idle as u32,
            ..ExecReply::default()
        };
        assert!(r.validate().is_ok());
        r.outcome = 9;
        assert_eq!(r.validate(), Err(ExecWireError::UnknownCode("outcome", 9)));
        r.outcome = Outcome::Failed as u32;
        r.reason = Reason::EStop as u32;
        let d = r.validate().expect("valid");
        assert_eq!(
            (d.outcome, d.reason),
            (Some(Outcome::Failed), Some(Reason::EStop))
        );
        r.text_len = REPLY_TEXT_LEN as u32 + 1;
        assert_eq!(r.validate(), Err(ExecWireError::BadText));
        r.set_text(&"é".repeat(300));
        assert!(r.text().is_some_and(|t| t.len() <= REPLY_TEXT_LEN));

        let mut p = ExecProgress {
            version: EXECUTOR_PROTOCOL_VERSION,
            kind: ProgressKind::CommandSent as u32,
            ..ExecProgress::default()
        };
        assert!(p.validate().is_ok());
        p.flags = 64;
        assert_eq!(p.validate(), Err(ExecWireError::UnknownFlags(64)));
    }
}
