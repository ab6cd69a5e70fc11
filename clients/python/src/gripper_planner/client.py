"""A blocking client of the planner service over iceoryx2's Python binding.

It speaks the protocol exactly as the Rust ``PlannerClient`` (``planner-server``): the
service ``S`` is request-response with a :class:`~gripper_planner._wire.WireRequest`
and a :class:`~gripper_planner._wire.WakeHeader` in, a
:class:`~gripper_planner._wire.ReplyHeader` and a slice of
:class:`~gripper_planner._wire.PlanStep` out; answers longer than one reply are fetched
in parts and reassembled.

How it waits (the wake-up protocol of ``planner-server/src/wake.rs``): every request
asks to be woken with its reply (``WAKE_ME`` and the id of this client's listener on
``S/wake/client``), and after sending, the client notifies ``S/wake/server`` so that an
idle server wakes at once (the server's relay thread listens there and rings the doorbell
the server blocks on). Python has no memory fence to order the send before a look at the
server's published state, so it notifies after every request, as ``wake.rs`` prescribes
for such clients; while the server is busy that costs one datagram to the relay. The
client then blocks on its listener in slices of at most 100 ms and looks
for the reply after every return: it never spins, and a server that died is noticed
within a slice.
"""

from __future__ import annotations

import ctypes
import math
import os
import time
from typing import Union

import iceoryx2 as iox2

from . import _wire as w
from ._open import open_served
from .errors import (
    ConnectionLost,
    PlanError,
    PlannerError,
    PlannerTimeout,
    ProtocolError,
    ServerNotFound,
)
from .model import Capture, Configuration, Plan, Pose, PoseBox, wrap_angle


def _find_sched_getcpu():
    """libc's ``sched_getcpu``, or None where there is none (not glibc, not Linux)."""
    try:
        f = ctypes.CDLL(None).sched_getcpu
    except (OSError, AttributeError):
        return None
    f.restype = ctypes.c_int
    f.argtypes = []
    return f


_SCHED_GETCPU = _find_sched_getcpu()


def _cpu_hint() -> int:
    """The processor this thread runs on, plus one; 0 if unknown (``WakeHeader.cpu``)."""
    if _SCHED_GETCPU is None:
        return 0
    cpu = _SCHED_GETCPU()
    return cpu + 1 if cpu >= 0 else 0


#: The service ``planner serve`` uses unless told otherwise.
DEFAULT_SERVICE = "planner/plan"

#: The longest one block on the listener lasts: bounds how late a dead server (no reply,
#: no notification) or the timeout is noticed.
WAIT_SLICE = 0.1

#: A start: a configuration id, an exact observed pose, or an observed pose box.
Start = Union[int, Pose, PoseBox]
#: A goal: a configuration id, the configuration nearest a pose, or a region (a box).
Goal = Union[int, Pose, PoseBox]

_STEP_SIZE = ctypes.sizeof(w.PlanStep)
_HEADER_SIZE = ctypes.sizeof(w.ReplyHeader)
_U32_MAX = 0xFFFF_FFFF


#: The binding's exceptions a call can meet (out of shared memory, a broken connection).
_IPC_ERRORS = (
    iox2.LoanError,
    iox2.RequestSendError,
    iox2.ReceiveError,
    iox2.NotifierNotifyError,
    iox2.ListenerWaitError,
    iox2.ConnectionFailure,
)

#: The binding's exceptions setting up a client can meet.
_SETUP_ERRORS = (
    iox2.NodeCreationFailure,
    iox2.ClientCreateError,
    iox2.NotifierCreateError,
    iox2.ListenerCreateError,
    iox2.SemanticStringError,
)


def _quiet_logs() -> None:
    # iceoryx2 warns on every start that it found no config file; keep it to errors
    # unless the user set IOX2_LOG_LEVEL (the Rust binaries do the same).
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)


def _message(status: w.Status, detail: int, text: str | None) -> str:
    """The sentence for an error reply, worded as the Rust client's."""
    d = detail
    s = w.Status
    if status == s.UNKNOWN_KIND:
        return f"the server does not know request kind {d}"
    if status == s.BAD_VERSION:
        return f"protocol version mismatch: request had version {d}, server speaks {w.PROTOCOL_VERSION}"
    if status == s.BAD_FIELD:
        name = w.FIELD_NAMES.get(d)
        msg = f"invalid request field `{name}`" if name else f"invalid request field (code {d})"
        return f"{msg}: {text}" if text else msg
    if status == s.UNKNOWN_CONFIG:
        return f"unknown configuration id {d}"
    if status == s.STEP_LIMIT_ZERO:
        return "the step limit must be at least 1"
    if status == s.UNREACHABLE_OTHER_BASE_FACE:
        return "unreachable: the goal rests on another base face (no transition changes it)"
    if status == s.UNREACHABLE_OTHER_COMPONENT:
        return "unreachable: the goal is in another component of the graph"
    if status == s.NOT_REACHABLE:
        return "unreachable: no path leads from start to goal"
    if status == s.STEP_LIMIT_EXCEEDED:
        return f"every plan to the goal needs more than {d} steps"
    if status == s.RELOAD_FAILED:
        return f"reload failed ({text or 'no reason given'}); the server keeps serving the old graph"
    if status == s.NO_CONFIG_NEAR_POSE:
        return f"no configuration rests on base face {d}"
    if status == s.INTERNAL:
        return "the server could not build the reply; retry"
    if status == s.NO_CAPTURE:
        return "no configuration captures the observed pose: every one's margin for the box is negative"
    if status == s.NO_CONFIG_IN_REGION:
        return "no configuration's pose lies in the goal region"
    return "no error"


def _configuration(s: w.PlanStep) -> Configuration:
    margin = s.margin if math.isfinite(s.margin) else None
    return Configuration(
        id=s.id,
        base_face=s.base_face,
        faces=tuple(s.faces),
        pins=tuple(tuple(p) for p in s.pins),
        jaw=s.jaw,
        jaw_critical=s.jaw_critical,
        jaw_usable=s.jaw_usable,
        x=s.x,
        y=s.y,
        theta=wrap_angle(s.theta),
        margin=margin,
    )


def _u32(value: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{what} must be an int, got {type(value).__name__}")
    if not 0 <= value <= _U32_MAX:
        raise ValueError(f"{what} {value} is out of range (0..{_U32_MAX})")
    return value


def _as_box(b: Union[Pose, PoseBox]) -> PoseBox:
    return b if isinstance(b, PoseBox) else PoseBox(b)


class _Reply:
    """One reply, copied out of shared memory and checked."""

    __slots__ = ("header", "status", "steps")

    def __init__(self, header: w.ReplyHeader, status: w.Status, steps: list):
        self.header = header
        self.status = status
        self.steps = steps


class PlannerClient:
    """A client of one planner service. Not thread-safe: one client per thread.

    ``timeout`` (seconds) bounds connecting and every reply. Raises
    :class:`ServerNotFound` when no server serves ``service`` within it.
    """

    def __init__(self, service: str = DEFAULT_SERVICE, timeout: float = 2.0):
        _quiet_logs()
        self.service = service
        self.timeout = float(timeout)
        self._port = self._listener = self._notifier = None
        try:
            self._connect()
        except _SETUP_ERRORS as e:
            raise PlannerError(
                f"iceoryx2 setup failed for `{service}`: {type(e).__name__}: {e}"
            ) from e

    def _connect(self) -> None:
        service = self.service
        # Distinct per process, so that request ids in logs are not all 1, 2, 3...
        self._next_id = (os.getpid() & 0xFFFF_FFFF) << 32
        try:
            name = iox2.ServiceName.new(service)
        except iox2.SemanticStringError as e:
            raise PlannerError(f"invalid service name `{service}`: {e}") from e
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("planner-client-py"))
            # Signals stay the application's (Ctrl-C still raises KeyboardInterrupt).
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        deadline = time.monotonic() + self.timeout
        self._service, self._port = open_served(
            lambda: self._node.service_builder(name)
            .request_response(w.WireRequest, iox2.Slice[w.PlanStep])
            .request_header(w.WakeHeader)
            .response_header(w.ReplyHeader)
            .open(),
            deadline,
            self._no_server,
            lambda e: f"cannot open the planner service `{service}`: {e} (a server of another "
            f"protocol version than {w.PROTOCOL_VERSION}?)",
        )
        pause = 0.001
        # A server creates its wake-up services before its port; the retries cover one
        # being replaced meanwhile.
        while True:
            try:
                server_event = (
                    self._node.service_builder(iox2.ServiceName.new(f"{service}/wake/server"))
                    .event()
                    .open()
                )
                client_event = (
                    self._node.service_builder(iox2.ServiceName.new(f"{service}/wake/client"))
                    .event()
                    .open()
                )
                break
            except iox2.EventOpenError as e:
                if time.monotonic() >= deadline:
                    raise PlannerError(f"wake-up services of `{service}`: {e}") from e
            time.sleep(pause)
        self._server_event = server_event
        self._client_event = client_event
        self._notifier = server_event.notifier_builder().create()
        self._listener = client_event.listener_builder().create()
        lid = self._listener.id.value
        self._listener_hi = (lid >> 64) & 0xFFFF_FFFF_FFFF_FFFF
        self._listener_lo = lid & 0xFFFF_FFFF_FFFF_FFFF

    def _no_server(self) -> str:
        return (
            f"no planner server is serving on `{self.service}` (waited {self.timeout:g} s); "
            f"start one with `planner serve --graph FILE --service {self.service}`"
        )

    # ----------------------------------------------------------------- the exchange

    def _send(self, wire: w.WireRequest) -> _Reply:
        """Sends ``wire`` (with a fresh request id) and waits for its reply; iceoryx2's
        own failures become :class:`PlannerError`."""
        try:
            return self._exchange(wire)
        except _IPC_ERRORS as e:
            raise PlannerError(f"IPC failure on `{self.service}`: {type(e).__name__}: {e}") from e

    def _exchange(self, wire: w.WireRequest) -> _Reply:
        self._next_id = (self._next_id + 1) & 0xFFFF_FFFF_FFFF_FFFF
        wire.version = w.PROTOCOL_VERSION
        wire.request_id = self._next_id
        deadline = time.monotonic() + self.timeout
        request = self._port.loan_uninit()
        # Loaned memory is not zeroed: every header field is written.
        header = request.user_header().contents
        header.flags = w.WAKE_ME
        # Where this thread runs: a server about to sleep waits there (docs/api.md).
        header.cpu = _cpu_hint()
        header.listener_hi = self._listener_hi
        header.listener_lo = self._listener_lo
        pending = request.write_payload(wire).send()
        try:
            if pending.number_of_server_connections == 0:
                raise ServerNotFound(self._no_server())
            # After the send: a sleeping server wakes now (through its relay).
            self._notifier.notify()
            return self._wait(pending, wire, deadline)
        finally:
            pending.delete()

    def _wait(self, pending, wire: w.WireRequest, deadline: float) -> _Reply:
        while True:
            response = pending.receive()
            if response is not None:
                return self._take(response, wire)
            if not pending.is_connected:
                # The reply may have landed between the receive and this check.
                response = pending.receive()
                if response is not None:
                    return self._take(response, wire)
                raise ConnectionLost(
                    f"the planner server on `{self.service}` closed request {wire.request_id} "
                    "without a reply"
                )
            left = deadline - time.monotonic()
            if left <= 0:
                raise PlannerTimeout(
                    f"no reply from the planner server on `{self.service}` within "
                    f"{self.timeout:g} s (request {wire.request_id}); the server may have "
                    "died or be overloaded"
                )
            try:
                # Returns when the server notifies after sending the reply (or a stale
                # notification of an earlier one: then the next look finds nothing).
                self._listener.timed_wait(iox2.Duration.from_secs_f64(min(left, WAIT_SLICE)))
            except iox2.ListenerWaitError:
                # A signal interrupted the wait; Python raises its exception (Ctrl-C) at
                # the next bytecode, otherwise look again.
                pass

    def _take(self, response, wire: w.WireRequest) -> _Reply:
        try:
            header = w.ReplyHeader.from_buffer_copy(
                ctypes.string_at(response.user_header_ptr, _HEADER_SIZE)
            )
            total, offset = header.total, header.offset
            expected = max(total - offset, 0)
            expected = min(expected, w.MAX_REPLY_CONFIGS)
            # The element count is the iceoryx2 header's: the binding's `Slice.len()`
            # reports the slice in bytes (measured with 0.10.0), so it is only checked.
            n = response.header.number_of_elements
            payload = response.payload()
            if n != expected or payload.len() not in (n, n * _STEP_SIZE):
                raise ProtocolError(
                    f"reply holds {n} configurations ({payload.len()} slice units) where "
                    f"its header implies {expected}"
                )
            steps = []
            if expected:
                raw = ctypes.string_at(payload.as_ptr(), expected * _STEP_SIZE)
                steps = list((w.PlanStep * expected).from_buffer_copy(raw))
        finally:
            response.delete()
        return self._check(header, steps, wire)

    @staticmethod
    def _check(header: w.ReplyHeader, steps: list, wire: w.WireRequest) -> _Reply:
        """The checks of the Rust client's ``check_reply``: the reply crossed a process
        boundary too."""
        if header.version != w.PROTOCOL_VERSION:
            raise ProtocolError(
                f"server speaks protocol version {header.version}, this client {w.PROTOCOL_VERSION}"
            )
        if header.request_id != wire.request_id:
            raise ProtocolError(
                f"reply is for request {header.request_id}, expected {wire.request_id}"
            )
        try:
            status = w.Status(header.status)
        except ValueError:
            raise ProtocolError(f"unknown status code {header.status}") from None
        total, offset = header.total, header.offset
        if status != w.Status.OK and (steps or total != 0):
            raise ProtocolError(f"error reply ({status.wire_name}) carries configurations")
        expected = min(max(total - offset, 0), w.MAX_REPLY_CONFIGS)
        if offset > total or (total > 0 and offset == total) or len(steps) != expected:
            raise ProtocolError(
                f"reply holds {len(steps)} configurations at offset {offset} of {total}"
            )
        # A plan of n steps has n + 1 configurations; every other answer (a capture
        # list, one configuration) says 0 steps.
        if status == w.Status.OK and total > 0:
            want = total - 1 if header.kind == w.Kind.PLAN else 0
            if header.steps != want:
                raise ProtocolError(
                    f"reply says {header.steps} steps but the answer has {total} configurations"
                )
        return _Reply(header, status, steps)

    def _call(self, wire: w.WireRequest) -> _Reply:
        """Sends and turns an error status into :class:`PlanError`."""
        reply = self._send(wire)
        if reply.status != w.Status.OK:
            text = reply.header.text_str() or None
            raise PlanError(
                reply.status.wire_name,
                reply.header.detail,
                _message(reply.status, reply.header.detail, text),
                text,
            )
        return reply

    def _whole(self, make) -> tuple:
        """The whole answer to the request ``make(offset)`` builds, in parts; if the
        server swaps its graph between two parts, the question is asked again."""
        for _ in range(4):
            first = self._call(make(0))
            generation, total = first.header.generation, first.header.total
            steps = list(first.steps)
            swapped = False
            while len(steps) < total:
                part = self._call(make(len(steps)))
                if part.header.generation != generation:
                    swapped = True
                    break
                if part.header.total != total or not part.steps:
                    raise ProtocolError(
                        f"part at {len(steps)} of a {total}-configuration answer says total "
                        f"{part.header.total} with {len(part.steps)} configurations"
                    )
                steps.extend(part.steps)
            if not swapped:
                return steps, first.header
        raise ProtocolError(
            "the server swapped graphs while every attempt to fetch the answer was under way"
        )

    # ----------------------------------------------------------------- the questions

    def info(self) -> dict:
        """Graph and server facts, with the keys of ``planner query --info --json``:
        ``graph_hash`` (16 hex digits), ``configurations``, ``edges``,
        ``server_version``, ``protocol_version``, ``graph_path``."""
        return self._facts(self._call(w.WireRequest(kind=w.Kind.INFO)).header)

    def reload(self) -> dict:
        """Asks the server to reopen its graph file; the facts of the graph now served."""
        return self._facts(self._call(w.WireRequest(kind=w.Kind.RELOAD)).header)

    @staticmethod
    def _facts(h: w.ReplyHeader) -> dict:
        major, minor, patch = w.decode_version(h.server_version)
        return {
            "graph_hash": f"{h.graph_hash:016x}",
            "configurations": h.num_configs,
            "edges": h.num_edges,
            "server_version": f"{major}.{minor}.{patch}",
            "protocol_version": h.version,
            "graph_path": h.text_str() or None,
        }

    def describe(self, config_id: int) -> Configuration:
        """The configuration with this id (``PlanError`` ``unknown_config`` if none)."""
        wire = w.WireRequest(kind=w.Kind.DESCRIBE, start=_u32(config_id, "configuration id"))
        return self._single(self._call(wire))

    def locate(self, pose: Pose) -> Configuration:
        """The configuration nearest to ``pose`` on its base face."""
        wire = w.WireRequest(kind=w.Kind.LOCATE)
        _set_observed(wire, PoseBox(pose))
        return self._single(self._call(wire))

    @staticmethod
    def _single(reply: _Reply) -> Configuration:
        if len(reply.steps) != 1:
            raise ProtocolError(f"expected one configuration, got {len(reply.steps)}")
        return _configuration(reply.steps[0])

    def capture(self, pose: Union[Pose, PoseBox], uncertainty=(0.0, 0.0, 0.0)) -> list:
        """Every configuration that captures the observed box (``pose`` with the
        half-widths ``uncertainty = (dx, dy, dθ)``, or a :class:`PoseBox`), widest
        margin first, as :class:`Capture` entries; an empty list if none does."""
        observed = pose if isinstance(pose, PoseBox) else PoseBox(pose, *uncertainty)

        def make(offset: int) -> w.WireRequest:
            wire = w.WireRequest(kind=w.Kind.CAPTURE, offset=offset)
            _set_observed(wire, observed)
            return wire

        steps, _ = self._whole(make)
        return [Capture(s.id, s.margin, _configuration(s)) for s in steps]

    def plan(
        self,
        start: Start,
        goal: Goal,
        max_steps: int | None = None,
        robust: bool = False,
    ) -> Plan:
        """The shortest plan from ``start`` to ``goal``.

        ``start``: a configuration id, or the observed pose (a :class:`Pose`, or a
        :class:`PoseBox` with its uncertainty): the plan then begins with a
        configuration that captures it. ``goal``: a configuration id, a :class:`Pose`
        (the configuration nearest to it) or a :class:`PoseBox` (any configuration whose
        pose lies in the region). ``max_steps``: refuse longer plans (``None``: no limit;
        0 is refused with ``step_limit_zero``). ``robust``: among the plans with the fewest steps, one whose least
        margin is the largest.

        Raises :class:`PlanError` when there is none (``status`` says why).
        """
        if max_steps is None:
            limit = w.NO_STEP_LIMIT
        else:
            # 0 goes to the server as asked, which refuses it (`step_limit_zero`).
            limit = _u32(max_steps, "max_steps")
        from_pose = not isinstance(start, int) or isinstance(start, bool)
        if from_pose and not isinstance(start, (Pose, PoseBox)):
            raise TypeError("start must be a configuration id, a Pose or a PoseBox")
        if not isinstance(goal, (int, Pose, PoseBox)) or isinstance(goal, bool):
            raise TypeError("goal must be a configuration id, a Pose or a PoseBox")

        def make(offset: int) -> w.WireRequest:
            wire = w.WireRequest(
                kind=w.Kind.PLAN,
                max_steps=limit,
                offset=offset,
                flags=w.FLAG_ROBUST if robust else 0,
            )
            if from_pose:
                wire.start_kind = w.StartKind.POSE
                _set_observed(wire, _as_box(start))
            else:
                wire.start_kind = w.StartKind.ID
                wire.start = _u32(start, "start")
            if isinstance(goal, PoseBox):
                wire.goal_kind = w.GoalKind.REGION
                _set_goal(wire, goal)
            elif isinstance(goal, Pose):
                wire.goal_kind = w.GoalKind.POSE
                _set_goal(wire, PoseBox(goal))
            else:
                wire.goal_kind = w.GoalKind.ID
                wire.goal = _u32(goal, "goal")
            return wire

        steps, header = self._whole(make)
        configurations = [_configuration(s) for s in steps]
        path = [c.id for c in configurations]
        if not from_pose and path[:1] != [start]:
            raise ProtocolError(f"plan does not begin at the start configuration {start}")
        if isinstance(goal, int) and path[-1:] != [goal]:
            raise ProtocolError(f"plan does not end at the goal configuration {goal}")
        # As the CLI shows them: one margin per transition, led by the capture's for a
        # plan from a pose (the start's margin from an id is +inf: nothing to capture).
        margins = [s.margin for s in (steps if from_pose else steps[1:])]
        robustness = min(margins) if margins else None
        return Plan(
            steps=max(len(path) - 1, 0),
            path=path,
            configurations=configurations,
            margins=margins,
            robustness=robustness,
            robust=robust,
            graph_hash=f"{header.graph_hash:016x}",
            from_pose=from_pose,
        )

    # ----------------------------------------------------------------- lifetime

    def close(self) -> None:
        """Releases the ports and the node (also done when the client is collected)."""
        for attr in ("_listener", "_notifier", "_port"):
            port = getattr(self, attr, None)
            if port is not None:
                port.delete()
                setattr(self, attr, None)

    def __enter__(self) -> "PlannerClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _set_observed(wire: w.WireRequest, b: PoseBox) -> None:
    wire.observed_base_face = _u32(b.pose.base_face, "base_face")
    wire.observed_x = b.pose.x
    wire.observed_y = b.pose.y
    wire.observed_theta = b.pose.theta
    wire.observed_dx = b.dx
    wire.observed_dy = b.dy
    wire.observed_dtheta = b.dtheta


def _set_goal(wire: w.WireRequest, b: PoseBox) -> None:
    wire.goal_base_face = _u32(b.pose.base_face, "base_face")
    wire.goal_x = b.pose.x
    wire.goal_y = b.pose.y
    wire.goal_theta = b.pose.theta
    wire.goal_dx = b.dx
    wire.goal_dy = b.dy
    wire.goal_dtheta = b.dtheta
