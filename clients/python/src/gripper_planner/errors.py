"""Exceptions of the planner client.

Every failure of a call is a :class:`PlannerError`; which subclass says what to do about
it: :class:`PlanError` is the server's answer to the question (a refusal, with its
documented status name), the others are about reaching the server.
"""

from __future__ import annotations


class PlannerError(Exception):
    """Base of every error this package raises."""


class PlanError(PlannerError):
    """The server refused the request; ``status`` is the documented status name.

    The names are those of ``docs/api.md`` and of the ``status`` field in the
    ``planner`` command's JSON: ``unknown_config``, ``unreachable_other_base_face``,
    ``unreachable_other_component``, ``not_reachable``, ``step_limit_exceeded``,
    ``no_config_near_pose``, ``no_capture``, ``no_config_in_region``, ``bad_field``,
    ``step_limit_zero``, ``reload_failed``, ``internal``, ``unknown_kind``,
    ``bad_version``.
    """

    def __init__(self, status: str, detail: int, message: str, text: str | None = None):
        super().__init__(message)
        #: The documented status name.
        self.status = status
        #: The status detail (the id, the limit, the field code: see ``docs/api.md``).
        self.detail = detail
        #: The server's text (the reason of a failed reload), if any.
        self.text = text


class ServerNotFound(PlannerError):
    """No planner server serves the service (never started, or gone)."""


class PlannerTimeout(PlannerError):
    """The request went out but no reply came within the client's timeout."""


class ConnectionLost(PlannerError):
    """The server dropped the request without replying (it stopped or died)."""


class ProtocolError(PlannerError):
    """The reply does not follow the protocol (a server of another build?)."""
