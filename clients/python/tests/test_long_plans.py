"""Answers longer than one reply (256 configurations) come in parts, reassembled whole."""

from __future__ import annotations

import gripper_planner as gp
from conftest import binary, run_json

MAX = 256


def test_plans_of_any_length_are_reassembled(chain_server, chain_graph):
    with gp.PlannerClient(chain_server.service, timeout=5.0) as client:
        for goal in [1, MAX - 2, MAX - 1, MAX, MAX + 1, 2 * MAX, 3 * MAX + 7, 999]:
            plan = client.plan(0, goal)
            assert plan.steps == goal
            assert plan.path == list(range(goal + 1))
            assert [c.id for c in plan.configurations] == plan.path
            # The chain's poses are 0.1 mm apart in x: every part landed in its place.
            assert all(abs(c.x - (10.0 + 0.1 * c.id)) < 1e-9 for c in plan.configurations)
        # The longest, against the CLI in process.
        _, doc = run_json(binary("planner"), "plan", "--graph", str(chain_graph), "--from", "0",
                          "--to", "999", "--json")
        plan = client.plan(0, 999)
        for key, value in plan.to_dict().items():
            assert doc[key] == value, key
        # A limit just short of a long plan: refused, with the limit as the detail.
        try:
            client.plan(0, 999, max_steps=998)
            raise AssertionError("a 999-step plan within 998 steps")
        except gp.PlanError as e:
            assert (e.status, e.detail) == ("step_limit_exceeded", 998)
        # Backwards along the chain: no path.
        try:
            client.plan(999, 0)
            raise AssertionError("a plan against the chain's direction")
        except gp.PlanError as e:
            assert e.status == "not_reachable"
