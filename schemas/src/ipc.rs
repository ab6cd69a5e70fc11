//! Messages of the planner service: one fixed-size request, and a reply made of a fixed
//! header (an iceoryx2 user header) and a slice of [`PlanStep`]s.
//!
//! Everything that crosses the process boundary is plain `#[repr(C)]` data made of
//! integers and floats, so every bit pattern is a valid value and a peer cannot cause
//! undefined behaviour by sending garbage. Tags and flags are `u32`s, checked on receipt by
//! [`WireRequest::decode`] (requests) and [`Status::from_u32`] (replies): never transmuted
//! into enums or bools.
//!
//! The service is `request_response::<WireRequest, [PlanStep]>()` with
//! `response_user_header::<ReplyHeader>()`. A plan of n steps is answered whole, as the
//! n + 1 configurations s0..sn, in parts of at most [`MAX_REPLY_CONFIGS`]: a reply says
//! how many configurations the whole answer has ([`ReplyHeader::total`]) and where its
//! slice starts ([`ReplyHeader::offset`]); the client asks for the rest by repeating the
//! request with [`WireRequest::offset`] set. Nothing is ever cut silently. (Reply slices
//! have a fixed capacity because iceoryx2's growable segments make every client
//! connection cost hundreds of megabytes of bookkeeping, and its teardown a stall of the
//! whole server; see `planner-server/src/transport.rs`.)
//!
//! The `type_name`s carry [`PROTOCOL_VERSION`]: a process built against another layout
//! cannot even open the service (iceoryx2 compares type names, sizes and alignments), and a
//! request with another `version` field gets a [`Status::BadVersion`] reply.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Version of the wire protocol; bumped whenever a layout or a meaning changes.
pub const PROTOCOL_VERSION: u32 = 2;

/// Most configurations in one reply; longer answers come in several parts.
pub const MAX_REPLY_CONFIGS: usize = 256;

/// Capacity of [`ReplyHeader::text`] (graph path in an Info reply, reason of a failed reload).
pub const REPLY_TEXT_LEN: usize = 512;

/// Request kinds, the values of [`WireRequest::kind`].
///
/// Zero is deliberately not a kind, so that a zeroed (never written) request is refused.
pub mod kind {
    /// Shortest plan from a configuration to a configuration or a pose.
    pub const PLAN: u32 = 1;
    /// The full configuration of one id.
    pub const DESCRIBE: u32 = 2;
    /// The configuration nearest to a pose.
    pub const LOCATE: u32 = 3;
    /// Graph hash, sizes, server version and graph path.
    pub const INFO: u32 = 4;
    /// Control: reopen the graph file and swap it in.
    pub const RELOAD: u32 = 5;
}

/// Goal kinds, the values of [`WireRequest::goal_kind`].
pub mod goal_kind {
    /// The goal is a configuration id ([`super::WireRequest::goal`]).
    pub const ID: u32 = 0;
    /// The goal is the configuration nearest to the pose in the request's pose fields.
    pub const POSE: u32 = 1;
}

/// A request as it travels in shared memory.
///
/// One struct for every kind keeps the service to a single fixed-size type; fields a kind
/// does not use must be zero (bitwise, for floats), so that a client writing the wrong
/// field is told so instead of being silently ignored.
///
/// | kind     | fields used                                                          |
/// |----------|----------------------------------------------------------------------|
/// | Plan     | `start`, `goal_kind`, `goal` (id goal) or the pose fields, `max_steps`, `offset` |
/// | Describe | `start` (the id)                                                      |
/// | Locate   | the pose fields                                                       |
/// | Info     | none                                                                  |
/// | Reload   | none                                                                  |
///
/// `echo_len` is only read by the echo baseline service (how many steps to send back); the
/// planner requires it to be zero, and `reserved` to be zero always.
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
    /// Plan: start configuration id. Describe: the id.
    pub start: u32,
    /// Plan: one of [`goal_kind`].
    pub goal_kind: u32,
    /// Plan with an id goal: the goal configuration id.
    pub goal: u32,
    /// Plan: the largest acceptable number of steps, at least 1 (`u32::MAX`: no limit).
    pub max_steps: u32,
    /// Pose (Plan with a pose goal, Locate): the base face.
    pub base_face: u32,
    /// Echo baseline only: number of steps in the echoed reply.
    pub echo_len: u32,
    /// Plan: index of the first configuration wanted (0, or where the previous part of a
    /// long answer ended).
    pub offset: u32,
    /// Must be zero (keeps the struct free of padding, room for a later field).
    pub reserved: u32,
    /// Pose: gripper x of the base face's centroid.
    pub x: f64,
    /// Pose: gripper y of the base face's centroid.
    pub y: f64,
    /// Pose: orientation θ of the base face's first edge (radians).
    pub theta: f64,
}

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

/// The goal of a plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Goal {
    /// A configuration id.
    Config(u32),
    /// The configuration nearest to a pose.
    Pose(Pose),
}

/// A request after validation: what the server acts on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Request {
    /// Shortest plan from `start` to `goal` of at most `max_steps` steps (>= 1).
    Plan {
        /// Start configuration id.
        start: u32,
        /// Goal.
        goal: Goal,
        /// Largest acceptable number of steps, at least 1.
        max_steps: u32,
        /// Index of the first configuration wanted in the reply (0 for a new question).
        offset: u32,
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
    /// [`WireRequest::goal_kind`].
    GoalKind = 2,
    /// [`WireRequest::goal`].
    Goal = 3,
    /// [`WireRequest::max_steps`].
    MaxSteps = 4,
    /// [`WireRequest::base_face`].
    BaseFace = 5,
    /// [`WireRequest::x`].
    X = 6,
    /// [`WireRequest::y`].
    Y = 7,
    /// [`WireRequest::theta`].
    Theta = 8,
    /// [`WireRequest::echo_len`].
    EchoLen = 9,
    /// [`WireRequest::offset`].
    Offset = 10,
    /// [`WireRequest::reserved`].
    Reserved = 11,
}

impl Field {
    /// The field with this code, if any (the code comes from another process).
    pub fn from_u32(code: u32) -> Option<Field> {
        Some(match code {
            1 => Field::Start,
            2 => Field::GoalKind,
            3 => Field::Goal,
            4 => Field::MaxSteps,
            5 => Field::BaseFace,
            6 => Field::X,
            7 => Field::Y,
            8 => Field::Theta,
            9 => Field::EchoLen,
            10 => Field::Offset,
            11 => Field::Reserved,
            _ => return None,
        })
    }

    /// The field's name in [`WireRequest`].
    pub fn name(self) -> &'static str {
        match self {
            Field::Start => "start",
            Field::GoalKind => "goal_kind",
            Field::Goal => "goal",
            Field::MaxSteps => "max_steps",
            Field::BaseFace => "base_face",
            Field::X => "x",
            Field::Y => "y",
            Field::Theta => "theta",
            Field::EchoLen => "echo_len",
            Field::Offset => "offset",
            Field::Reserved => "reserved",
        }
    }
}

/// Why a received [`WireRequest`] was refused before reaching the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// `kind` is not one of [`kind`].
    UnknownKind(u32),
    /// `version` is not [`PROTOCOL_VERSION`].
    BadVersion(u32),
    /// A field holds a value that is invalid for the kind (non-finite, out of range, or
    /// non-zero where the kind does not use it).
    BadField(Field),
    /// A plan with `max_steps == 0`: zero is not a usable limit (no limit is `u32::MAX`).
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

    /// The reply's `detail` for this error: the offending value or field code.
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

/// Zero for floats means the bit pattern, so that -0.0 or a NaN in an unused field is
/// caught as well.
fn unused_f64(v: f64, field: Field) -> Result<(), DecodeError> {
    if v.to_bits() == 0 {
        Ok(())
    } else {
        Err(DecodeError::BadField(field))
    }
}

fn unused_u32(v: u32, field: Field) -> Result<(), DecodeError> {
    if v == 0 {
        Ok(())
    } else {
        Err(DecodeError::BadField(field))
    }
}

fn finite(v: f64, field: Field) -> Result<f64, DecodeError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(DecodeError::BadField(field))
    }
}

impl WireRequest {
    fn blank(kind: u32, request_id: u64) -> WireRequest {
        WireRequest {
            version: PROTOCOL_VERSION,
            kind,
            request_id,
            ..WireRequest::default()
        }
    }

    fn set_pose(&mut self, pose: &Pose) {
        self.base_face = pose.base_face;
        self.x = pose.x;
        self.y = pose.y;
        self.theta = pose.theta;
    }

    /// The wire form of `request`, tagged with `request_id`.
    pub fn encode(request: &Request, request_id: u64) -> WireRequest {
        match *request {
            Request::Plan {
                start,
                goal,
                max_steps,
                offset,
            } => {
                let mut w = WireRequest::blank(kind::PLAN, request_id);
                w.start = start;
                w.max_steps = max_steps;
                w.offset = offset;
                match goal {
                    Goal::Config(id) => {
                        w.goal_kind = goal_kind::ID;
                        w.goal = id;
                    }
                    Goal::Pose(pose) => {
                        w.goal_kind = goal_kind::POSE;
                        w.set_pose(&pose);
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
                w.set_pose(&pose);
                w
            }
            Request::Info => WireRequest::blank(kind::INFO, request_id),
            Request::Reload => WireRequest::blank(kind::RELOAD, request_id),
        }
    }

    fn pose(&self) -> Result<Pose, DecodeError> {
        Ok(Pose {
            base_face: self.base_face,
            x: finite(self.x, Field::X)?,
            y: finite(self.y, Field::Y)?,
            theta: finite(self.theta, Field::Theta)?,
        })
    }

    fn no_pose(&self) -> Result<(), DecodeError> {
        unused_u32(self.base_face, Field::BaseFace)?;
        unused_f64(self.x, Field::X)?;
        unused_f64(self.y, Field::Y)?;
        unused_f64(self.theta, Field::Theta)
    }

    fn no_plan_fields(&self) -> Result<(), DecodeError> {
        unused_u32(self.goal_kind, Field::GoalKind)?;
        unused_u32(self.goal, Field::Goal)?;
        unused_u32(self.max_steps, Field::MaxSteps)?;
        unused_u32(self.offset, Field::Offset)
    }

    /// Validates a request received from another process.
    ///
    /// Checks, in order: the version, the kind, then the fields of that kind. Ids are only
    /// checked for range by the server, which knows the graph; everything else is checked
    /// here.
    pub fn decode(&self) -> Result<Request, DecodeError> {
        // Version first: a peer speaking another version may mean something else by `kind`.
        if self.version != PROTOCOL_VERSION {
            return Err(DecodeError::BadVersion(self.version));
        }
        if !matches!(
            self.kind,
            kind::PLAN | kind::DESCRIBE | kind::LOCATE | kind::INFO | kind::RELOAD
        ) {
            return Err(DecodeError::UnknownKind(self.kind));
        }
        unused_u32(self.echo_len, Field::EchoLen)?;
        unused_u32(self.reserved, Field::Reserved)?;
        match self.kind {
            kind::PLAN => {
                if self.max_steps == 0 {
                    return Err(DecodeError::StepLimitZero);
                }
                let goal = match self.goal_kind {
                    goal_kind::ID => {
                        self.no_pose()?;
                        Goal::Config(self.goal)
                    }
                    goal_kind::POSE => {
                        unused_u32(self.goal, Field::Goal)?;
                        Goal::Pose(self.pose()?)
                    }
                    _ => return Err(DecodeError::BadField(Field::GoalKind)),
                };
                Ok(Request::Plan {
                    start: self.start,
                    goal,
                    max_steps: self.max_steps,
                    offset: self.offset,
                })
            }
            kind::DESCRIBE => {
                self.no_plan_fields()?;
                self.no_pose()?;
                Ok(Request::Describe { id: self.start })
            }
            kind::LOCATE => {
                unused_u32(self.start, Field::Start)?;
                self.no_plan_fields()?;
                Ok(Request::Locate { pose: self.pose()? })
            }
            // INFO and RELOAD carry nothing.
            _ => {
                unused_u32(self.start, Field::Start)?;
                self.no_plan_fields()?;
                self.no_pose()?;
                Ok(if self.kind == kind::INFO {
                    Request::Info
                } else {
                    Request::Reload
                })
            }
        }
    }
}

/// Reply statuses, the values of [`ReplyHeader::status`].
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Status {
    /// Success; the steps are in the payload.
    Ok = 0,
    /// The request's `kind` is unknown (`detail`: the kind).
    UnknownKind = 1,
    /// The request's protocol version is not the server's (`detail`: the version).
    BadVersion = 2,
    /// A field is invalid (`detail`: the [`Field`] code).
    BadField = 3,
    /// A configuration id is out of range (`detail`: the id).
    UnknownConfig = 4,
    /// A plan request with a step limit of 0.
    StepLimitZero = 5,
    /// No plan: the goal rests on another base face (edges never change the base face).
    UnreachableOtherBaseFace = 6,
    /// No plan: the goal is in another connected component.
    UnreachableOtherComponent = 7,
    /// No plan: no directed path leads from the start to the goal.
    NotReachable = 8,
    /// A plan exists but needs more steps than allowed (`detail`: the limit).
    StepLimitExceeded = 9,
    /// The reload failed; the old graph is still served (`text`: the reason).
    ReloadFailed = 10,
    /// No configuration rests on the requested base face (Locate, or a pose goal).
    NoConfigNearPose = 11,
    /// The server could not build the reply (shared memory exhausted); retry later.
    Internal = 12,
}

impl Status {
    /// The status with this code, if any (the code comes from another process).
    pub fn from_u32(code: u32) -> Option<Status> {
        Some(match code {
            0 => Status::Ok,
            1 => Status::UnknownKind,
            2 => Status::BadVersion,
            3 => Status::BadField,
            4 => Status::UnknownConfig,
            5 => Status::StepLimitZero,
            6 => Status::UnreachableOtherBaseFace,
            7 => Status::UnreachableOtherComponent,
            8 => Status::NotReachable,
            9 => Status::StepLimitExceeded,
            10 => Status::ReloadFailed,
            11 => Status::NoConfigNearPose,
            12 => Status::Internal,
            _ => return None,
        })
    }

    /// A short, stable name (used in JSON output).
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::UnknownKind => "unknown_kind",
            Status::BadVersion => "bad_version",
            Status::BadField => "bad_field",
            Status::UnknownConfig => "unknown_config",
            Status::StepLimitZero => "step_limit_zero",
            Status::UnreachableOtherBaseFace => "unreachable_other_base_face",
            Status::UnreachableOtherComponent => "unreachable_other_component",
            Status::NotReachable => "not_reachable",
            Status::StepLimitExceeded => "step_limit_exceeded",
            Status::ReloadFailed => "reload_failed",
            Status::NoConfigNearPose => "no_config_near_pose",
            Status::Internal => "internal",
        }
    }
}

/// The fixed part of every reply (the iceoryx2 response user header).
///
/// The whole answer is `total` configurations: s0..sn for a plan of n steps, one for
/// Describe and Locate, none otherwise and for every error. The payload slice holds
/// `min(total - offset, MAX_REPLY_CONFIGS)` of them, starting at index `offset`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("planner-ipc/ReplyHeader/v2")]
pub struct ReplyHeader {
    /// [`PROTOCOL_VERSION`] of the server.
    pub version: u32,
    /// One of [`Status`], as a `u32`.
    pub status: u32,
    /// The request's `request_id`.
    pub request_id: u64,
    /// The request's `kind`, as received.
    pub kind: u32,
    /// Status detail (see each [`Status`]).
    pub detail: u32,
    /// Number of steps of a plan (the payload then holds `steps + 1` configurations).
    pub steps: u32,
    /// The server's version, [`encode_version`] of its crate version.
    pub server_version: u32,
    /// Hash of the graph file being served.
    pub graph_hash: u64,
    /// Number of configurations of the graph.
    pub num_configs: u64,
    /// Number of edges of the graph.
    pub num_edges: u64,
    /// Counts the graphs this server has served (0 at start, +1 per reload): the parts of
    /// a long answer must all carry the same generation.
    pub generation: u64,
    /// Configurations in the whole answer.
    pub total: u32,
    /// Index in the whole answer of the payload's first configuration.
    pub offset: u32,
    /// Bytes used in `text`.
    pub text_len: u32,
    /// Reserved, zero; keeps `text` 8-byte aligned and the struct free of padding.
    pub reserved: u32,
    /// UTF-8 text: the graph path (Info, Reload) or the reason (ReloadFailed). A path that
    /// does not fit is not sent (`text_len == 0`) rather than cut.
    pub text: [u8; REPLY_TEXT_LEN],
}

impl Default for ReplyHeader {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

impl ReplyHeader {
    /// Stores `s` in `text` if it fits whole, cutting only at a character boundary when
    /// `allow_cut` (for human-readable reasons; never for paths).
    pub fn set_text(&mut self, s: &str, allow_cut: bool) {
        let bytes = s.as_bytes();
        let len = if bytes.len() <= REPLY_TEXT_LEN {
            bytes.len()
        } else if allow_cut {
            let mut n = REPLY_TEXT_LEN;
            while !s.is_char_boundary(n) {
                n -= 1;
            }
            n
        } else {
            0
        };
        self.text[..len].copy_from_slice(&bytes[..len]);
        self.text[len..].fill(0);
        self.text_len = len as u32;
    }

    /// The text, if `text_len` is in range and the bytes are UTF-8.
    pub fn text(&self) -> Option<&str> {
        let len = self.text_len as usize;
        if len > REPLY_TEXT_LEN {
            return None;
        }
        core::str::from_utf8(&self.text[..len]).ok()
    }
}

/// One configuration of a reply: everything needed to execute a plan without the graph.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("planner-ipc/PlanStep/v2")]
pub struct PlanStep {
    /// Configuration id.
    pub id: u32,
    /// The face resting on the bottom plate.
    pub base_face: u32,
    /// The faces touched by the three pins, increasing.
    pub faces: [u32; 3],
    /// `[q, r, k]` of each pin.
    pub pins: [[u32; 3]; 3],
    /// Jaw separation δ0 (length units: mm for the shipped files).
    pub jaw: f64,
    /// Usable jaw bound δ' = min(δ*, jaw_max) (length units).
    pub jaw_usable: f64,
    /// Gripper x of the base face's centroid (length units).
    pub x: f64,
    /// Gripper y of the base face's centroid (length units).
    pub y: f64,
    /// Orientation θ (radians, in (−π, π]).
    pub theta: f64,
    /// The critical jaw separation δ* (length units; not capped at `jaw_max`).
    pub jaw_critical: f64,
    /// The margin (length units; `model.md`, "Capture and robustness") of the pose the
    /// object comes from for this configuration: for s_k (k >= 1) of a plan, that of
    /// s_(k-1)'s pose; for s_0 of a plan from a pose box, and in a capture reply, the
    /// box's; `+inf` where the object comes from nowhere (s_0 of a plan from an id, a
    /// Describe).
    pub margin: f64,
}

impl PlanStep {
    /// The step for configuration `id` stored as `rec`, in a graph whose jaw range ends at
    /// `jaw_max`.
    pub fn from_record(id: u32, rec: &crate::ConfigRecord, jaw_max: f64) -> PlanStep {
        PlanStep {
            id,
            base_face: rec.base_face,
            faces: rec.faces,
            pins: rec.pins,
            jaw: rec.jaw,
            jaw_usable: rec.jaw_usable(jaw_max),
            x: rec.x,
            y: rec.y,
            theta: rec.theta,
            jaw_critical: rec.jaw_critical,
            margin: f64::INFINITY,
        }
    }
}

/// Packs a `major.minor.patch` version into one `u32` (8 bits each for minor and patch).
pub fn encode_version(major: u32, minor: u32, patch: u32) -> u32 {
    (major << 16) | ((minor & 0xff) << 8) | (patch & 0xff)
}

/// Unpacks [`encode_version`].
pub fn decode_version(v: u32) -> (u32, u32, u32) {
    (v >> 16, (v >> 8) & 0xff, v & 0xff)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose() -> Pose {
        Pose {
            base_face: 2,
            x: 1.5,
            y: -3.25,
            theta: 0.75,
        }
    }

    fn all_requests() -> Vec<Request> {
        vec![
            Request::Plan {
                start: 3,
                goal: Goal::Config(9),
                max_steps: 1,
                offset: 0,
            },
            Request::Plan {
                start: 0,
                goal: Goal::Pose(pose()),
                max_steps: u32::MAX,
                offset: 256,
            },
            Request::Describe { id: 17 },
            Request::Locate { pose: pose() },
            Request::Info,
            Request::Reload,
        ]
    }

    #[test]
    fn layouts_have_no_padding() {
        // Pod derives already refuse padding; the sizes pin the wire format down.
        assert_eq!(core::mem::size_of::<WireRequest>(), 72);
        assert_eq!(core::mem::size_of::<PlanStep>(), 112);
        assert_eq!(core::mem::size_of::<ReplyHeader>(), 80 + REPLY_TEXT_LEN);
    }

    #[test]
    fn encode_decode_round_trip() {
        for (i, r) in all_requests().into_iter().enumerate() {
            let w = WireRequest::encode(&r, i as u64 + 100);
            assert_eq!(w.request_id, i as u64 + 100);
            assert_eq!(w.decode(), Ok(r));
        }
    }

    #[test]
    fn zeroed_request_is_refused() {
        let w = WireRequest::zeroed();
        assert_eq!(w.decode(), Err(DecodeError::BadVersion(0)));
        let w = WireRequest {
            version: PROTOCOL_VERSION,
            ..WireRequest::zeroed()
        };
        assert_eq!(w.decode(), Err(DecodeError::UnknownKind(0)));
    }

    #[test]
    fn garbage_tags_are_refused() {
        for k in [0u32, 6, 7, 100, 0x8000_0000, u32::MAX] {
            let mut w = WireRequest::encode(&Request::Info, 1);
            w.kind = k;
            assert_eq!(w.decode(), Err(DecodeError::UnknownKind(k)));
            assert_eq!(DecodeError::UnknownKind(k).status(), Status::UnknownKind);
        }
        for g in [2u32, 3, u32::MAX] {
            let mut w = WireRequest::encode(&all_requests()[0], 1);
            w.goal_kind = g;
            assert_eq!(w.decode(), Err(DecodeError::BadField(Field::GoalKind)));
        }
    }

    #[test]
    fn bad_version_is_refused_before_anything_else() {
        for v in [0u32, 1, PROTOCOL_VERSION + 1, u32::MAX] {
            let mut w = WireRequest::encode(&Request::Info, 1);
            w.version = v;
            w.kind = 999; // would be UnknownKind under the right version
            assert_eq!(w.decode(), Err(DecodeError::BadVersion(v)));
        }
    }

    #[test]
    fn zero_step_limit_is_refused() {
        for goal in [Goal::Config(1), Goal::Pose(pose())] {
            let mut w = WireRequest::encode(
                &Request::Plan {
                    start: 0,
                    goal,
                    max_steps: 5,
                    offset: 0,
                },
                1,
            );
            w.max_steps = 0;
            assert_eq!(w.decode(), Err(DecodeError::StepLimitZero));
            assert_eq!(DecodeError::StepLimitZero.status(), Status::StepLimitZero);
        }
    }

    #[test]
    fn non_finite_numbers_are_refused() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for (field, set) in [
                (
                    Field::X,
                    (|w: &mut WireRequest, v| w.x = v) as fn(&mut WireRequest, f64),
                ),
                (Field::Y, |w: &mut WireRequest, v| w.y = v),
                (Field::Theta, |w: &mut WireRequest, v| w.theta = v),
            ] {
                for r in [Request::Locate { pose: pose() }, all_requests()[1]] {
                    let mut w = WireRequest::encode(&r, 1);
                    set(&mut w, bad);
                    assert_eq!(w.decode(), Err(DecodeError::BadField(field)), "{r:?}");
                }
            }
        }
    }

    #[test]
    fn unused_fields_must_be_zero() {
        let pokes: [(Field, fn(&mut WireRequest)); 11] = [
            (Field::Start, |w| w.start = 1),
            (Field::GoalKind, |w| w.goal_kind = 1),
            (Field::Goal, |w| w.goal = 1),
            (Field::MaxSteps, |w| w.max_steps = 1),
            (Field::BaseFace, |w| w.base_face = 1),
            (Field::X, |w| w.x = -0.0),
            (Field::Y, |w| w.y = 1.0),
            (Field::Theta, |w| w.theta = f64::NAN),
            (Field::EchoLen, |w| w.echo_len = 1),
            (Field::Offset, |w| w.offset = 1),
            (Field::Reserved, |w| w.reserved = 1),
        ];
        for r in all_requests() {
            let used: &[Field] = match r {
                Request::Plan {
                    goal: Goal::Config(_),
                    ..
                } => &[
                    Field::Start,
                    Field::GoalKind,
                    Field::Goal,
                    Field::MaxSteps,
                    Field::Offset,
                ],
                Request::Plan {
                    goal: Goal::Pose(_),
                    ..
                } => &[
                    Field::Start,
                    Field::GoalKind,
                    Field::MaxSteps,
                    Field::Offset,
                    Field::BaseFace,
                    Field::X,
                    Field::Y,
                    Field::Theta,
                ],
                Request::Describe { .. } => &[Field::Start],
                Request::Locate { .. } => &[Field::BaseFace, Field::X, Field::Y, Field::Theta],
                Request::Info | Request::Reload => &[],
            };
            for (field, poke) in pokes {
                if used.contains(&field) {
                    continue;
                }
                let mut w = WireRequest::encode(&r, 1);
                poke(&mut w);
                assert_eq!(
                    w.decode(),
                    Err(DecodeError::BadField(field)),
                    "{r:?} with {field:?} set"
                );
            }
        }
    }

    #[test]
    fn random_garbage_never_panics_and_decodes_consistently() {
        // A tiny xorshift keeps schemas free of a rand dependency.
        let mut s: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s
        };
        let mut ok = 0;
        for i in 0..200_000 {
            let mut bytes = [0u8; 72];
            for chunk in bytes.chunks_mut(8) {
                chunk.copy_from_slice(&next().to_le_bytes());
            }
            let mut w: WireRequest = bytemuck::cast(bytes);
            // Keep some requests near-valid so that the field checks are reached too.
            if i % 2 == 0 {
                w.version = PROTOCOL_VERSION;
            }
            if i % 4 == 0 {
                w.kind = 1 + (next() % 5) as u32;
            }
            match w.decode() {
                Ok(r) => {
                    ok += 1;
                    // Whatever is accepted must re-encode to the very same bytes.
                    assert_eq!(WireRequest::encode(&r, w.request_id), w);
                }
                Err(e) => {
                    assert_ne!(e.status(), Status::Ok);
                }
            }
        }
        // Random bytes almost never satisfy the zero rules; the point is no panic.
        assert!(ok < 1000);
    }

    #[test]
    fn status_codes_round_trip_and_unknown_codes_are_none() {
        for code in 0..=12 {
            let s = Status::from_u32(code).expect("known code");
            assert_eq!(s as u32, code);
        }
        for code in [13u32, 100, u32::MAX] {
            assert_eq!(Status::from_u32(code), None);
        }
        for code in 1..=11 {
            assert_eq!(Field::from_u32(code).map(|f| f as u32), Some(code));
        }
        assert_eq!(Field::from_u32(0), None);
    }

    #[test]
    fn reply_text_is_whole_or_absent() {
        let mut h = ReplyHeader::default();
        h.set_text("/tmp/graph.bin", false);
        assert_eq!(h.text(), Some("/tmp/graph.bin"));
        let long = "é".repeat(REPLY_TEXT_LEN);
        h.set_text(&long, false);
        assert_eq!(h.text(), Some(""));
        h.set_text(&long, true);
        let t = h.text().expect("utf-8");
        assert!(t.len() <= REPLY_TEXT_LEN && t.len() >= REPLY_TEXT_LEN - 1);
        h.text_len = u32::MAX;
        assert_eq!(h.text(), None);
    }

    #[test]
    fn version_packing() {
        assert_eq!(decode_version(encode_version(1, 2, 3)), (1, 2, 3));
    }
}
