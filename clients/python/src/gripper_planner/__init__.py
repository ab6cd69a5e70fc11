"""Python client of the in-hand manipulation planner service.

>>> from gripper_planner import PlannerClient
>>> client = PlannerClient("planner/plan", timeout=2.0)
>>> plan = client.plan(0, 100)
>>> plan.steps, plan.path

See ``docs/api.md`` ("Python") for the wire protocol it speaks and how it waits.
"""

from .client import DEFAULT_SERVICE, PlannerClient
from .errors import (
    ConnectionLost,
    PlanError,
    PlannerError,
    PlannerTimeout,
    ProtocolError,
    ServerNotFound,
)
from .model import Capture, Configuration, Plan, Pose, PoseBox, Region, wrap_angle

__all__ = [
    "DEFAULT_SERVICE",
    "Capture",
    "Configuration",
    "ConnectionLost",
    "Plan",
    "PlanError",
    "PlannerClient",
    "PlannerError",
    "PlannerTimeout",
    "Pose",
    "PoseBox",
    "ProtocolError",
    "Region",
    "ServerNotFound",
    "wrap_angle",
]

__version__ = "0.1.0"
