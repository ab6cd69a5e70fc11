//! Exit statuses and the failures that choose them.

use std::fmt;

/// What an exit status says (its value is the status).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Exit {
    /// The command did what it was asked.
    Success = 0,
    /// A valid question with no plan: unreachable goal, step limit exceeded, no capture.
    NoPlan = 1,
    /// A bad request or input: usage, unknown id, missing or invalid file, refused value.
    BadInput = 2,
    /// The service cannot be reached: no server, timeout, connection lost.
    Unreachable = 3,
}

impl Exit {
    /// The process exit status.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// A command's failure: what to say (once) and which status to exit with.
#[derive(Debug)]
pub struct Failure {
    /// The exit status.
    pub exit: Exit,
    /// The status name of the JSON error document (`docs/api.md`).
    pub status: &'static str,
    /// The message, its causes joined on one line.
    pub message: String,
}

impl Failure {
    /// A failure of class `exit` with status name `status`; `message` is printed as is.
    pub fn new(exit: Exit, status: &'static str, message: impl fmt::Display) -> Failure {
        Failure {
            exit,
            status,
            message: message.to_string(),
        }
    }

    /// A bad request or input (status `bad_input`).
    pub fn bad_input(message: impl fmt::Display) -> Failure {
        Failure::new(Exit::BadInput, "bad_input", message)
    }
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Failure {}

/// The failure that `err` (or one of its causes) stands for: the planner's own errors and
/// the service's replies keep their status and class; anything else is a bad input.
/// `message` is what is printed (the whole cause chain on one line).
pub fn classify(err: &(dyn std::error::Error + 'static), message: String) -> Failure {
    use planner_server::client::ClientError;
    let mut cause: Option<&(dyn std::error::Error + 'static)> = Some(err);
    while let Some(e) = cause {
        if let Some(f) = e.downcast_ref::<Failure>() {
            return Failure::new(f.exit, f.status, message);
        }
        if let Some(c) = e.downcast_ref::<ClientError>() {
            let (exit, status) = match c {
                ClientError::Rejected(r) => (exit_of(r.status), r.status.name()),
                ClientError::ServiceName(_) => (Exit::BadInput, "bad_input"),
                ClientError::NoServer { .. } => (Exit::Unreachable, "no_server"),
                ClientError::Timeout { .. } => (Exit::Unreachable, "timeout"),
                ClientError::Dropped { .. }
                | ClientError::Ipc { .. }
                | ClientError::Setup { .. } => (Exit::Unreachable, "connection_lost"),
                ClientError::BadReply(_) => (Exit::Unreachable, "bad_reply"),
            };
            return Failure::new(exit, status, message);
        }
        if let Some(p) = e.downcast_ref::<planner_core::search::PlanError>() {
            let s = p.status();
            return Failure::new(exit_of(s), s.name(), message);
        }
        if let Some(q) = e.downcast_ref::<planner_core::query::QueryError>() {
            let s = q.status();
            return Failure::new(exit_of(s), s.name(), message);
        }
        cause = e.source();
    }
    Failure::bad_input(message)
}

/// The class of a planner status: no plan for a valid question, a bad request, or a
/// service that could not answer.
pub fn exit_of(status: schemas::ipc::Status) -> Exit {
    use schemas::ipc::Status;
    match status {
        Status::Ok => Exit::Success,
        Status::UnreachableOtherBaseFace
        | Status::UnreachableOtherComponent
        | Status::NotReachable
        | Status::StepLimitExceeded
        | Status::NoConfigNearPose
        | Status::NoCapture
        | Status::NoConfigInRegion => Exit::NoPlan,
        Status::UnknownKind
        | Status::BadVersion
        | Status::BadField
        | Status::UnknownConfig
        | Status::StepLimitZero
        | Status::ReloadFailed => Exit::BadInput,
        Status::Internal => Exit::Unreachable,
    }
}
