//! The request: one fixed-size struct for every kind, and its validation.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use super::{Status, PROTOCOL_VERSION};

/// Request kinds, the values of [`WireRequest::kind`].
///
/// Zero is deliberately not a kind, so that a zeroed (never written) request is refused.
pub mod kind {
    /// A shortest plan (or a robust one) from a configuration or an observed pose box to a
    /// configuration, the configuration nearest a pose, or any configuration in a region.
    pub const PLAN: u32 = 1;
    /// The full configuration of one id.
    pub const DESCRIBE: u32 = 2;
    /// The configuration nearest to a pose.
    pub const LOCATE: u32 = 3;
    /// Graph hash, sizes, server version and graph path.
    pub const INFO: u32 = 4;
    /// Control: reopen the graph file and swap it in.
    pub const RELOAD: u32 = 5;
    /// Every configuration that captures an observed pose box, widest margin first.
    pub const CAPTURE: u32 = 6;
}

/// Start kinds, the values of [`WireRequest::start_kind`].
pub mod start_kind {
    /// The start is a configuration id ([`super::WireRequest::start`]).
    pub const ID: u32 = 0;
    /// The start is the observed pose box (the `observed_*` fields): the plan begins with
    /// the capture of a configuration that captures the box.
    pub const POSE: u32 = 1;
}

/// Goal kinds, the values of [`WireRequest::goal_kind`].
pub mod goal_kind {
    /// The goal is a configuration id ([`super::WireRequest::goal`]).
    pub const ID: u32 = 0;
    /// The goal is the configuration nearest to the goal pose (the `goal_*` pose fields;
    /// the tolerances must be zero).
    pub const POSE: u32 = 1;
    /// The goal is any configuration whose pose lies within the tolerances of the goal
    /// pose: the plan ends at the first reached.
    pub const REGION: u32 = 2;
}

/// Bits of [`WireRequest::flags`].
pub mod flags {
    /// Plan: among the plans with the fewest steps, one whose robustness (least margin) is
    /// the largest.
    pub const ROBUST: u32 = 1;
    /// Every bit with a meaning; the others must be zero.
    pub const ALL: u32 = ROBUST;
}

/// A request as it travels in shared memory.
///
/// One struct for every kind keeps the service to a single fixed-size type. Fields a kind
/// does not use must be zero (bitwise, for floats), so that a client writing the wrong
/// field is told so instead of being silently ignored. Lengths are in the mesh's units
/// (millimetres for the shipped files), angles in radians.
///
/// | kind     | fields used                                                                   |
/// |----------|-------------------------------------------------------------------------------|
/// | Plan     | `start_kind` and `start` (id) or the `observed_*` box; `goal_kind` and `goal` (id) or the `goal_*` pose (and tolerances for a region); `max_steps`, `offset`, `flags` |
/// | Describe | `start` (the id)                                                              |
/// | Locate   | the `observed_*` pose (its uncertainties zero)                                |
/// | Capture  | the `observed_*` box, `offset`                                                |
/// | Info     | none                                                                          |
/// | Reload   | none                                                                          |
///
/// `echo_len` is only read by the echo baseline service (how many steps to send back); the
/// planner requires it to be zero.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("planner-ipc/WireRequest/v2")]
pub struct WireRequest {
    /// Must be [`PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`kind`].
    pub kind: u32,
    /// Chosen by the client, echoed in the reply.
    pub request_id: u64,
    /// Plan from an id: the start configuration. Describe: the id.
    pub start: u32,
    /// Plan: one of [`start_kind`].
    pub start_kind: u32,
    /// Plan to an id: the goal configuration.
    pub goal: u32,
    /// Plan: one of [`goal_kind`].
    pub goal_kind: u32,
    /// Plan: the largest acceptable number of steps, at least 1 (`u32::MAX`: no limit).
    pub max_steps: u32,
    /// Plan, Capture: index of the first configuration wanted (0, or where the previous
    /// part of a long answer ended).
    pub offset: u32,
    /// Plan: bits of [`flags`].
    pub flags: u32,
    /// Echo baseline only: number of steps in the echoed reply.
    pub echo_len: u32,
    /// Observed pose: the face resting on the bottom plate.
    pub observed_base_face: u32,
    /// Goal pose: the face resting on the bottom plate.
    pub goal_base_face: u32,
    /// Observed pose: gripper x of the base face's centroid.
    pub observed_x: f64,
    /// Observed pose: gripper y of the base face's centroid.
    pub observed_y: f64,
    /// Observed pose: angle θ of the base face's first edge.
    pub observed_theta: f64,
    /// Observed pose: uncertainty in x, `>= 0` (the box is `x ± dx`).
    pub observed_dx: f64,
    /// Observed pose: uncertainty in y, `>= 0`.
    pub observed_dy: f64,
    /// Observed pose: uncertainty in θ, `0 <= dθ <= π`.
    pub observed_dtheta: f64,
    /// Goal pose: gripper x of the base face's centroid.
    pub goal_x: f64,
    /// Goal pose: gripper y of the base face's centroid.
    pub goal_y: f64,
    /// Goal pose: angle θ of the base face's first edge.
    pub goal_theta: f64,
    /// Goal region: tolerance in x, `>= 0`.
    pub goal_dx: f64,
    /// Goal region: tolerance in y, `>= 0`.
    pub goal_dy: f64,
    /// Goal region: tolerance in θ, `0 <= dθ <= π`.
    pub goal_dtheta: f64,
}

// The size `docs/api.md` quotes; a change is a protocol change (`PROTOCOL_VERSION`).
const _: () = assert!(core::mem::size_of::<WireRequest>() == 152);

/// A pose within one base face, as in `model.md`: (x, y) of the base face's centroid and
/// the angle θ of its first edge.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// Gripper x of the base face's centroid.
    pub x: f64,
    /// Gripper y of the base face's centroid.
    pub y: f64,
    /// Angle of the base face's first edge, counter-clockwise from the gripper's x axis.
    pub theta: f64,
}

/// A pose with its uncertainty: every pose with `|x' − x| <= dx`, `|y' − y| <= dy`,
/// `|θ' − θ| <= dθ` on the same base face (`model.md`, "Capture and robustness"). As a
/// goal, the same box is a tolerance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseBox {
    /// The centre.
    pub pose: Pose,
    /// Half-width in x.
    pub dx: f64,
    /// Half-width in y.
    pub dy: f64,
    /// Half-width in θ.
    pub dtheta: f64,
}

impl PoseBox {
    /// The box of one pose (no uncertainty).
    pub fn exact(pose: Pose) -> PoseBox {
        PoseBox {
            pose,
            dx: 0.0,
            dy: 0.0,
            dtheta: 0.0,
        }
    }
}

/// Where a plan starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Start {
    /// A configuration id.
    Config(u32),
    /// An observed pose box: the plan begins with the capture.
    Observed(PoseBox),
}

/// Where a plan ends.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// A configuration id.
    Config(u32),
    /// The configuration nearest to a pose.
    Pose(Pose),
    /// Any configuration whose pose lies in the region.
    Region(PoseBox),
}

/// A request after validation: what the server acts on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Request {
    /// A plan of at most `max_steps` steps (>= 1).
    Plan {
        /// Start.
        start: Start,
        /// Goal.
        goal: Goal,
        /// Largest acceptable number of steps, at least 1.
        max_steps: u32,
        /// Index of the first configuration wanted in the reply (0 for a new question).
        offset: u32,
        /// Among the plans with the fewest steps, the most robust.
        robust: bool,
    },
    /// The configuration with this id.
    Describe {
        /// Configuration id.
        id: u32,
    },
    /// The configuration nearest to a pose.
    Locate {
        /// The pose.
        pose: Pose,
    },
    /// The configurations that capture an observed box.
    Capture {
        /// The box.
        observed: PoseBox,
        /// Index of the first capture wanted in the reply.
        offset: u32,
    },
    /// Graph and server facts.
    Info,
    /// Reopen the graph file.
    Reload,
}

/// A request field, named in a [`Status::BadField`] reply's `detail`.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    /// [`WireRequest::start`].
    Start = 1,
    /// [`WireRequest::start_kind`].
    StartKind = 2,
    /// [`WireRequest::goal`].
    Goal = 3,
    /// [`WireRequest::goal_kind`].
    GoalKind = 4,
    /// [`WireRequest::max_steps`].
    MaxSteps = 5,
    /// [`WireRequest::offset`].
    Offset = 6,
    /// [`WireRequest::flags`].
    Flags = 7,
    /// [`WireRequest::echo_len`].
    EchoLen = 8,
    /// [`WireRequest::observed_base_face`].
    ObservedBaseFace = 9,
    /// [`WireRequest::observed_x`].
    ObservedX = 10,
    /// [`WireRequest::observed_y`].
    ObservedY = 11,
    /// [`WireRequest::observed_theta`].
    ObservedTheta = 12,
    /// [`WireRequest::observed_dx`].
    ObservedDx = 13,
    /// [`WireRequest::observed_dy`].
    ObservedDy = 14,
    /// [`WireRequest::observed_dtheta`].
    ObservedDtheta = 15,
    /// [`WireRequest::goal_base_face`].
    GoalBaseFace = 16,
    /// [`WireRequest::goal_x`].
    GoalX = 17,
    /// [`WireRequest::goal_y`].
    GoalY = 18,
    /// [`WireRequest::goal_theta`].
    GoalTheta = 19,
    /// [`WireRequest::goal_dx`].
    GoalDx = 20,
    /// [`WireRequest::goal_dy`].
    GoalDy = 21,
    /// [`WireRequest::goal_dtheta`].
    GoalDtheta = 22,
}

impl Field {
    /// Every field, in code order.
    pub const ALL: [Field; 22] = [
        Field::Start,
        Field::StartKind,
        Field::Goal,
        Field::GoalKind,
        Field::MaxSteps,
        Field::Offset,
        Field::Flags,
        Field::EchoLen,
        Field::ObservedBaseFace,
        Field::ObservedX,
        Field::ObservedY,
        Field::ObservedTheta,
        Field::ObservedDx,
        Field::ObservedDy,
        Field::ObservedDtheta,
        Field::GoalBaseFace,
        Field::GoalX,
        Field::GoalY,
        Field::GoalTheta,
        Field::GoalDx,
        Field::GoalDy,
        Field::GoalDtheta,
    ];

    /// The field with this code, if any (the code comes from another process).
    pub fn from_u32(code: u32) -> Option<Field> {
        Field::ALL.iter().copied().find(|f| *f as u32 == code)
    }

    /// The field's name in [`WireRequest`].
    pub fn name(self) -> &'static str {
        match self {
            Field::Start => "start",
            Field::StartKind => "start_kind",
            Field::Goal => "goal",
            Field::GoalKind => "goal_kind",
            Field::MaxSteps => "max_steps",
            Field::Offset => "offset",
            Field::Flags => "flags",
            Field::EchoLen => "echo_len",
            Field::ObservedBaseFace => "observed_base_face",
            Field::ObservedX => "observed_x",
            Field::ObservedY => "observed_y",
            Field::ObservedTheta => "observed_theta",
            Field::ObservedDx => "observed_dx",
            Field::ObservedDy => "observed_dy",
            Field::ObservedDtheta => "observed_dtheta",
            Field::GoalBaseFace => "goal_base_face",
            Field::GoalX => "goal_x",
            Field::GoalY => "goal_y",
            Field::GoalTheta => "goal_theta",
            Field::GoalDx => "goal_dx",
            Field::GoalDy => "goal_dy",
            Field::GoalDtheta => "goal_dtheta",
        }
    }

    /// The field's bits in `w` (floats as their bit pattern): zero exactly when unused.
    fn bits(self, w: &WireRequest) -> u64 {
        match self {
            Field::Start => w.start.into(),
            Field::StartKind => w.start_kind.into(),
            Field::Goal => w.goal.into(),
            Field::GoalKind => w.goal_kind.into(),
            Field::MaxSteps => w.max_steps.into(),
            Field::Offset => w.offset.into(),
            Field::Flags => w.flags.into(),
            Field::EchoLen => w.echo_len.into(),
            Field::ObservedBaseFace => w.observed_base_face.into(),
            Field::ObservedX => w.observed_x.to_bits(),
            Field::ObservedY => w.observed_y.to_bits(),
            Field::ObservedTheta => w.observed_theta.to_bits(),
            Field::ObservedDx => w.observed_dx.to_bits(),
            Field::ObservedDy => w.observed_dy.to_bits(),
            Field::ObservedDtheta => w.observed_dtheta.to_bits(),
            Field::GoalBaseFace => w.goal_base_face.into(),
            Field::GoalX => w.goal_x.to_bits(),
            Field::GoalY => w.goal_y.to_bits(),
            Field::GoalTheta => w.goal_theta.to_bits(),
            Field::GoalDx => w.goal_dx.to_bits(),
            Field::GoalDy => w.goal_dy.to_bits(),
            Field::GoalDtheta => w.goal_dtheta.to_bits(),
        }
    }
}

/// The observed pose's fields, and the goal pose's.
const OBSERVED_POSE: [Field; 4] = [
    Field::ObservedBaseFace,
    Field::ObservedX,
    Field::ObservedY,
    Field::ObservedTheta,
];
const OBSERVED_BOX: [Field; 7] = [
    Field::ObservedBaseFace,
    Field::ObservedX,
    Field::ObservedY,
    Field::ObservedTheta,
    Field::ObservedDx,
    Field::ObservedDy,
    Field::ObservedDtheta,
];
const GOAL_POSE: [Field; 4] = [
    Field::GoalBaseFace,
    Field::GoalX,
    Field::GoalY,
    Field::GoalTheta,
];
const GOAL_BOX: [Field; 7] = [
    Field::GoalBaseFace,
    Field::GoalX,
    Field::GoalY,
    Field::GoalTheta,
    Field::GoalDx,
    Field::GoalDy,
    Field::GoalDtheta,
];

/// Why a received request was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// `kind` is not one of [`kind`].
    UnknownKind(u32),
    /// `version` is not [`PROTOCOL_VERSION`].
    BadVersion(u32),
    /// A field is invalid: unused but not zero, a tag out of range, a number not finite
    /// or out of its range.
    BadField(Field),
    /// A plan with a step limit of 0.
    StepLimitZero,
}

impl DecodeError {
    /// The reply status for this error.
    pub fn status(self) -> Status {
        match self {
            DecodeError::UnknownKind(_) => Status::UnknownKind,
            DecodeError::BadVersion(_) => Status::BadVersion,
            DecodeError::BadField(_) => Status::BadField,
            DecodeError::StepLimitZero => Status::StepLimitZero,
        }
    }

    /// The reply detail for this error (see [`Status`]).
    pub fn detail(self) -> u32 {
        match self {
            DecodeError::UnknownKind(k) => k,
            DecodeError::BadVersion(v) => v,
            DecodeError::BadField(f) => f as u32,
            DecodeError::StepLimitZero => 0,
        }
    }
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::UnknownKind(k) => write!(f, "unknown request kind {k}"),
            DecodeError::BadVersion(v) => {
                write!(f, "protocol version {v}, expected {PROTOCOL_VERSION}")
            }
            DecodeError::BadField(field) => write!(f, "invalid field `{}`", field.name()),
            DecodeError::StepLimitZero => write!(f, "step limit 0 (must be at least 1)"),
        }
    }
}

impl std::error::Error for DecodeError {}

impl WireRequest {
    fn blank(kind: u32, request_id: u64) -> WireRequest {
        WireRequest {
            version: PROTOCOL_VERSION,
            kind,
            request_id,
            ..WireRequest::default()
        }
    }

    fn set_observed(&mut self, b: &PoseBox) {
        self.observed_base_face = b.pose.base_face;
        self.observed_x = b.pose.x;
        self.observed_y = b.pose.y;
        self.observed_theta = b.pose.theta;
        self.observed_dx = b.dx;
        self.observed_dy = b.dy;
        self.observed_dtheta = b.dtheta;
    }

    fn set_goal(&mut self, b: &PoseBox) {
        self.goal_base_face = b.pose.base_face;
        self.goal_x = b.pose.x;
        self.goal_y = b.pose.y;
        self.goal_theta = b.pose.theta;
        self.goal_dx = b.dx;
        self.goal_dy = b.dy;
        self.goal_dtheta = b.dtheta;
    }

    /// The wire form of `request`.
    pub fn encode(request: &Request, request_id: u64) -> WireRequest {
        match *request {
            Request::Plan {
                start,
                goal,
                max_steps,
                offset,
                robust,
            } => {
                let mut w = WireRequest::blank(kind::PLAN, request_id);
                w.max_steps = max_steps;
                w.offset = offset;
                w.flags = if robust { flags::ROBUST } else { 0 };
                match start {
                    Start::Config(id) => {
                        w.start_kind = start_kind::ID;
                        w.start = id;
                    }
                    Start::Observed(b) => {
                        w.start_kind = start_kind::POSE;
                        w.set_observed(&b);
                    }
                }
                match goal {
                    Goal::Config(id) => {
                        w.goal_kind = goal_kind::ID;
                        w.goal = id;
                    }
                    Goal::Pose(p) => {
                        w.goal_kind = goal_kind::POSE;
                        w.set_goal(&PoseBox::exact(p));
                    }
                    Goal::Region(b) => {
                        w.goal_kind = goal_kind::REGION;
                        w.set_goal(&b);
                    }
                }
                w
            }
            Request::Describe { id } => {
                let mut w = WireRequest::blank(kind::DESCRIBE, request_id);
                w.start = id;
                w
            }
            Request::Locate { pose } => {
                let mut w = WireRequest::blank(kind::LOCATE, request_id);
                w.set_observed(&PoseBox::exact(pose));
                w
            }
            Request::Capture { observed, offset } => {
                let mut w = WireRequest::blank(kind::CAPTURE, request_id);
                w.set_observed(&observed);
                w.offset = offset;
                w
            }
            Request::Info => WireRequest::blank(kind::INFO, request_id),
            Request::Reload => WireRequest::blank(kind::RELOAD, request_id),
        }
    }

    /// The fields `kind` (with its tags) may use; the others must be zero.
    pub(super) fn used(&self) -> Vec<Field> {
        let mut used = Vec::new();
        match self.kind {
            kind::PLAN => {
                used.extend([Field::StartKind, Field::GoalKind, Field::MaxSteps]);
                used.extend([Field::Offset, Field::Flags]);
                match self.start_kind {
                    start_kind::ID => used.push(Field::Start),
                    _ => used.extend(OBSERVED_BOX),
                }
                match self.goal_kind {
                    goal_kind::ID => used.push(Field::Goal),
                    goal_kind::POSE => used.extend(GOAL_POSE),
                    _ => used.extend(GOAL_BOX),
                }
            }
            kind::DESCRIBE => used.push(Field::Start),
            kind::LOCATE => used.extend(OBSERVED_POSE),
            kind::CAPTURE => {
                used.extend(OBSERVED_BOX);
                used.push(Field::Offset);
            }
            _ => {}
        }
        used
    }

    fn observed(&self) -> Result<PoseBox, DecodeError> {
        Ok(PoseBox {
            pose: Pose {
                base_face: self.observed_base_face,
                x: finite(self.observed_x, Field::ObservedX)?,
                y: finite(self.observed_y, Field::ObservedY)?,
                theta: finite(self.observed_theta, Field::ObservedTheta)?,
            },
            dx: half_width(self.observed_dx, Field::ObservedDx)?,
            dy: half_width(self.observed_dy, Field::ObservedDy)?,
            dtheta: angle_half_width(self.observed_dtheta, Field::ObservedDtheta)?,
        })
    }

    fn goal_box(&self) -> Result<PoseBox, DecodeError> {
        Ok(PoseBox {
            pose: Pose {
                base_face: self.goal_base_face,
                x: finite(self.goal_x, Field::GoalX)?,
                y: finite(self.goal_y, Field::GoalY)?,
                theta: finite(self.goal_theta, Field::GoalTheta)?,
            },
            dx: half_width(self.goal_dx, Field::GoalDx)?,
            dy: half_width(self.goal_dy, Field::GoalDy)?,
            dtheta: angle_half_width(self.goal_dtheta, Field::GoalDtheta)?,
        })
    }

    /// Checks a request received from another process and returns what it asks.
    pub fn decode(&self) -> Result<Request, DecodeError> {
        // Version first: a peer speaking another version may mean something else by `kind`.
        if self.version != PROTOCOL_VERSION {
            return Err(DecodeError::BadVersion(self.version));
        }
        if !(kind::PLAN..=kind::CAPTURE).contains(&self.kind) {
            return Err(DecodeError::UnknownKind(self.kind));
        }
        if self.kind == kind::PLAN {
            if self.start_kind > start_kind::POSE {
                return Err(DecodeError::BadField(Field::StartKind));
            }
            if self.goal_kind > goal_kind::REGION {
                return Err(DecodeError::BadField(Field::GoalKind));
            }
            if self.flags & !flags::ALL != 0 {
                return Err(DecodeError::BadField(Field::Flags));
            }
        }
        let used = self.used();
        if let Some(f) = Field::ALL
            .iter()
            .find(|f| !used.contains(f) && f.bits(self) != 0)
        {
            return Err(DecodeError::BadField(*f));
        }
        Ok(match self.kind {
            kind::PLAN => {
                if self.max_steps == 0 {
                    return Err(DecodeError::StepLimitZero);
                }
                let start = match self.start_kind {
                    start_kind::ID => Start::Config(self.start),
                    _ => Start::Observed(self.observed()?),
                };
                let goal = match self.goal_kind {
                    goal_kind::ID => Goal::Config(self.goal),
                    goal_kind::POSE => Goal::Pose(self.goal_box()?.pose),
                    _ => Goal::Region(self.goal_box()?),
                };
                Request::Plan {
                    start,
                    goal,
                    max_steps: self.max_steps,
                    offset: self.offset,
                    robust: self.flags & flags::ROBUST != 0,
                }
            }
            kind::DESCRIBE => Request::Describe { id: self.start },
            kind::LOCATE => Request::Locate {
                pose: self.observed()?.pose,
            },
            kind::CAPTURE => Request::Capture {
                observed: self.observed()?,
                offset: self.offset,
            },
            kind::INFO => Request::Info,
            _ => Request::Reload,
        })
    }
}

fn finite(v: f64, field: Field) -> Result<f64, DecodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DecodeError::BadField(field))
    }
}

fn half_width(v: f64, field: Field) -> Result<f64, DecodeError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(DecodeError::BadField(field))
    }
}

fn angle_half_width(v: f64, field: Field) -> Result<f64, DecodeError> {
    if v.is_finite() && (0.0..=std::f64::consts::PI).contains(&v) {
        Ok(v)
    } else {
        Err(DecodeError::BadField(field))
    }
}
