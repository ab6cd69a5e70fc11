"""Watching a gripper controller: its periodic state report (controller protocol v1).

A controller ``C`` (``gripper-bridge sim --controller C``, or a real one speaking the same
protocol) publishes a ``gripper-controller/State/v1`` sample on the publish-subscribe
service ``C/state`` every few milliseconds (its heartbeat). This module only reads those
reports: commands are sent by ``gripper-bridge run``, which schedules them (see
``docs/bridge.md``).
"""

from __future__ import annotations

import ctypes
import time
from dataclasses import dataclass

import iceoryx2 as iox2

from . import _wire as w
from .errors import PlannerError, PlannerTimeout, ServerNotFound
from .model import Pose, wrap_angle

#: The controller name ``gripper-bridge`` uses unless told otherwise.
DEFAULT_CONTROLLER = "gripper/sim"

_STATE_SIZE = ctypes.sizeof(w.ControllerState)


@dataclass(frozen=True)
class ControllerReport:
    """One state report. ``pose`` is ``None`` unless the controller knows the object's
    pose (a simulator always does once it holds the object)."""

    flags: int
    pose: Pose | None
    jaw: float
    heartbeat: int
    session: int
    last_seq: int
    extended_pins: tuple

    @property
    def has_object(self) -> bool:
        """Whether the controller holds an object."""
        return bool(self.flags & w.STATE_HAS_OBJECT)

    @property
    def simulated(self) -> bool:
        """Whether the controller is a simulator."""
        return bool(self.flags & w.STATE_SIMULATED)

    @property
    def estop(self) -> bool:
        """Whether the emergency stop is pressed."""
        return bool(self.flags & w.STATE_ESTOP)

    @property
    def busy(self) -> bool:
        """Whether a command is being executed."""
        return bool(self.flags & w.STATE_BUSY)


class ControllerObserver:
    """Subscribes to controller ``controller``'s state reports.

    Raises :class:`ServerNotFound` when no such controller has published within
    ``timeout`` seconds.
    """

    def __init__(self, controller: str = DEFAULT_CONTROLLER, timeout: float = 2.0):
        iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
        self.controller = controller
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("controller-observer-py"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        name = iox2.ServiceName.new(f"{controller}/state")
        deadline = time.monotonic() + timeout
        while True:
            try:
                self._service = (
                    self._node.service_builder(name)
                    .publish_subscribe(w.ControllerState)
                    .open()
                )
                break
            except iox2.PublishSubscribeOpenError as e:
                if time.monotonic() >= deadline:
                    if "DoesNotExist" in str(e):
                        raise ServerNotFound(
                            f"no controller `{controller}` (start one with "
                            f"`gripper-bridge sim --controller {controller}`)"
                        ) from None
                    raise PlannerError(f"cannot open `{controller}/state`: {e}") from e
            time.sleep(0.01)
        self._subscriber = self._service.subscriber_builder().create()

    def report(self, timeout: float = 2.0) -> ControllerReport:
        """The next state report published from now on (so never a stale one), waiting
        at most ``timeout`` seconds. Polls every 2 ms: reports come every 10 ms."""
        # Drop what queued up before the call.
        while True:
            sample = self._subscriber.receive()
            if sample is None:
                break
            sample.delete()
        deadline = time.monotonic() + timeout
        while True:
            sample = self._subscriber.receive()
            if sample is not None:
                try:
                    s = w.ControllerState.from_buffer_copy(
                        ctypes.string_at(sample.payload_ptr, _STATE_SIZE)
                    )
                finally:
                    sample.delete()
                return _report(s)
            if time.monotonic() >= deadline:
                raise PlannerTimeout(
                    f"controller `{self.controller}` sent no state report within {timeout:g} s"
                )
            time.sleep(0.002)

    def close(self) -> None:
        """Releases the subscriber (also done when the observer is collected)."""
        if self._subscriber is not None:
            self._subscriber.delete()
            self._subscriber = None


def _report(s: w.ControllerState) -> ControllerReport:
    pose = None
    if s.flags & w.STATE_POSE_KNOWN:
        pose = Pose(s.base_face, s.x, s.y, wrap_angle(s.theta))
    n = min(s.pin_count, w.MAX_REPORTED_PINS)
    pins = tuple((p.q, p.r, p.extension) for p in s.pins[:n])
    return ControllerReport(
        flags=s.flags,
        pose=pose,
        jaw=s.jaw,
        heartbeat=s.heartbeat,
        session=s.session,
        last_seq=s.last_seq,
        extended_pins=pins,
    )
