"""A client of the executor service (``gripper-bridge executor --name NAME``).

It speaks the protocol of ``gripper-bridge/src/exec_ipc.rs``: requests over the
request-response service ``NAME/exec/request`` (then a notification on ``NAME/exec/wake``,
on which the idle executor blocks), progress from the publish-subscribe service
``NAME/exec/progress``, with a notification on ``NAME/exec/notify`` after every message.

How it waits: for progress it blocks on its ``NAME/exec/notify`` listener in slices of at
most 100 ms and looks for messages after every return, as ``ProgressWatch`` in Rust does;
it never spins. The executor does not notify replies, so for a reply it sleeps between
looks, 50 µs doubling to 0.5 ms — the Rust client's own policy without its spin phase
(a request is answered within microseconds; requests come at a cell controller's rate).
"""

from __future__ import annotations

import ctypes
import math
import os
import time
from dataclasses import dataclass, field
from typing import Iterator, Optional, Union

import iceoryx2 as iox2

from . import _exec_wire as x
from ._open import open_served
from .client import _IPC_ERRORS, _SETUP_ERRORS, _quiet_logs
from .errors import PlannerError, PlannerTimeout, ProtocolError, ServerNotFound
from .model import Pose, PoseBox

#: The executor name ``gripper-bridge`` uses unless told otherwise.
DEFAULT_EXECUTOR = "gripper/executor"

#: The longest one block on the progress listener lasts.
WAIT_SLICE = 0.1

_REPLY_SIZE = ctypes.sizeof(x.ExecReply)
_PROGRESS_SIZE = ctypes.sizeof(x.ExecProgress)
_U32_MAX = 0xFFFF_FFFF


class ExecutorError(PlannerError):
    """The executor refused a request; ``status`` is the documented name (``busy``,
    ``not_running``, ``nothing_to_resume``, ``start_unknown``, ``bad_request``,
    ``shutting_down``), ``reply`` the executor's state as :meth:`ExecutorClient.status`
    gives it."""

    def __init__(self, status: str, message: str, reply: dict):
        super().__init__(message)
        #: The documented status name.
        self.status = status
        #: The state the refusal carried (the keys of ``status()``).
        self.reply = reply


def _name(enum_type, code: int) -> Optional[str]:
    """A code's name, ``None`` for 0 (checked before: every code is known)."""
    return enum_type(code).wire_name if code else None


def _config(v: int) -> Optional[int]:
    return None if v == x.NO_CONFIG else v


def _seq(v: int) -> Optional[int]:
    return None if v == x.NO_SCHEDULE_SEQ else v


def _check_codes(what: str, m, pairs, flags_all: int) -> None:
    """The executor's ``validate``: a message from another process is checked."""
    if m.version != x.EXECUTOR_PROTOCOL_VERSION:
        raise ProtocolError(
            f"{what}: executor protocol version {m.version}, expected "
            f"{x.EXECUTOR_PROTOCOL_VERSION}"
        )
    for enum_type, code, optional in pairs:
        if optional and code == 0:
            continue
        try:
            enum_type(code)
        except ValueError:
            raise ProtocolError(f"{what}: unknown {enum_type.__name__} code {code}") from None
    if m.flags & ~flags_all:
        raise ProtocolError(f"{what}: unknown flag bits {m.flags & ~flags_all:#x}")
    if m.text_str() is None:
        raise ProtocolError(f"{what}: text length out of range or not UTF-8")


def _status_dict(r: x.ExecReply) -> dict:
    """A reply as ``gripper-bridge status --json`` prints it (without ``schema_version``)."""
    alive = bool(r.flags & x.REPLY_CONTROLLER_ALIVE)
    pose = None
    if r.flags & x.REPLY_POSE_KNOWN:
        pose = {"base_face": r.base_face, "x": r.x, "y": r.y, "theta": r.theta}
    return {
        "status": x.ReplyStatus(r.status).wire_name,
        "state": x.ExecState(r.state).wire_name,
        "goal_id": r.goal_id,
        "outcome": _name(x.Outcome, r.outcome),
        "reason": _name(x.Reason, r.reason),
        "configuration": _config(r.configuration),
        "step": r.step,
        "steps": r.steps,
        "phase": r.phase,
        "schedule_seq": _seq(r.schedule_seq),
        "completed_steps": r.completed_steps,
        "resumable": bool(r.flags & x.REPLY_RESUMABLE),
        "interrupted": bool(r.flags & x.REPLY_INTERRUPTED),
        "controller_alive": alive,
        "controller_pose": pose,
        "controller_jaw": r.jaw if alive else None,
        "text": r.text_str() or "",
    }


@dataclass(frozen=True)
class Progress:
    """One progress message. ``kind`` is its name (``accepted``, ``planned``, ``placed``,
    ``step_started``, ``command_sent``, ``command_done``, ``step_done``, ``finished``);
    ``outcome`` and ``reason`` are set on ``finished`` only, ``configuration`` there is
    where the object is. ``latency_us``: publishing to receipt here, as the command line
    measures it."""

    kind: str
    goal_id: int
    msg_seq: int
    step: int
    steps: int
    phase: int
    schedule_seq: Optional[int]
    command_seq: int
    from_config: Optional[int]
    to_config: Optional[int]
    completed_steps: int
    pose: Optional[Pose]
    jaw: float
    fault: Optional[str]
    since_request_us: int
    latency_us: float
    outcome: Optional[str] = None
    reason: Optional[str] = None
    configuration: Optional[int] = None

    @property
    def finished(self) -> bool:
        """Whether this is the goal's last message."""
        return self.kind == "finished"

    def to_dict(self) -> dict:
        """The line ``gripper-bridge watch --json`` prints for it (without
        ``schema_version``); ``latency_us`` is this client's measurement."""
        d = {
            "kind": self.kind,
            "goal_id": self.goal_id,
            "msg_seq": self.msg_seq,
            "step": self.step,
            "steps": self.steps,
            "phase": self.phase,
            "schedule_seq": self.schedule_seq,
            "command_seq": self.command_seq,
            "from": self.from_config,
            "to": self.to_config,
            "completed_steps": self.completed_steps,
            "pose": None if self.pose is None else {
                "base_face": self.pose.base_face, "x": self.pose.x, "y": self.pose.y,
                "theta": self.pose.theta},
            "jaw": self.jaw,
            "fault": self.fault,
            "since_request_us": self.since_request_us,
            "latency_us": self.latency_us,
        }
        if self.finished:
            d.update(outcome=self.outcome, reason=self.reason, configuration=self.configuration)
        return d


def _progress(p: x.ExecProgress) -> Progress:
    _check_codes(
        "progress message",
        p,
        [(x.ProgressKind, p.kind, False), (x.Outcome, p.outcome, True), (x.Reason, p.reason, True)],
        x.PROGRESS_FLAGS_ALL,
    )
    kind = x.ProgressKind(p.kind)
    pose = Pose(p.base_face, p.x, p.y, p.theta) if p.flags & x.PROGRESS_POSE_KNOWN else None
    finished = kind == x.ProgressKind.FINISHED
    latency = max(time.time_ns() - p.sent_unix_ns, 0) / 1e3
    return Progress(
        kind=kind.wire_name,
        goal_id=p.goal_id,
        msg_seq=p.msg_seq,
        step=p.step,
        steps=p.steps,
        phase=p.phase,
        schedule_seq=_seq(p.schedule_seq),
        command_seq=p.command_seq,
        from_config=_config(p.from_config),
        to_config=_config(p.to_config),
        completed_steps=p.completed_steps,
        pose=pose,
        jaw=p.jaw,
        fault=(p.text_str() or "") if p.flags & x.PROGRESS_FAULT else None,
        since_request_us=p.since_request_us,
        latency_us=latency,
        outcome=_name(x.Outcome, p.outcome) if finished else None,
        reason=_name(x.Reason, p.reason) if finished else None,
        configuration=_config(p.to_config) if finished else None,
    )


@dataclass(frozen=True)
class ExecResult:
    """How a goal ended: ``outcome`` is ``succeeded``, ``failed`` (with ``reason``) or
    ``cancelled``; ``configuration`` is where the object is (``None``: unknown), ``step``,
    ``phase``, ``schedule_seq`` where the run stopped, ``text`` the fault.
    ``progress``: the goal's messages this client received, in order (the last one is
    ``finished`` unless it was lost, then the result comes from a status request)."""

    goal_id: int
    outcome: str
    reason: Optional[str]
    configuration: Optional[int]
    step: int
    phase: int
    schedule_seq: Optional[int]
    text: str
    progress: list = field(default_factory=list)

    @property
    def succeeded(self) -> bool:
        """Whether the object reached the goal."""
        return self.outcome == "succeeded"


#: A goal: a configuration id, the configuration nearest a pose, or a pose box.
Goal = Union[int, Pose, PoseBox]
#: A start: ``None`` (where the object is), a configuration id, or an observed pose box.
Start = Union[None, int, Pose, PoseBox]


def _u32(value: int, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{what} must be an int, got {type(value).__name__}")
    if not 0 <= value <= _U32_MAX:
        raise ValueError(f"{what} {value} is out of range (0..{_U32_MAX})")
    return value


def _finite(b: PoseBox, what: str) -> None:
    # Refused here with the field named rather than as `bad_request` from the executor.
    for name, v in (("x", b.pose.x), ("y", b.pose.y), ("theta", b.pose.theta)):
        if not math.isfinite(v):
            raise ValueError(f"{what} {name} must be finite, got {v}")
    for name, v in (("dx", b.dx), ("dy", b.dy), ("dtheta", b.dtheta)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{what} {name} must be finite and at least 0, got {v}")


class ExecutorClient:
    """A client of one executor. Not thread-safe: one client per thread.

    ``timeout`` (seconds) bounds connecting and every reply; raises
    :class:`ServerNotFound` when no executor serves ``name`` within it. The client
    subscribes to the executor's progress when it connects, so :meth:`watch` and
    ``submit(..., wait=True)`` see every message of a goal from ``accepted`` on.
    """

    def __init__(self, name: str = DEFAULT_EXECUTOR, timeout: float = 5.0):
        _quiet_logs()
        self.name = name
        self.timeout = float(timeout)
        self._port = self._wake = self._subscriber = self._listener = None
        try:
            self._connect()
        except _SETUP_ERRORS + (
            iox2.PublishSubscribeOpenOrCreateError,
            iox2.EventOpenOrCreateError,
            iox2.SubscriberCreateError,
        ) as e:
            raise PlannerError(
                f"iceoryx2 setup failed for the executor `{name}`: {type(e).__name__}: {e}"
            ) from e

    def _service_name(self, suffix: str):
        full = f"{self.name}/exec/{suffix}"
        try:
            return iox2.ServiceName.new(full)
        except iox2.SemanticStringError as e:
            raise PlannerError(f"invalid executor name `{self.name}`: {e}") from e

    def _event(self, suffix: str, listeners: int, notifiers: int):
        # Created with exactly the executor's limits: either side may come first.
        return (
            self._node.service_builder(self._service_name(suffix))
            .event()
            .max_listeners(listeners)
            .max_notifiers(notifiers)
            .max_nodes(x.MAX_NODES)
            .disable_notifier_created_event()
            .disable_notifier_dropped_event()
            .disable_notifier_dead_event()
            .open_or_create()
        )

    def _connect(self) -> None:
        self._next_id = (os.getpid() & 0xFFFF_FFFF) << 32
        request_name = self._service_name("request")
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("gripper-exec-client-py"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        # Progress first, so that nothing published after connecting is missed.
        self._progress_service = (
            self._node.service_builder(self._service_name("progress"))
            .publish_subscribe(x.ExecProgress)
            .max_publishers(2)
            .max_subscribers(x.MAX_WATCHERS)
            .max_nodes(x.MAX_NODES)
            .subscriber_max_buffer_size(x.PROGRESS_BUFFER)
            .history_size(0)
            .enable_safe_overflow(True)
            .open_or_create()
        )
        self._subscriber = self._progress_service.subscriber_builder().create()
        self._notify_service = self._event("notify", x.MAX_WATCHERS, 2)
        self._listener = self._notify_service.listener_builder().create()
        deadline = time.monotonic() + self.timeout
        # Clients only open the request service: "no executor" must not look like silence.
        self._service, self._port = open_served(
            lambda: self._node.service_builder(request_name)
            .request_response(x.ExecRequest, x.ExecReply)
            .open(),
            deadline,
            self._no_executor,
            lambda e: f"cannot open the executor service `{self.name}/exec/request`: {e} "
            f"(an executor of another protocol version than {x.EXECUTOR_PROTOCOL_VERSION}?)",
        )
        self._wake_service = self._event("wake", 2, x.MAX_CLIENTS)
        self._wake = self._wake_service.notifier_builder().create()

    def _no_executor(self) -> str:
        return (
            f"no executor serves `{self.name}` (waited {self.timeout:g} s); start one with "
            f"`gripper-bridge executor --name {self.name} --service PLANNER --controller C`"
        )

    # ----------------------------------------------------------------- requests

    def _request(self, wire: x.ExecRequest) -> x.ExecReply:
        try:
            return self._exchange(wire)
        except _IPC_ERRORS as e:
            raise PlannerError(
                f"IPC failure on the executor `{self.name}`: {type(e).__name__}: {e}"
            ) from e

    def _exchange(self, wire: x.ExecRequest) -> x.ExecReply:
        self._next_id = (self._next_id + 1) & 0xFFFF_FFFF_FFFF_FFFF
        wire.version = x.EXECUTOR_PROTOCOL_VERSION
        wire.request_id = self._next_id
        deadline = time.monotonic() + self.timeout
        pending = self._port.loan_uninit().write_payload(wire).send()
        try:
            if pending.number_of_server_connections == 0:
                raise ServerNotFound(self._no_executor())
            self._wake.notify()
            pause = 50e-6
            while True:
                # Read before the receive: a reply sent before the executor let go of the
                # request is then in the buffer, so "closed" is never said with a reply
                # waiting (the executor answers and lets go at once).
                connected = pending.is_connected
                response = pending.receive()
                if response is not None:
                    try:
                        reply = x.ExecReply.from_buffer_copy(
                            ctypes.string_at(response.payload_ptr, _REPLY_SIZE)
                        )
                    finally:
                        response.delete()
                    _check_codes(
                        "executor reply",
                        reply,
                        [
                            (x.ReplyStatus, reply.status, False),
                            (x.ExecState, reply.state, False),
                            (x.Outcome, reply.outcome, True),
                            (x.Reason, reply.reason, True),
                        ],
                        x.REPLY_FLAGS_ALL,
                    )
                    if reply.request_id == wire.request_id:
                        return reply
                    continue
                if not connected:
                    raise PlannerError(
                        f"the executor `{self.name}` closed request {wire.request_id} "
                        "without a reply"
                    )
                if time.monotonic() >= deadline:
                    raise PlannerTimeout(
                        f"the executor `{self.name}` did not answer within {self.timeout:g} s"
                    )
                time.sleep(pause)
                pause = min(pause * 2, 0.0005)
        finally:
            pending.delete()

    def _ok(self, wire: x.ExecRequest) -> x.ExecReply:
        reply = self._request(wire)
        if reply.status != x.ReplyStatus.OK:
            status = x.ReplyStatus(reply.status).wire_name
            text = reply.text_str() or ""
            raise ExecutorError(
                status, f"the executor answers {status}: {text}".rstrip(": "), _status_dict(reply)
            )
        return reply

    def status(self) -> dict:
        """The executor's state, as ``gripper-bridge status --json`` gives it: ``state``,
        ``goal_id``, ``outcome`` and ``reason`` of the last goal (``None`` while it
        runs), ``configuration`` (where the object is; ``None``: unknown), ``step``,
        ``steps``, ``phase``, ``schedule_seq``, ``completed_steps``, ``resumable``,
        ``interrupted``, ``controller_alive``, ``controller_pose``, ``controller_jaw``,
        ``text`` (the last fault), and ``status`` (``ok``)."""
        return _status_dict(self._request(x.ExecRequest(kind=x.RequestKind.STATUS)))

    def submit(
        self,
        goal: Goal,
        start: Start = None,
        robust: bool = False,
        wait: bool = False,
    ) -> Union[int, ExecResult]:
        """Plans from ``start`` to ``goal`` and executes the plan.

        ``goal``: a configuration id, a :class:`Pose` (the configuration nearest to it) or
        a :class:`PoseBox` (any configuration whose pose lies in the box: a pose with
        tolerances). ``start``: ``None`` (where the executor knows the object is), a
        configuration id, or the observed pose (a :class:`Pose` or :class:`PoseBox` with
        its uncertainty). ``robust``: the most robust of the shortest plans.

        Returns the goal id, or with ``wait`` the :class:`ExecResult` once the goal ended.
        Raises :class:`ExecutorError` when refused (``busy``, ``start_unknown``, ...).
        """
        wire = x.ExecRequest(kind=x.RequestKind.SUBMIT, flags=x.REQUEST_ROBUST if robust else 0)
        if start is None:
            wire.start_kind = x.StartKind.CURRENT
        elif isinstance(start, (Pose, PoseBox)):
            b = start if isinstance(start, PoseBox) else PoseBox(start)
            _finite(b, "start")
            wire.start_kind = x.StartKind.OBSERVED
            wire.observed_base_face = _u32(b.pose.base_face, "base_face")
            wire.observed_x, wire.observed_y, wire.observed_theta = b.pose.x, b.pose.y, b.pose.theta
            wire.observed_dx, wire.observed_dy, wire.observed_dtheta = b.dx, b.dy, b.dtheta
        else:
            wire.start_kind = x.StartKind.CONFIG
            wire.start = _u32(start, "start")
        if isinstance(goal, (Pose, PoseBox)):
            b = goal if isinstance(goal, PoseBox) else PoseBox(goal)
            _finite(b, "goal")
            wire.goal_kind = x.GoalKind.REGION if isinstance(goal, PoseBox) else x.GoalKind.POSE
            wire.goal_base_face = _u32(b.pose.base_face, "base_face")
            wire.goal_x, wire.goal_y, wire.goal_theta = b.pose.x, b.pose.y, b.pose.theta
            wire.goal_dx, wire.goal_dy, wire.goal_dtheta = b.dx, b.dy, b.dtheta
        else:
            wire.goal_kind = x.GoalKind.CONFIG
            wire.goal = _u32(goal, "goal")
        return self._start(wire, wait)

    def resume(self, wait: bool = False) -> Union[int, ExecResult]:
        """Continues the last cancelled or failed goal's plan after its last completed
        step (no replanning). The goal id, or with ``wait`` its :class:`ExecResult`.
        Raises :class:`ExecutorError` ``nothing_to_resume`` or ``busy``."""
        return self._start(x.ExecRequest(kind=x.RequestKind.RESUME), wait)

    def _start(self, wire: x.ExecRequest, wait: bool) -> Union[int, ExecResult]:
        # Messages of earlier goals still buffered are not this goal's.
        self._drain()
        goal = self._ok(wire).goal_id
        return self._result(goal) if wait else goal

    def cancel(self, wait: bool = True) -> dict:
        """Stops the running goal at once, in the safe state (a motion in progress is
        halted where it is). With ``wait``, returns the status once the run stopped (its
        ``outcome`` is ``cancelled`` unless the goal ended first), else the reply to the
        cancel. Raises :class:`ExecutorError` ``not_running`` when nothing runs."""
        reply = self._ok(x.ExecRequest(kind=x.RequestKind.CANCEL))
        if not wait:
            return _status_dict(reply)
        self._result(reply.goal_id)
        return self.status()

    def _result(self, goal: int) -> ExecResult:
        """Waits for goal ``goal`` to end: its ``finished`` message, or — if that was
        lost, or the executor went away — a status request, made at most once a second."""
        seen = []
        last_check = time.monotonic()
        while True:
            p = self._next(min(WAIT_SLICE * 2, 1.0))
            if p is not None and p.goal_id == goal:
                seen.append(p)
                if p.finished:
                    return ExecResult(
                        goal, p.outcome, p.reason, p.configuration, p.step, p.phase,
                        p.schedule_seq, p.fault or "", seen,
                    )
            if time.monotonic() - last_check < 1.0:
                continue
            last_check = time.monotonic()
            s = self.status()
            if s["goal_id"] == goal and s["state"] != "idle":
                continue
            # Whatever is still queued comes first.
            while (p := self._next(0.05)) is not None:
                if p.goal_id == goal:
                    seen.append(p)
                    if p.finished:
                        return ExecResult(
                            goal, p.outcome, p.reason, p.configuration, p.step, p.phase,
                            p.schedule_seq, p.fault or "", seen,
                        )
            if s["goal_id"] != goal:
                raise ProtocolError(f"the executor no longer reports goal {goal}")
            return ExecResult(
                goal, s["outcome"], s["reason"], s["configuration"], s["step"], s["phase"],
                s["schedule_seq"], s["text"], seen,
            )

    # ----------------------------------------------------------------- progress

    def _drain(self) -> None:
        try:
            while (sample := self._subscriber.receive()) is not None:
                # Released at once: a subscriber may hold only a few samples.
                sample.delete()
        except _IPC_ERRORS as e:
            raise PlannerError(f"IPC failure on the executor `{self.name}`: {e}") from e

    def _next(self, timeout: float) -> Optional[Progress]:
        """The next progress message, blocking at most ``timeout`` s (``None``: none)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                sample = self._subscriber.receive()
            except _IPC_ERRORS as e:
                raise PlannerError(f"IPC failure on the executor `{self.name}`: {e}") from e
            if sample is not None:
                try:
                    raw = x.ExecProgress.from_buffer_copy(
                        ctypes.string_at(sample.payload_ptr, _PROGRESS_SIZE)
                    )
                finally:
                    sample.delete()
                return _progress(raw)
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            try:
                # The executor notifies after publishing; a notification that came before
                # this wait is pending and returns at once. The slice bounds a wait for
                # a notification lost with a dead executor.
                self._listener.timed_wait(iox2.Duration.from_secs_f64(min(left, WAIT_SLICE)))
            except iox2.ListenerWaitError:
                pass

    def watch(
        self, goal_id: Optional[int] = None, until_finished: bool = False,
        timeout: Optional[float] = None,
    ) -> Iterator[Progress]:
        """The progress messages as they come (:class:`Progress`), blocking between them
        without spinning. ``goal_id``: that goal's only; ``until_finished``: stop after a
        ``finished`` message; ``timeout``: stop when no message came for that long
        (``None``: wait for ever). Messages published since the client connected (or
        since the last ``submit``/``resume``) are delivered first, up to 1024."""
        while True:
            p = self._next(math.inf if timeout is None else timeout)
            if p is None:
                return
            if goal_id is not None and p.goal_id != goal_id:
                continue
            yield p
            if until_finished and p.finished:
                return

    # ----------------------------------------------------------------- lifetime

    def close(self) -> None:
        """Releases the ports (also done when the client is collected)."""
        for attr in ("_wake", "_port", "_listener", "_subscriber"):
            port = getattr(self, attr, None)
            if port is not None:
                port.delete()
                setattr(self, attr, None)

    def __enter__(self) -> "ExecutorClient":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
