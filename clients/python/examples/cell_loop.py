#!/usr/bin/env python3
"""A cell controller's loop: observe → plan → execute → check, against the simulator.

For every goal configuration in turn:

1. **observe** the object: the controller's state report gives its pose (a simulator
   that holds nothing yet gets the object placed at ``--start`` first);
2. **identify** the configuration holding it (``locate``: the nearest configuration on
   the observed base face, whose pose must match the observation), and list what would
   capture the observation with its uncertainty (``capture``);
3. **plan** from there to the goal with the Python client;
4. **execute** with ``gripper-bridge run`` (it asks the same server for the plan and
   drives the controller step by step), and check it executed the very plan the Python
   client got;
5. **check** the controller's next report: the object must be at the goal's pose.

Start the two servers first, e.g.::

    planner build --out default.graph
    planner serve --graph default.graph --service cell/plan &
    gripper-bridge sim --controller cell/sim &
    python cell_loop.py --service cell/plan --controller cell/sim --start 5 --goal 2345 --goal 5

Exit status 0 when every cycle passed its checks, 1 when one failed (no plan, a failed
execution, the object elsewhere than planned), 3 when a server cannot be reached.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys

from gripper_planner import (
    PlanError,
    PlannerClient,
    PlannerError,
    PlannerTimeout,
    PoseBox,
    ServerNotFound,
    wrap_angle,
)
from gripper_planner.controller import ControllerObserver

#: How far (mm) the observed position may be from a configuration's to count as held by
#: it: the simulator settles the object within about 1e-3 mm of the planned pose.
POSITION_TOLERANCE = 0.01
#: The same for the orientation (radians).
ANGLE_TOLERANCE = 1e-3


class CellError(Exception):
    """A cycle failed its checks."""


def pose_error(a, b) -> tuple:
    """(position error in mm, orientation error in rad) between two poses."""
    if a.base_face != b.base_face:
        return math.inf, math.inf
    return math.hypot(a.x - b.x, a.y - b.y), abs(wrap_angle(a.theta - b.theta))


def bridge_run(args, start: int, goal: int, place: bool) -> dict:
    """Executes the plan start → goal with ``gripper-bridge run``; its JSON outcome."""
    cmd = [
        args.bridge,
        "run",
        "--from",
        str(start),
        "--to",
        str(goal),
        "--service",
        args.service,
        "--controller",
        args.controller,
        "--json",
    ]
    if place:
        cmd.append("--place")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    try:
        outcome = json.loads(done.stdout)
    except json.JSONDecodeError:
        raise CellError(
            f"gripper-bridge run exited {done.returncode} without a JSON outcome: "
            f"{done.stderr.strip()}"
        ) from None
    if done.returncode != 0 or outcome.get("outcome") != "succeeded":
        raise CellError(
            f"execution {start} -> {goal} failed (exit {done.returncode}): "
            f"{outcome.get('error') or outcome.get('report', {}).get('failure')}"
        )
    return outcome


def cycle(args, client: PlannerClient, observer: ControllerObserver, goal: int) -> dict:
    """One observe → plan → execute → check cycle; what it found, for the summary."""
    # 1. Observe.
    report = observer.report()
    if not report.has_object or report.pose is None:
        log(f"the controller holds no object: placing it at configuration {args.start}")
        bridge_run(args, args.start, args.start, place=True)
        report = observer.report()
        if report.pose is None:
            raise CellError("the controller reports no object pose after placing it")
    seen = report.pose
    log(
        f"observed: base {seen.base_face}, x {seen.x:.4f} mm, y {seen.y:.4f} mm, "
        f"θ {seen.theta:.4f} rad"
    )
    # 2. Identify.
    here = client.locate(seen)
    dpos, dang = pose_error(seen, here.pose)
    if dpos > POSITION_TOLERANCE or dang > ANGLE_TOLERANCE:
        raise CellError(
            f"the object is {dpos:.4f} mm / {dang:.4f} rad from the nearest configuration "
            f"{here.id}: not held by a configuration of the graph"
        )
    dx, dy, dt = args.uncertainty
    captures = client.capture(PoseBox(seen, dx, dy, dt))
    log(
        f"held by configuration {here.id}; {len(captures)} configurations capture the "
        f"observation ±({dx}, {dy}, {dt})"
    )
    # 3. Plan.
    plan = client.plan(here.id, goal)
    log(f"plan {here.id} -> {goal}: {plan.steps} steps {plan.path}")
    # 4. Execute.
    outcome = bridge_run(args, here.id, goal, place=False)
    if outcome.get("path") != plan.path:
        raise CellError(
            f"the bridge executed {outcome.get('path')}, the client planned {plan.path}"
        )
    # 5. Check.
    after = observer.report()
    target = plan.configurations[-1].pose
    if after.pose is None:
        raise CellError("the controller reports no object pose after the run")
    dpos, dang = pose_error(after.pose, target)
    if dpos > POSITION_TOLERANCE or dang > ANGLE_TOLERANCE:
        raise CellError(
            f"after the run the object is {dpos:.4f} mm / {dang:.4f} rad from configuration "
            f"{goal}'s pose"
        )
    log(f"checked: the object is at configuration {goal}'s pose ({dpos:.2e} mm, {dang:.2e} rad)")
    return {
        "from": here.id,
        "to": goal,
        "steps": plan.steps,
        "path": plan.path,
        "captures": len(captures),
        "position_error": dpos,
        "angle_error": dang,
    }


def log(msg: str) -> None:
    """Progress, on stderr (stdout is for the JSON summary)."""
    print(msg, file=sys.stderr, flush=True)


def widths(text: str) -> tuple:
    """``DX,DY,DTHETA`` (mm, mm, rad), each >= 0."""
    parts = [float(p) for p in text.split(",")]
    if len(parts) != 3 or any(not math.isfinite(p) or p < 0 for p in parts):
        raise argparse.ArgumentTypeError("expected DX,DY,DTHETA, each finite and >= 0")
    return tuple(parts)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--service", default="planner/plan", help="planner service name")
    parser.add_argument("--controller", default="gripper/sim", help="controller name")
    parser.add_argument(
        "--bridge",
        default=shutil.which("gripper-bridge") or "gripper-bridge",
        help="the gripper-bridge binary",
    )
    parser.add_argument(
        "--start",
        type=int,
        default=5,
        help="where to place the object if the simulator holds none (configuration id)",
    )
    parser.add_argument(
        "--goal", type=int, action="append", required=True, help="goal configuration id (repeatable)"
    )
    parser.add_argument(
        "--uncertainty",
        type=widths,
        default=(0.05, 0.05, 0.005),
        help="the observation's uncertainty DX,DY,DTHETA (mm, mm, rad) [default: 0.05,0.05,0.005]",
    )
    parser.add_argument("--timeout", type=float, default=2.0, help="seconds per reply")
    args = parser.parse_args(argv)
    try:
        client = PlannerClient(args.service, timeout=args.timeout)
        observer = ControllerObserver(args.controller, timeout=args.timeout)
        cycles = [cycle(args, client, observer, g) for g in args.goal]
    except (ServerNotFound, PlannerTimeout) as e:
        log(f"error: {e}")
        print(json.dumps({"status": "unreachable", "error": str(e)}))
        return 3
    except PlanError as e:
        log(f"error: no plan: {e}")
        print(json.dumps({"status": e.status, "error": str(e)}))
        return 1
    except (CellError, PlannerError, subprocess.TimeoutExpired) as e:
        log(f"error: {e}")
        print(json.dumps({"status": "failed", "error": str(e)}))
        return 1
    print(json.dumps({"status": "ok", "cycles": cycles}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
