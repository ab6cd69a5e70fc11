"""The example cell loop against the simulated controller and a real server."""

from __future__ import annotations

import json
import random
import subprocess
import sys

import gripper_planner as gp
from conftest import REPO, binary, unique
from gripper_planner.controller import ControllerObserver

EXAMPLE = REPO / "clients" / "python" / "examples" / "cell_loop.py"


def reachable_goals(client, rng, n):
    """A start and two goals: start → g1 (at least 2 steps) → g2 (at least 1)."""
    while True:
        a, b = rng.randrange(n), rng.randrange(n)
        try:
            if client.plan(a, b).steps < 2:
                continue
        except gp.PlanError:
            continue
        for _ in range(5000):
            c = rng.randrange(n)
            try:
                if client.plan(b, c).steps >= 1:
                    return a, b, c
            except gp.PlanError:
                pass


def test_cell_loop_observes_plans_executes_and_checks(client, server, workdir):
    controller = unique("sim")
    sim = subprocess.Popen(
        [binary("gripper-bridge"), "sim", "--controller", controller],
        stdout=subprocess.DEVNULL,
        stderr=open(workdir / "sim.log", "w"),
    )
    try:
        start, g1, g2 = reachable_goals(client, random.Random(4), client.info()["configurations"])
        done = subprocess.run(
            [sys.executable, str(EXAMPLE), "--service", server.service, "--controller",
             controller, "--bridge", binary("gripper-bridge"), "--start", str(start),
             "--goal", str(g1), "--goal", str(g2), "--timeout", "5"],
            capture_output=True, text=True, timeout=120,
        )
        assert done.returncode == 0, done.stderr
        summary = json.loads(done.stdout)
        assert summary["status"] == "ok"
        first, second = summary["cycles"]
        # The object was placed at the start, carried to g1, then from g1 to g2, along
        # the plans the server gives.
        assert (first["from"], first["to"], second["from"], second["to"]) == (start, g1, g1, g2)
        assert first["path"] == client.plan(start, g1).path
        assert second["path"] == client.plan(g1, g2).path
        assert first["captures"] >= 1
        # Independently of the example: the simulator now holds the object at g2's pose.
        report = ControllerObserver(controller).report()
        want = client.describe(g2).pose
        assert report.has_object and report.pose.base_face == want.base_face
        assert abs(report.pose.x - want.x) < 0.01 and abs(report.pose.y - want.y) < 0.01
        assert abs(gp.wrap_angle(report.pose.theta - want.theta)) < 1e-3
    finally:
        sim.terminate()
        sim.wait(timeout=10)
