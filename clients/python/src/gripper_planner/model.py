"""What requests ask about and what answers carry, as plain Python values.

Units: lengths in the object mesh's units (millimetres for the shipped files), angles in
radians. Angles in answers are wrapped to (−π, π], as in the ``planner`` command's JSON.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional


def wrap_angle(a: float) -> float:
    """``a`` wrapped to (−π, π], computed as the Rust side does (bit for bit)."""
    pi, tau = math.pi, math.tau
    r = a - tau if a > pi else (a + tau if a <= -pi else a)
    if -pi < r <= pi:
        return r
    # Rust's rem_euclid: the remainder of the truncating division, made non-negative.
    r = math.fmod(a, tau)
    if r < 0.0:
        r += tau
    return r - tau if r > pi else r


@dataclass(frozen=True)
class Pose:
    """A pose on one base face: the base face's centroid (x, y) and the angle θ of its
    first edge from the gripper's x axis (``model.md``)."""

    base_face: int
    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class PoseBox:
    """A pose with half-widths: every pose with ``|x' − x| <= dx``, ``|y' − y| <= dy``,
    ``|θ' − θ| <= dθ`` on the same base face.

    As a start it is an observation with its uncertainty (the plan begins with a
    configuration that captures the whole box); as a goal it is a region (the plan ends
    at the first configuration whose pose lies in it). ``dtheta`` is at most π.
    """

    pose: Pose
    dx: float = 0.0
    dy: float = 0.0
    dtheta: float = 0.0


#: A goal region is a pose box.
Region = PoseBox


@dataclass(frozen=True)
class Configuration:
    """One configuration, with the same fields as the ``planner`` command's JSON.

    ``margin`` is the margin (length units) of the pose the object comes from for this
    configuration (the previous configuration's pose in a plan, the observed box for the
    first configuration of a plan from a pose and in a capture list); ``None`` where the
    object comes from nowhere (the start of a plan from an id, ``describe``).
    """

    id: int
    base_face: int
    faces: tuple
    pins: tuple
    jaw: float
    jaw_critical: float
    jaw_usable: float
    x: float
    y: float
    theta: float
    margin: Optional[float] = None

    @property
    def pose(self) -> Pose:
        """The configuration's object pose."""
        return Pose(self.base_face, self.x, self.y, self.theta)

    def to_dict(self) -> dict:
        """The configuration as the ``planner`` command's JSON shows it (no margin)."""
        return {
            "id": self.id,
            "base_face": self.base_face,
            "faces": list(self.faces),
            "pins": [list(p) for p in self.pins],
            "jaw": self.jaw,
            "jaw_critical": self.jaw_critical,
            "jaw_usable": self.jaw_usable,
            "x": self.x,
            "y": self.y,
            "theta": self.theta,
        }


@dataclass(frozen=True)
class Plan:
    """A plan: ``steps`` transitions through the configurations ``path`` (``steps + 1``
    ids; the first captures the observed box when the plan starts from a pose).

    ``margins`` has one entry per transition, led by the capture's margin for a plan from
    a pose, as in the CLI's JSON; ``robustness`` is their least (``None`` for a plan of
    no transition from an id).
    """

    steps: int
    path: list
    configurations: list
    margins: list
    robustness: Optional[float]
    robust: bool
    graph_hash: str
    from_pose: bool = False
    extra: dict = field(default_factory=dict, compare=False)

    def to_dict(self) -> dict:
        """The plan with the fields and names of ``planner plan --json``."""
        doc = {"status": "ok"}
        if self.from_pose:
            doc["capture"] = self.path[0] if self.path else None
        else:
            doc["from"] = self.path[0] if self.path else None
        doc.update(
            {
                "to": self.path[-1] if self.path else None,
                "steps": self.steps,
                "path": list(self.path),
                "margins": list(self.margins),
                "robustness": self.robustness,
                "robust": self.robust,
                "graph_hash": self.graph_hash,
                "configurations": [c.to_dict() for c in self.configurations],
            }
        )
        return doc


@dataclass(frozen=True)
class Capture:
    """One configuration that captures an observed box, with the box's margin."""

    id: int
    margin: float
    configuration: Configuration
