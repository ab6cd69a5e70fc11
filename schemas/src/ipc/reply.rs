//! The reply: a header with the status, and a slice of configurations.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use super::REPLY_TEXT_LEN;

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
    /// A field is invalid (`detail`: the [`super::Field`] code).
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
    /// No configuration captures the observed pose box (its margin is negative for all).
    NoCapture = 13,
    /// No configuration's pose lies within the goal region.
    NoConfigInRegion = 14,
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
            13 => Status::NoCapture,
            14 => Status::NoConfigInRegion,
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
            Status::NoCapture => "no_capture",
            Status::NoConfigInRegion => "no_config_in_region",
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
    /// [`super::PROTOCOL_VERSION`] of the server.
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

// The size `docs/api.md` quotes; a change is a protocol change (`PROTOCOL_VERSION`).
const _: () = assert!(core::mem::size_of::<ReplyHeader>() == 592);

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

// The size `docs/api.md` quotes; a change is a protocol change (`PROTOCOL_VERSION`).
const _: () = assert!(core::mem::size_of::<PlanStep>() == 112);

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
            theta: wrap_angle(rec.theta),
            jaw_critical: rec.jaw_critical,
            margin: f64::INFINITY,
        }
    }
}

/// An angle taken to (−π, π]: the one rule of every θ the planner hands out (replies,
/// JSON documents, the C client; `planner_core::pose::wrap_angle` is this function). The
/// graph file keeps the angle the enumeration found.
pub fn wrap_angle(a: f64) -> f64 {
    use core::f64::consts::{PI, TAU};
    // Differences of two angles in (−π, π] need at most one turn added or removed; the
    // general remainder (a division) is only for larger inputs. Nearest-pose scans call
    // this once per configuration.
    let r = if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    };
    if r > -PI && r <= PI {
        return r;
    }
    let r = a.rem_euclid(TAU);
    if r > PI {
        r - TAU
    } else {
        r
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
