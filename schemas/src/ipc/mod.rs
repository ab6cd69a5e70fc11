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
//! n + 1 configurations s0..sn (a capture, as the capturing configurations, widest margin
//! first), in parts of at most [`MAX_REPLY_CONFIGS`]: a reply says how many
//! configurations the whole answer has ([`ReplyHeader::total`]) and where its slice
//! starts ([`ReplyHeader::offset`]); the client asks for the rest by repeating the request
//! with [`WireRequest::offset`] set. Nothing is ever cut silently. (Reply slices
//! have a fixed capacity because iceoryx2's growable segments make every client
//! connection cost hundreds of megabytes of bookkeeping, and its teardown a stall of the
//! whole server; see `planner-server/src/transport.rs`.)
//!
//! The `type_name`s carry [`PROTOCOL_VERSION`]: a process built against another layout
//! cannot even open the service (iceoryx2 compares type names, sizes and alignments), and a
//! request with another `version` field gets a [`Status::BadVersion`] reply.

mod reply;
mod request;

pub use reply::{decode_version, encode_version, wrap_angle, PlanStep, ReplyHeader, Status};
pub use request::{
    flags, goal_kind, kind, start_kind, DecodeError, Field, Goal, Pose, PoseBox, Request, Start,
    WireRequest,
};

/// Version of the wire protocol; bumped whenever a layout or a meaning changes.
pub const PROTOCOL_VERSION: u32 = 2;

/// Most configurations in one reply; longer answers come in several parts.
pub const MAX_REPLY_CONFIGS: usize = 256;

/// Capacity of [`ReplyHeader::text`] (graph path in an Info reply, reason of a failed reload).
pub const REPLY_TEXT_LEN: usize = 512;

#[cfg(test)]
mod tests;
