"""The executor service's wire types, mirrored as ``ctypes`` structures.

The source is ``schemas/src/executor.rs`` (types, codes, flags) and
``gripper-bridge/src/exec_ipc.rs`` (service names and limits); ``docs/api.md`` prints the
generated layout tables, and ``tests/test_wire.py`` checks these mirrors against both.
Like the planner's types they are plain ``#[repr(C)]`` integers and floats without
padding, and a new ``ctypes`` instance is zero-filled, as the executor requires of unused
fields.
"""

from __future__ import annotations

import ctypes
import enum

#: Version of the executor protocol, carried in every message and in the type names.
EXECUTOR_PROTOCOL_VERSION = 1

#: Capacity of ``ExecReply.text``.
REPLY_TEXT_LEN = 256

#: Capacity of ``ExecProgress.text``.
PROGRESS_TEXT_LEN = 160

#: "No configuration" in a configuration field (unknown, or not applicable).
NO_CONFIG = 0xFFFF_FFFF

#: ``schedule_seq`` meaning "no command".
NO_SCHEDULE_SEQ = 0xFFFF_FFFF

#: Progress messages a subscriber's buffer holds (``exec_ipc.rs``'s ``PROGRESS_BUFFER``).
PROGRESS_BUFFER = 1024

# The limits every side that may create a service uses (``exec_ipc.rs``): an
# ``open_or_create`` with other limits would not match the executor's service.
MAX_CLIENTS = 32
MAX_WATCHERS = 16
MAX_NODES = 64

u32 = ctypes.c_uint32
u64 = ctypes.c_uint64
f64 = ctypes.c_double


class RequestKind(enum.IntEnum):
    """``ExecRequest.kind``."""

    SUBMIT = 1
    CANCEL = 2
    RESUME = 3
    STATUS = 4


class StartKind(enum.IntEnum):
    """``ExecRequest.start_kind``: where the object is now, a configuration, an observation."""

    CURRENT = 0
    CONFIG = 1
    OBSERVED = 2


class GoalKind(enum.IntEnum):
    """``ExecRequest.goal_kind``: a configuration, the one nearest a pose, a region."""

    CONFIG = 1
    POSE = 2
    REGION = 3


#: ``ExecRequest.flags`` bit: a robust plan.
REQUEST_ROBUST = 1


class _Named(enum.IntEnum):
    """A code whose documented name is its lower-case member name."""

    @property
    def wire_name(self) -> str:
        """The name the command line's JSON and ``docs/api.md`` use."""
        return self.name.lower()


class ReplyStatus(_Named):
    """``ExecReply.status``."""

    OK = 1
    BUSY = 2
    NOT_RUNNING = 3
    NOTHING_TO_RESUME = 4
    START_UNKNOWN = 5
    BAD_REQUEST = 6
    SHUTTING_DOWN = 7


class ExecState(_Named):
    """``ExecReply.state``."""

    IDLE = 1
    PLANNING = 2
    RUNNING = 3
    CANCELLING = 4


class Outcome(_Named):
    """How a goal ended (0 on the wire: not ended, or no goal)."""

    SUCCEEDED = 1
    FAILED = 2
    CANCELLED = 3


class Reason(_Named):
    """Why a goal failed (0 on the wire: it did not)."""

    PLANNER = 1
    CONTROLLER_TIMEOUT = 2
    REJECTED_COMMAND = 3
    POSE_MISMATCH = 4
    E_STOP = 5
    START_STATE = 6
    CONTROLLER_ERROR = 7


class ProgressKind(_Named):
    """``ExecProgress.kind``."""

    ACCEPTED = 1
    PLANNED = 2
    PLACED = 3
    STEP_STARTED = 4
    COMMAND_SENT = 5
    COMMAND_DONE = 6
    STEP_DONE = 7
    FINISHED = 8
    CAPTURE_STARTED = 9
    CAPTURED = 10


# ``ExecReply.flags`` bits (``schemas::executor::reply_flags``).
REPLY_CONFIG_KNOWN = 1
REPLY_RESUMABLE = 2
REPLY_INTERRUPTED = 4
REPLY_CONTROLLER_ALIVE = 8
REPLY_POSE_KNOWN = 16
REPLY_FLAGS_ALL = 31

# ``ExecProgress.flags`` bits (``schemas::executor::progress_flags``).
PROGRESS_POSE_KNOWN = 1
PROGRESS_FAULT = 2
PROGRESS_FLAGS_ALL = 3


def _text(buf, n: int, capacity: int) -> str | None:
    if n > capacity:
        return None
    try:
        return bytes(buf[:n]).decode("utf-8")
    except UnicodeDecodeError:
        return None


class ExecRequest(ctypes.Structure):
    """A request to the executor (144 bytes); fields a kind does not use stay zero."""

    _fields_ = [
        ("version", u32),
        ("kind", u32),
        ("request_id", u64),
        ("start_kind", u32),
        ("start", u32),
        ("goal_kind", u32),
        ("goal", u32),
        ("flags", u32),
        ("observed_base_face", u32),
        ("goal_base_face", u32),
        ("reserved", u32),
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
        return "gripper-executor/ExecRequest/v1"


class ExecReply(ctypes.Structure):
    """The executor's answer to one request, with its state (368 bytes)."""

    _fields_ = [
        ("version", u32),
        ("status", u32),
        ("request_id", u64),
        ("goal_id", u64),
        ("state", u32),
        ("outcome", u32),
        ("reason", u32),
        ("configuration", u32),
        ("step", u32),
        ("steps", u32),
        ("phase", u32),
        ("completed_steps", u32),
        ("flags", u32),
        ("base_face", u32),
        ("schedule_seq", u32),
        ("reserved", u32),
        ("x", f64),
        ("y", f64),
        ("theta", f64),
        ("jaw", f64),
        ("text_len", u32),
        ("reserved2", u32),
        ("text", ctypes.c_uint8 * REPLY_TEXT_LEN),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "gripper-executor/ExecReply/v1"

    def text_str(self) -> str | None:
        """The text, if its length is in range and the bytes are UTF-8."""
        return _text(self.text, self.text_len, REPLY_TEXT_LEN)


class ExecProgress(ctypes.Structure):
    """One progress message of the executor (296 bytes)."""

    _fields_ = [
        ("version", u32),
        ("kind", u32),
        ("goal_id", u64),
        ("msg_seq", u64),
        ("sent_unix_ns", u64),
        ("since_request_us", u64),
        ("command_seq", u64),
        ("step", u32),
        ("steps", u32),
        ("phase", u32),
        ("schedule_seq", u32),
        ("from_config", u32),
        ("to_config", u32),
        ("completed_steps", u32),
        ("outcome", u32),
        ("reason", u32),
        ("flags", u32),
        ("base_face", u32),
        ("reserved", u32),
        ("x", f64),
        ("y", f64),
        ("theta", f64),
        ("jaw", f64),
        ("text_len", u32),
        ("reserved2", u32),
        ("text", ctypes.c_uint8 * PROGRESS_TEXT_LEN),
    ]

    @staticmethod
    def type_name() -> str:
        """The iceoryx2 type name, exactly as the Rust ``#[type_name]``."""
        return "gripper-executor/ExecProgress/v1"

    def text_str(self) -> str | None:
        """The text, if its length is in range and the bytes are UTF-8."""
        return _text(self.text, self.text_len, PROGRESS_TEXT_LEN)
