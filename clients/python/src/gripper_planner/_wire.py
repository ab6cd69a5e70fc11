"""The planner service's wire types, mirrored as ``ctypes`` structures.

The Rust types in the ``schemas`` crate (``schemas/src/ipc``) and ``WakeHeader`` in
``planner-server/src/wake.rs`` are the source; ``docs/api.md`` prints their generated
layout tables, and ``tests/test_wire.py`` checks these structures against those tables.
iceoryx2 compares each type's name, size and alignment when a port opens the service,
so a mismatch here fails at ``connect`` instead of corrupting data.

Every structure is plain integers and floats laid out as ``#[repr(C)]`` with no padding,
and ``ctypes`` zero-fills a new instance: fields a request kind does not use stay zero
bitwise, as the server requires.
"""

from __future__ import annotations

import ctypes
import enum

#: Version of the planner protocol; carried in every request and reply and in the type
#: names, so a server of another version cannot even be opened.
PROTOCOL_VERSION = 2

#: Most configurations one reply holds; longer answers come in parts (``offset``).
MAX_REPLY_CONFIGS = 256

#: Capacity of ``ReplyHeader.text``.
REPLY_TEXT_LEN = 512

#: ``WireRequest.max_steps`` meaning "no limit" (0 is refused by the server).
NO_STEP_LIMIT = 0xFFFF_FFFF

#: ``WakeHeader.flags`` bit: notify my listener on ``S/wake/client`` after the reply.
WAKE_ME = 1

u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double


class Kind(enum.IntEnum):
    """Request kinds (``WireRequest.kind``); zero is none, so a zeroed request is refused."""

    PLAN = 1
    DESCRIBE = 2
    LOCATE = 3
    INFO = 4
    RELOAD = 5
    CAPTURE = 6


class StartKind(enum.IntEnum):
    """``WireRequest.start_kind``: an id, or the ``observed_*`` pose box."""

    ID = 0
    POSE = 1


class GoalKind(enum.IntEnum):
    """``WireRequest.goal_kind``: an id, the configuration nearest a pose, or a region."""

    ID = 0
    POSE = 1
    REGION = 2


#: ``WireRequest.flags`` bit: among the plans with the fewest steps, the most robust.
FLAG_ROBUST = 1


class Status(enum.IntEnum):
    """Reply statuses (``ReplyHeader.status``); ``name_of`` gives the documented names."""

    OK = 0
    UNKNOWN_KIND = 1
    BAD_VERSION = 2
    BAD_FIELD = 3
    UNKNOWN_CONFIG = 4
    STEP_LIMIT_ZERO = 5
    UNREACHABLE_OTHER_BASE_FACE = 6
    UNREACHABLE_OTHER_COMPONENT = 7
    NOT_REACHABLE = 8
    STEP_LIMIT_EXCEEDED = 9
    RELOAD_FAILED = 10
    NO_CONFIG_NEAR_POSE = 11
    INTERNAL = 12
    NO_CAPTURE = 13
    NO_CONFIG_IN_REGION = 14

    @property
    def wire_name(self) -> str:
        """The status's name as ``docs/api.md`` and the CLI's JSON spell it."""
        return self.name.lower()


#: Field codes of a ``bad_field`` reply's ``detail`` (``schemas::ipc::Field``), by code.
FIELD_NAMES = {
    1: "start",
    2: "start_kind",
    3: "goal",
    4: "goal_kind",
    5: "max_steps",
    6: "offset",
    7: "flags",
    8: "echo_len",
    9: "observed_base_face",
    10: "observed_x",
    11: "observed_y",
    12: "observed_theta",
    13: "observed_dx",
    14: "observed_dy",
    15: "observed_dtheta",
    16: "goal_base_face",
    17: "goal_x",
    18: "goal_y",
    19: "goal_theta",
    20: "goal_dx",
    21: "goal_dy",
    22: "goal_dtheta",
}


class WakeHeader(ctypes.Structure):
    """The request user header: whom the server notifies once the reply is sent."""

    _fields_ = [
        ("flags", u32),
        ("cpu", u32),
        ("listener_hi", u64),
        ("listener_lo", u64),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "planner-ipc/WakeHeader/v1"


class WireRequest(ctypes.Structure):
    """One request of any kind (152 bytes); unused fields must be zero."""

    _fields_ = [
        ("version", u32),
        ("kind", u32),
        ("request_id", u64),
        ("start", u32),
        ("start_kind", u32),
        ("goal", u32),
        ("goal_kind", u32),
        ("max_steps", u32),
        ("offset", u32),
        ("flags", u32),
        ("echo_len", u32),
        ("observed_base_face", u32),
        ("goal_base_face", u32),
        ("observed_x", f64),
        ("observed_y", f64),
        ("observed_theta", f64),
        ("observed_dx", f64),
        ("observed_dy", f64),
        ("observed_dtheta", f64),
        ("goal_x", f64),
        ("goal_y", f64),
        ("goal_theta", f64),
        ("goal_dx", f64),
        ("goal_dy", f64),
        ("goal_dtheta", f64),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "planner-ipc/WireRequest/v2"


class ReplyHeader(ctypes.Structure):
    """The fixed part of every reply (the response user header, 592 bytes)."""

    _fields_ = [
        ("version", u32),
        ("status", u32),
        ("request_id", u64),
        ("kind", u32),
        ("detail", u32),
        ("steps", u32),
        ("server_version", u32),
        ("graph_hash", u64),
        ("num_configs", u64),
        ("num_edges", u64),
        ("generation", u64),
        ("total", u32),
        ("offset", u32),
        ("text_len", u32),
        ("reserved", u32),
        ("text", ctypes.c_uint8 * REPLY_TEXT_LEN),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "planner-ipc/ReplyHeader/v2"

    def text_str(self) -> str | None:
        """The text (graph path, reload failure), if its length is valid UTF-8."""
        n = self.text_len
        if n > REPLY_TEXT_LEN:
            return None
        try:
            return bytes(self.text[:n]).decode("utf-8")
        except UnicodeDecodeError:
            return None


class PlanStep(ctypes.Structure):
    """One configuration of a reply (112 bytes), an element of the reply slice."""

    _fields_ = [
        ("id", u32),
        ("base_face", u32),
        ("faces", u32 * 3),
        ("pins", (u32 * 3) * 3),
        ("jaw", f64),
        ("jaw_usable", f64),
        ("x", f64),
        ("y", f64),
        ("theta", f64),
        ("jaw_critical", f64),
        ("margin", f64),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "planner-ipc/PlanStep/v2"


class PinState(ctypes.Structure):
    """One extended pin in a controller ``State``."""

    _fields_ = [("q", u32), ("r", u32), ("extension", f64)]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "gripper-controller/PinState/v2"


#: Most pins a controller ``State`` reports.
MAX_REPORTED_PINS = 16

#: ``ControllerState.flags`` bits (``schemas::controller::flags``).
STATE_POSE_KNOWN = 1
STATE_SIMULATED = 2
STATE_ESTOP = 4
STATE_BUSY = 8
STATE_LATCHED = 16
STATE_HAS_OBJECT = 32


class ControllerState(ctypes.Structure):
    """The gripper controller's periodic report (``gripper-controller/State/v2``)."""

    _fields_ = [
        ("version", u32),
        ("flags", u32),
        ("session", u64),
        ("last_seq", u64),
        ("executing_seq", u64),
        ("heartbeat", u64),
        ("time_scale", f64),
        ("jaw", f64),
        ("x", f64),
        ("y", f64),
        ("theta", f64),
        ("base_face", u32),
        ("pin_count", u32),
        ("extended_total", u32),
        ("reserved", u32),
        ("pins", PinState * MAX_REPORTED_PINS),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "gripper-controller/State/v2"


def decode_version(v: int) -> tuple[int, int, int]:
    """Unpacks ``ReplyHeader.server_version`` (major << 16 | minor << 8 | patch)."""
    return (v >> 16, (v >> 8) & 0xFF, v & 0xFF)
