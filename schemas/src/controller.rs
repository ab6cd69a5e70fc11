//! Messages between the gripper bridge and a gripper controller (real or simulated).
//!
//! Three iceoryx2 publish-subscribe services per controller: [`Command`]s from the bridge
//! to the controller, [`Ack`]s and [`State`] reports back. Every message is plain
//! `#[repr(C)]` data made of integers and floats (no padding, every bit pattern a valid
//! value), so a peer cannot cause undefined behaviour by sending garbage; tags and flags
//! are `u32`s checked on receipt ([`Command::validate`], [`Ack::validate`],
//! [`State::validate`]), never transmuted into enums.
//!
//! # Sequence numbers
//!
//! A bridge run is a *session* (a random non-zero `session` id). Within a session the
//! bridge numbers its commands `seq = 1, 2, 3, ...` without gaps, and sends command
//! `seq + 1` only after `seq` was acknowledged (or failed). The controller executes each
//! `seq` at most once: a repeat of the last `seq` is acknowledged again
//! ([`AckStatus::Duplicate`]) but not executed, an older one is ignored, and a gap (a lost
//! command) is refused with [`FaultCode::SequenceGap`]. `schedule_seq` is the command's
//! number in the plan's schedule (`gripper-bridge schedule`), which is what reports and
//! fault injection name.
//!
//! The `type_name`s carry [`CONTROLLER_PROTOCOL_VERSION`], so that a process built against
//! another layout cannot open the services at all.

use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

/// Version of the controller protocol; bumped whenever a layout or a meaning changes
/// (2: the Halt command and the Halted acknowledgement).
pub const CONTROLLER_PROTOCOL_VERSION: u32 = 2;

/// Most pins one [`Command`] moves (a step moves the three pins of one configuration).
pub const PINS_PER_COMMAND: usize = 3;

/// Most extended pins one [`State`] lists (a plan never has more than six out).
pub const MAX_REPORTED_PINS: usize = 16;

/// Capacity of [`Ack::text`].
pub const ACK_TEXT_LEN: usize = 160;

/// "Not part of the schedule" in [`Command::schedule_seq`] (a Place command).
pub const NO_SCHEDULE_SEQ: u32 = u32::MAX;

/// What a [`Command`] asks for.
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CommandKind {
    /// Simulated controllers only: put the object at a pose, with pins and jaw set (a real
    /// controller refuses it with [`FaultCode::Unsupported`]).
    Place = 1,
    /// Move the jaw (top plate) to `jaw` at `speed`.
    Jaw = 2,
    /// Move the first `pin_count` pins of `pins` to their extensions together, at `speed`.
    Pins = 3,
    /// Stop the motion in progress where it is and hold jaw and pins there. It may be sent
    /// while the previous command still moves (the one exception to "one command in
    /// flight"); the moving command is acknowledged [`AckStatus::Halted`], the Halt itself
    /// [`AckStatus::Done`], and the session is latched: nothing else of it is executed.
    Halt = 4,
}

impl CommandKind {
    /// The kind with this code, if any (the code comes from another process).
    pub fn from_u32(code: u32) -> Option<CommandKind> {
        Some(match code {
            1 => CommandKind::Place,
            2 => CommandKind::Jaw,
            3 => CommandKind::Pins,
            4 => CommandKind::Halt,
            _ => return None,
        })
    }

    /// A short, stable name.
    pub fn name(self) -> &'static str {
        match self {
            CommandKind::Place => "place",
            CommandKind::Jaw => "jaw",
            CommandKind::Pins => "pins",
            CommandKind::Halt => "halt",
        }
    }
}

/// One command to the controller.
///
/// | kind  | fields used                                                              |
/// |-------|--------------------------------------------------------------------------|
/// | Place | `base_face`, `x`, `y`, `theta` (the pose), `jaw`, `pins[..pin_count]` (extensions) |
/// | Jaw   | `jaw` (target separation), `speed`                                       |
/// | Pins  | `pins[..pin_count]` (`[q, r, k]` targets), `speed`                       |
/// | Halt  | none (every other field zero)                                            |
///
/// `duration` and `time_from_start` are the schedule's nominal timing (seconds, at the
/// gripper's speeds), `step` and `phase` where the command comes from in the plan; the
/// controller only reports them back.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-controller/Command/v2")]
pub struct Command {
    /// Must be [`CONTROLLER_PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`CommandKind`], as a `u32`.
    pub kind: u32,
    /// The bridge run this command belongs to (non-zero).
    pub session: u64,
    /// Number within the session: 1, 2, 3, ... without gaps.
    pub seq: u64,
    /// Number in the plan's schedule, or [`NO_SCHEDULE_SEQ`].
    pub schedule_seq: u32,
    /// Plan step (1-based; 0 for a Place).
    pub step: u32,
    /// Phase of the step, 1..=4 as in `model.md` (0 for a Place).
    pub phase: u32,
    /// How many entries of `pins` are used (at most [`PINS_PER_COMMAND`]).
    pub pin_count: u32,
    /// `[q, r, k]`: grid cell and target extension of each pin.
    pub pins: [[u32; 3]; PINS_PER_COMMAND],
    /// Place: the face resting on the bottom plate.
    pub base_face: u32,
    /// Jaw and Place: the jaw separation.
    pub jaw: f64,
    /// Jaw and Pins: the speed (length units per second), at most the gripper's limit.
    pub speed: f64,
    /// Nominal duration in seconds.
    pub duration: f64,
    /// Nominal start time, seconds from the plan's start.
    pub time_from_start: f64,
    /// Place: gripper x of the base face's centroid.
    pub x: f64,
    /// Place: gripper y of the base face's centroid.
    pub y: f64,
    /// Place: orientation θ.
    pub theta: f64,
}

/// Why a received [`Command`] is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommandError {
    /// `version` is not [`CONTROLLER_PROTOCOL_VERSION`].
    BadVersion(u32),
    /// `kind` is not one of [`CommandKind`].
    UnknownKind(u32),
    /// `session` or `seq` is zero.
    ZeroId,
    /// `pin_count` exceeds [`PINS_PER_COMMAND`] (or is zero for Pins).
    BadPinCount(u32),
    /// A number is NaN or infinite, or a speed is not positive.
    BadNumber(&'static str),
    /// A field that the kind does not use is not zero.
    UnusedField(&'static str),
}

impl core::fmt::Display for CommandError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CommandError::BadVersion(v) => write!(
                f,
                "controller protocol version {v}, expected {CONTROLLER_PROTOCOL_VERSION}"
            ),
            CommandError::UnknownKind(k) => write!(f, "unknown command kind {k}"),
            CommandError::ZeroId => write!(f, "session and seq must be non-zero"),
            CommandError::BadPinCount(n) => write!(f, "pin_count {n} is out of range"),
            CommandError::BadNumber(field) => write!(f, "field `{field}` is not a valid number"),
            CommandError::UnusedField(field) => {
                write!(f, "field `{field}` must be zero for this kind")
            }
        }
    }
}

impl std::error::Error for CommandError {}

impl Command {
    /// The pins in use.
    pub fn used_pins(&self) -> &[[u32; 3]] {
        &self.pins[..(self.pin_count as usize).min(PINS_PER_COMMAND)]
    }

    /// Checks a command received from another process and returns its kind.
    pub fn validate(&self) -> Result<CommandKind, CommandError> {
        if self.version != CONTROLLER_PROTOCOL_VERSION {
            return Err(CommandError::BadVersion(self.version));
        }
        let kind = CommandKind::from_u32(self.kind).ok_or(CommandError::UnknownKind(self.kind))?;
        if self.session == 0 || self.seq == 0 {
            return Err(CommandError::ZeroId);
        }
        if self.pin_count as usize > PINS_PER_COMMAND {
            return Err(CommandError::BadPinCount(self.pin_count));
        }
        for (name, v) in [
            ("duration", self.duration),
            ("time_from_start", self.time_from_start),
        ] {
            if !v.is_finite() || v < 0.0 {
                return Err(CommandError::BadNumber(name));
            }
        }
        let unused_pins = self.pins[self.pin_count as usize..]
            .iter()
            .any(|p| *p != [0, 0, 0]);
        if unused_pins {
            return Err(CommandError::UnusedField("pins"));
        }
        let finite = |name: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(CommandError::BadNumber(name))
            }
        };
        let zero = |name: &'static str, v: f64| {
            if v.to_bits() == 0 {
                Ok(())
            } else {
                Err(CommandError::UnusedField(name))
            }
        };
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(CommandError::BadNumber(name))
            }
        };
        match kind {
            CommandKind::Place => {
                finite("jaw", self.jaw)?;
                finite("x", self.x)?;
                finite("y", self.y)?;
                finite("theta", self.theta)?;
                zero("speed", self.speed)?;
            }
            CommandKind::Jaw => {
                finite("jaw", self.jaw)?;
                positive("speed", self.speed)?;
                if self.pin_count != 0 {
                    return Err(CommandError::BadPinCount(self.pin_count));
                }
                if self.base_face != 0 {
                    return Err(CommandError::UnusedField("base_face"));
                }
                zero("x", self.x)?;
                zero("y", self.y)?;
                zero("theta", self.theta)?;
            }
            CommandKind::Pins => {
                positive("speed", self.speed)?;
                if self.pin_count == 0 {
                    return Err(CommandError::BadPinCount(0));
                }
                if self.base_face != 0 {
                    return Err(CommandError::UnusedField("base_face"));
                }
                zero("jaw", self.jaw)?;
                zero("x", self.x)?;
                zero("y", self.y)?;
                zero("theta", self.theta)?;
            }
            CommandKind::Halt => {
                if self.pin_count != 0 {
                    return Err(CommandError::BadPinCount(self.pin_count));
                }
                if self.base_face != 0 {
                    return Err(CommandError::UnusedField("base_face"));
                }
                zero("jaw", self.jaw)?;
                zero("speed", self.speed)?;
                zero("x", self.x)?;
                zero("y", self.y)?;
                zero("theta", self.theta)?;
            }
        }
        Ok(kind)
    }
}

/// The outcome of a command, the values of [`Ack::status`].
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AckStatus {
    /// Executed to the end.
    Done = 1,
    /// Refused before any motion (`fault` says why); the controller holds where it was
    /// and refuses everything else in this session.
    Refused = 2,
    /// Stopped by an emergency stop; the controller holds where it stopped.
    EStop = 3,
    /// A repeat of the last command: acknowledged again, not executed again.
    Duplicate = 4,
    /// Stopped by a [`CommandKind::Halt`]; the controller holds where it stopped.
    Halted = 5,
}

impl AckStatus {
    /// The status with this code, if any.
    pub fn from_u32(code: u32) -> Option<AckStatus> {
        Some(match code {
            1 => AckStatus::Done,
            2 => AckStatus::Refused,
            3 => AckStatus::EStop,
            4 => AckStatus::Duplicate,
            5 => AckStatus::Halted,
            _ => return None,
        })
    }

    /// A short, stable name.
    pub fn name(self) -> &'static str {
        match self {
            AckStatus::Done => "done",
            AckStatus::Refused => "refused",
            AckStatus::EStop => "estop",
            AckStatus::Duplicate => "duplicate",
            AckStatus::Halted => "halted",
        }
    }
}

/// Why a controller refused a command, the values of [`Ack::fault`] (0: none).
#[repr(u32)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FaultCode {
    /// The command is malformed (see [`CommandError`]).
    Malformed = 1,
    /// A target is outside the gripper's ranges (jaw range, grid, extensions).
    OutOfRange = 2,
    /// A speed exceeds the gripper's limit (or pins would touch the object with the jaw
    /// faster than `approach_speed`).
    SpeedLimit = 3,
    /// A pin (tip or shaft) would be driven into the object.
    PinCollision = 4,
    /// The top plate would be driven into the object.
    PlateCollision = 5,
    /// Closing the jaw would crush the object: no free pose is left.
    Jammed = 6,
    /// `seq` skips a number (a command was lost).
    SequenceGap = 7,
    /// The controller has no object (a simulator that was never given a Place).
    NoObject = 8,
    /// The command kind is not supported by this controller (Place on real hardware).
    Unsupported = 9,
    /// The controller already refused a command (or was e-stopped) in this session.
    Latched = 10,
    /// Refused on purpose by fault injection in the simulator.
    Injected = 11,
    /// A pin's tip sphere would reach into the bottom plate (its centre below
    /// `pin_radius`), whatever the object does.
    PinIntoPlate = 12,
}

impl FaultCode {
    /// The code with this value, if any.
    pub fn from_u32(code: u32) -> Option<FaultCode> {
        Some(match code {
            1 => FaultCode::Malformed,
            2 => FaultCode::OutOfRange,
            3 => FaultCode::SpeedLimit,
            4 => FaultCode::PinCollision,
            5 => FaultCode::PlateCollision,
            6 => FaultCode::Jammed,
            7 => FaultCode::SequenceGap,
            8 => FaultCode::NoObject,
            9 => FaultCode::Unsupported,
            10 => FaultCode::Latched,
            11 => FaultCode::Injected,
            12 => FaultCode::PinIntoPlate,
            _ => return None,
        })
    }

    /// A short, stable name.
    pub fn name(self) -> &'static str {
        match self {
            FaultCode::Malformed => "malformed",
            FaultCode::OutOfRange => "out_of_range",
            FaultCode::SpeedLimit => "speed_limit",
            FaultCode::PinCollision => "pin_collision",
            FaultCode::PlateCollision => "plate_collision",
            FaultCode::Jammed => "jammed",
            FaultCode::SequenceGap => "sequence_gap",
            FaultCode::NoObject => "no_object",
            FaultCode::Unsupported => "unsupported",
            FaultCode::Latched => "latched",
            FaultCode::Injected => "injected",
            FaultCode::PinIntoPlate => "pin_into_plate",
        }
    }
}

/// Bits of [`Ack::flags`] and [`State::flags`].
pub mod flags {
    /// The object's pose fields are meaningful (a simulator knows it; hardware may not).
    pub const POSE_KNOWN: u32 = 1;
    /// The controller is simulated (it accepts Place).
    pub const SIMULATED: u32 = 2;
    /// An emergency stop is active.
    pub const ESTOP: u32 = 4;
    /// A command is being executed (`State::executing_seq`).
    pub const BUSY: u32 = 8;
    /// The controller refused a command in the current session and refuses all others.
    pub const LATCHED: u32 = 16;
    /// The controller holds an object (for hardware: as far as it knows).
    pub const HAS_OBJECT: u32 = 32;
    /// Every defined bit.
    pub const ALL: u32 = POSE_KNOWN | SIMULATED | ESTOP | BUSY | LATCHED | HAS_OBJECT;
}

/// The controller's answer to one command.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-controller/Ack/v2")]
pub struct Ack {
    /// [`CONTROLLER_PROTOCOL_VERSION`].
    pub version: u32,
    /// One of [`AckStatus`], as a `u32`.
    pub status: u32,
    /// The command's session.
    pub session: u64,
    /// The command's seq.
    pub seq: u64,
    /// The command's schedule number.
    pub schedule_seq: u32,
    /// One of [`FaultCode`] for Refused (0 otherwise).
    pub fault: u32,
    /// Bits of [`flags`].
    pub flags: u32,
    /// The object's base face (with [`flags::POSE_KNOWN`]).
    pub base_face: u32,
    /// Jaw separation when the command ended.
    pub jaw: f64,
    /// Object pose when the command ended: x (with [`flags::POSE_KNOWN`]).
    pub x: f64,
    /// Object pose: y.
    pub y: f64,
    /// Object pose: θ.
    pub theta: f64,
    /// Microseconds the controller spent computing (not moving) for this command.
    pub compute_us: u64,
    /// Microseconds of (scaled) motion.
    pub motion_us: u64,
    /// Bytes used in `text`.
    pub text_len: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// UTF-8 reason of a refusal or an e-stop.
    pub text: [u8; ACK_TEXT_LEN],
}

impl Default for Ack {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

/// Why a received [`Ack`] or [`State`] is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReportError {
    /// `version` is not [`CONTROLLER_PROTOCOL_VERSION`].
    BadVersion(u32),
    /// `status` is not one of [`AckStatus`].
    UnknownStatus(u32),
    /// `fault` is not one of [`FaultCode`] (or is set on a non-Refused ack, or missing on
    /// a Refused one).
    BadFault(u32),
    /// Unknown bits in `flags`.
    UnknownFlags(u32),
    /// A count exceeds its array, or text is not UTF-8.
    BadLength,
}

impl core::fmt::Display for ReportError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ReportError::BadVersion(v) => write!(
                f,
                "controller protocol version {v}, expected {CONTROLLER_PROTOCOL_VERSION}"
            ),
            ReportError::UnknownStatus(s) => write!(f, "unknown ack status {s}"),
            ReportError::BadFault(c) => write!(f, "invalid fault code {c}"),
            ReportError::UnknownFlags(b) => write!(f, "unknown flag bits {b:#x}"),
            ReportError::BadLength => write!(f, "length field out of range"),
        }
    }
}

impl std::error::Error for ReportError {}

impl Ack {
    /// Stores `s` in `text`, cut at a character boundary if it does not fit.
    pub fn set_text(&mut self, s: &str) {
        let mut n = s.len().min(ACK_TEXT_LEN);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.text[..n].copy_from_slice(&s.as_bytes()[..n]);
        self.text[n..].fill(0);
        self.text_len = n as u32;
    }

    /// The text, if `text_len` is in range and the bytes are UTF-8.
    pub fn text(&self) -> Option<&str> {
        let n = self.text_len as usize;
        if n > ACK_TEXT_LEN {
            return None;
        }
        core::str::from_utf8(&self.text[..n]).ok()
    }

    /// Checks an ack received from another process; returns its status and fault.
    pub fn validate(&self) -> Result<(AckStatus, Option<FaultCode>), ReportError> {
        if self.version != CONTROLLER_PROTOCOL_VERSION {
            return Err(ReportError::BadVersion(self.version));
        }
        let status =
            AckStatus::from_u32(self.status).ok_or(ReportError::UnknownStatus(self.status))?;
        if self.flags & !flags::ALL != 0 {
            return Err(ReportError::UnknownFlags(self.flags & !flags::ALL));
        }
        if self.text().is_none() {
            return Err(ReportError::BadLength);
        }
        let fault = match (status, self.fault) {
            (AckStatus::Refused, 0) => return Err(ReportError::BadFault(0)),
            (AckStatus::Refused, c) => {
                Some(FaultCode::from_u32(c).ok_or(ReportError::BadFault(c))?)
            }
            (_, 0) => None,
            (_, c) => return Err(ReportError::BadFault(c)),
        };
        Ok((status, fault))
    }
}

/// One extended pin in a [`State`].
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-controller/PinState/v2")]
pub struct PinState {
    /// Grid column.
    pub q: u32,
    /// Grid row.
    pub r: u32,
    /// Current extension as a length (k * height_step at rest; in between while moving).
    pub extension: f64,
}

/// The controller's periodic report (also its heartbeat).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[type_name("gripper-controller/State/v2")]
pub struct State {
    /// [`CONTROLLER_PROTOCOL_VERSION`].
    pub version: u32,
    /// Bits of [`flags`].
    pub flags: u32,
    /// The session of the last command received (0: none yet).
    pub session: u64,
    /// The last seq executed (or refused) in that session.
    pub last_seq: u64,
    /// The seq being executed, with [`flags::BUSY`].
    pub executing_seq: u64,
    /// Increases with every report, so that a stuck controller is told from a quiet one.
    pub heartbeat: u64,
    /// Real seconds per nominal second of motion (1: real time; 0: instantaneous).
    pub time_scale: f64,
    /// Current jaw separation.
    pub jaw: f64,
    /// Object pose (with [`flags::POSE_KNOWN`]): x.
    pub x: f64,
    /// Object pose: y.
    pub y: f64,
    /// Object pose: θ.
    pub theta: f64,
    /// Object's base face.
    pub base_face: u32,
    /// Entries of `pins` in use.
    pub pin_count: u32,
    /// Number of extended pins in all (may exceed `pin_count` if more than
    /// [`MAX_REPORTED_PINS`] are out).
    pub extended_total: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// The extended pins (extension > 0), in grid order.
    pub pins: [PinState; MAX_REPORTED_PINS],
}

impl Default for State {
    fn default() -> Self {
        Zeroable::zeroed()
    }
}

impl State {
    /// Checks a state report received from another process.
    pub fn validate(&self) -> Result<(), ReportError> {
        if self.version != CONTROLLER_PROTOCOL_VERSION {
            return Err(ReportError::BadVersion(self.version));
        }
        if self.flags & !flags::ALL != 0 {
            return Err(ReportError::UnknownFlags(self.flags & !flags::ALL));
        }
        if self.pin_count as usize > MAX_REPORTED_PINS || self.pin_count > self.extended_total {
            return Err(ReportError::BadLength);
        }
        Ok(())
    }

    /// The extended pins reported.
    pub fn extended_pins(&self) -> &[PinState] {
        &self.pins[..(self.pin_count as usize).min(MAX_REPORTED_PINS)]
    }

    /// Whether a flag bit is set.
    pub fn has(&self, flag: u32) -> bool {
        self.flags & flag != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn jaw_command() -> Command {
        Command {
            version: CONTROLLER_PROTOCOL_VERSION,
            kind: CommandKind::Jaw as u32,
            session: 7,
            seq: 1,
            schedule_seq: 0,
            step: 1,
            phase: 1,
            jaw: 40.0,
            speed: 20.0,
            duration: 0.5,
            ..Command::default()
        }
    }

    #[test]
    fn layouts_have_no_padding() {
        // Pod already refuses padding; the sizes pin the wire format down.
        assert_eq!(core::mem::size_of::<Command>(), 136);
        assert_eq!(core::mem::size_of::<Ack>(), 96 + ACK_TEXT_LEN);
        assert_eq!(core::mem::size_of::<State>(), 96 + 16 * MAX_REPORTED_PINS);
    }

    #[test]
    fn commands_are_checked_on_receipt() {
        assert_eq!(jaw_command().validate(), Ok(CommandKind::Jaw));
        let zeroed = Command::zeroed();
        assert_eq!(zeroed.validate(), Err(CommandError::BadVersion(0)));
        for k in [0u32, 5, 99, u32::MAX] {
            let c = Command {
                kind: k,
                ..jaw_command()
            };
            assert_eq!(c.validate(), Err(CommandError::UnknownKind(k)));
        }
        let c = Command {
            seq: 0,
            ..jaw_command()
        };
        assert_eq!(c.validate(), Err(CommandError::ZeroId));
        let c = Command {
            speed: f64::NAN,
            ..jaw_command()
        };
        assert_eq!(c.validate(), Err(CommandError::BadNumber("speed")));
        let c = Command {
            speed: -1.0,
            ..jaw_command()
        };
        assert_eq!(c.validate(), Err(CommandError::BadNumber("speed")));
        let c = Command {
            x: 1.0,
            ..jaw_command()
        };
        assert_eq!(c.validate(), Err(CommandError::UnusedField("x")));
        let c = Command {
            kind: CommandKind::Pins as u32,
            jaw: 0.0,
            pin_count: 4,
            ..jaw_command()
        };
        assert_eq!(c.validate(), Err(CommandError::BadPinCount(4)));
        let mut c = Command {
            kind: CommandKind::Pins as u32,
            jaw: 0.0,
            pin_count: 1,
            ..jaw_command()
        };
        c.pins[0] = [1, 2, 3];
        assert_eq!(c.validate(), Ok(CommandKind::Pins));
        c.pins[2] = [1, 0, 0];
        assert_eq!(c.validate(), Err(CommandError::UnusedField("pins")));
    }

    #[test]
    fn acks_and_states_are_checked_on_receipt() {
        let mut a = Ack {
            version: CONTROLLER_PROTOCOL_VERSION,
            status: AckStatus::Done as u32,
            ..Ack::default()
        };
        assert_eq!(a.validate(), Ok((AckStatus::Done, None)));
        a.status = 0;
        assert_eq!(a.validate(), Err(ReportError::UnknownStatus(0)));
        a.status = AckStatus::Refused as u32;
        assert_eq!(a.validate(), Err(ReportError::BadFault(0)));
        a.fault = FaultCode::Jammed as u32;
        assert_eq!(
            a.validate(),
            Ok((AckStatus::Refused, Some(FaultCode::Jammed)))
        );
        a.fault = 999;
        assert_eq!(a.validate(), Err(ReportError::BadFault(999)));
        a.fault = FaultCode::Jammed as u32;
        a.flags = 1 << 20;
        assert_eq!(a.validate(), Err(ReportError::UnknownFlags(1 << 20)));
        a.flags = 0;
        a.text_len = ACK_TEXT_LEN as u32 + 1;
        assert_eq!(a.validate(), Err(ReportError::BadLength));
        a.set_text("pin (1, 2) would enter face 3 — by 0.5 mm");
        assert_eq!(a.text(), Some("pin (1, 2) would enter face 3 — by 0.5 mm"));
        a.set_text(&"é".repeat(200));
        assert!(a.text().is_some_and(|t| t.len() <= ACK_TEXT_LEN));

        let mut s = State {
            version: CONTROLLER_PROTOCOL_VERSION,
            ..State::default()
        };
        assert_eq!(s.validate(), Ok(()));
        s.pin_count = 2;
        assert_eq!(s.validate(), Err(ReportError::BadLength));
        s.extended_total = 2;
        assert_eq!(s.validate(), Ok(()));
        s.pin_count = MAX_REPORTED_PINS as u32 + 1;
        s.extended_total = 100;
        assert_eq!(s.validate(), Err(ReportError::BadLength));
    }

    #[test]
    fn codes_round_trip() {
        for k in [
            CommandKind::Place,
            CommandKind::Jaw,
            CommandKind::Pins,
            CommandKind::Halt,
        ] {
            assert_eq!(CommandKind::from_u32(k as u32), Some(k));
        }
        assert_eq!(AckStatus::from_u32(6), None);
        for s in 1..=5 {
            assert_eq!(AckStatus::from_u32(s).map(|s| s as u32), Some(s));
        }
        for c in 1..=12 {
            assert_eq!(FaultCode::from_u32(c).map(|c| c as u32), Some(c));
        }
        assert_eq!(FaultCode::from_u32(0), None);
        assert_eq!(FaultCode::from_u32(13), None);
    }
}
