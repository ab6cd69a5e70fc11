"""Opening a request-response service the way both clients do: retried until it exists,
then a client port once a server serves it."""

from __future__ import annotations

import time
from typing import Callable, Tuple

import iceoryx2 as iox2

from .errors import PlannerError, ServerNotFound


def open_served(
    open_service: Callable[[], object],
    deadline: float,
    no_server: Callable[[], str],
    mismatch: Callable[[Exception], str],
) -> Tuple[object, object]:
    """``open_service()`` retried (1 ms doubling to 50 ms) until ``deadline``
    (``time.monotonic()``), then its client port once a server serves it.

    A service that does not exist by then raises ``ServerNotFound(no_server())``; one that
    exists but does not open (another protocol version) ``PlannerError(mismatch(e))``.
    Returns ``(service, port)``."""
    pause = 0.001
    while True:
        try:
            service = open_service()
            break
        except iox2.RequestResponseOpenError as e:
            if time.monotonic() >= deadline:
                if "DoesNotExist" in str(e):
                    raise ServerNotFound(no_server()) from None
                raise PlannerError(mismatch(e)) from e
        time.sleep(pause)
        pause = min(pause * 2, 0.05)
    port = service.client_builder().create()
    # The service can outlive its server (other clients keep it open).
    while service.dynamic_config.number_of_servers == 0:
        if time.monotonic() >= deadline:
            raise ServerNotFound(no_server())
        time.sleep(pause)
        pause = min(pause * 2, 0.05)
    return service, port
