"""The Python client against a real ``planner serve``, checked against the ``planner``
command answering the same questions in process on the same graph file (an independent
path: the library without the service, the wire or this package)."""

from __future__ import annotations

import math
import random

import pytest

import gripper_planner as gp
from conftest import binary, run_json

# Fields of the CLI's plan document that echo the question or time it, not the answer.
ECHO = {"schema_version", "micros", "pose", "uncertainty", "goal_pose", "goal_tolerance"}


def cli_plan(graph, *question: str) -> tuple:
    """``planner plan --json`` on ``graph``: (exit status, document)."""
    return run_json(binary("planner"), "plan", "--graph", str(graph), *question, "--json",
                    check_exit=None)


def pose_arg(p: gp.Pose) -> str:
    # repr round-trips a float exactly, so the CLI parses the very number sent.
    return f"{p.base_face},{p.x!r},{p.y!r},{p.theta!r}"


def assert_same_plan(plan: gp.Plan, doc: dict) -> None:
    mine = plan.to_dict()
    assert set(doc) - ECHO == set(mine), (sorted(doc), sorted(mine))
    for key, value in mine.items():
        assert doc[key] == value, key


@pytest.fixture(scope="module")
def pairs(server):
    """Seeded random pairs: 25 with a plan of at least one step, and every refusal met
    among the first 2,000 tries (asked of the server: the CLI then answers each)."""
    rng = random.Random(15)
    client = gp.PlannerClient(server.service, timeout=5.0)
    n = client.info()["configurations"]
    ok, refused = [], {}
    for _ in range(2000):
        a, b = rng.randrange(n), rng.randrange(n)
        try:
            if client.plan(a, b).steps >= 1 and len(ok) < 25:
                ok.append((a, b))
        except gp.PlanError as e:
            refused.setdefault(e.status, (a, b))
        if len(ok) == 25 and len(refused) >= 3:
            break
    assert len(ok) == 25 and len(refused) >= 3, (ok, refused)
    return ok, refused


def test_info_is_the_servers_as_the_cli_reports_it(client, server, default_graph):
    info = client.info()
    _, doc = run_json(binary("planner"), "query", "--info", "--json", "--service", server.service)
    for key, value in info.items():
        assert doc[key] == value, key
    assert info["graph_path"] == str(default_graph.resolve())
    assert len(info["graph_hash"]) == 16 and int(info["graph_hash"], 16) >= 0


def test_plans_between_ids_are_the_clis(client, default_graph, pairs):
    ok, refused = pairs
    for a, b in ok:
        status, doc = cli_plan(default_graph, "--from", str(a), "--to", str(b))
        assert status == 0, doc
        plan = client.plan(a, b)
        assert_same_plan(plan, doc)
        assert plan.path[0] == a and plan.path[-1] == b
        assert len(plan.configurations) == plan.steps + 1
        assert all(-math.pi < c.theta <= math.pi for c in plan.configurations)
    # Refusals: the same status name as the CLI's JSON, and the CLI's exit status 1.
    for status_name, (a, b) in refused.items():
        status, doc = cli_plan(default_graph, "--from", str(a), "--to", str(b))
        with pytest.raises(gp.PlanError) as err:
            client.plan(a, b)
        assert err.value.status == status_name == doc["status"]
        assert status == 1


def test_step_limits_are_the_clis(client, default_graph, pairs):
    ok, _ = pairs
    a, b = max(ok, key=lambda p: client.plan(*p).steps)
    steps = client.plan(a, b).steps
    assert steps >= 2
    # At the limit: the plan; one below: refused with the limit as the detail.
    status, doc = cli_plan(default_graph, "--from", str(a), "--to", str(b),
                           "--max-steps", str(steps))
    assert status == 0
    assert_same_plan(client.plan(a, b, max_steps=steps), doc)
    status, doc = cli_plan(default_graph, "--from", str(a), "--to", str(b),
                           "--max-steps", str(steps - 1))
    with pytest.raises(gp.PlanError) as err:
        client.plan(a, b, max_steps=steps - 1)
    assert err.value.status == doc["status"] == "step_limit_exceeded"
    assert err.value.detail == steps - 1
    assert status == 1
    # The server refuses a limit of 0 (the wire's "no limit" is None).
    with pytest.raises(gp.PlanError) as err:
        client.plan(a, b, max_steps=0)
    assert err.value.status == "step_limit_zero"


def test_robust_plans_are_the_clis(client, default_graph, pairs):
    ok, _ = pairs
    for a, b in ok[:10]:
        status, doc = cli_plan(default_graph, "--from", str(a), "--to", str(b), "--robust")
        assert status == 0, doc
        plan = client.plan(a, b, robust=True)
        assert_same_plan(plan, doc)
        # Robust plans are still shortest, and at least as robust as the plain one.
        plain = client.plan(a, b)
        assert plan.steps == plain.steps
        assert plan.robustness >= plain.robustness


def test_pose_starts_and_goals_are_the_clis(client, default_graph, pairs):
    ok, _ = pairs
    rng = random.Random(7)
    compared = {}
    for a, b in ok[:10]:
        start = client.describe(a).pose
        observed = gp.Pose(start.base_face, start.x + rng.uniform(-0.02, 0.02),
                           start.y + rng.uniform(-0.02, 0.02),
                           start.theta + rng.uniform(-0.002, 0.002))
        box = gp.PoseBox(observed, 0.03, 0.03, 0.003)
        goal = client.describe(b).pose
        near = gp.Pose(goal.base_face, goal.x + 0.1, goal.y - 0.1, goal.theta + 0.01)
        region = gp.PoseBox(goal, 0.5, 0.5, 0.05)
        questions = [
            (box, b, ["--from-pose", pose_arg(observed), "--uncertainty", "0.03,0.03,0.003",
                      "--to", str(b)]),
            (a, near, ["--from", str(a), "--goal-pose", pose_arg(near)]),
            (a, region, ["--from", str(a), "--goal-pose", pose_arg(goal),
                         "--goal-tolerance", "0.5,0.5,0.05"]),
            (observed, region, ["--from-pose", pose_arg(observed), "--goal-pose",
                                pose_arg(goal), "--goal-tolerance", "0.5,0.5,0.05",
                                "--robust"]),
        ]
        for start_q, goal_q, args in questions:
            robust = "--robust" in args
            status, doc = cli_plan(default_graph, *args)
            kind = (type(start_q).__name__, type(goal_q).__name__, robust)
            if status == 0:
                compared[kind] = compared.get(kind, 0) + 1
                plan = client.plan(start_q, goal_q, robust=robust)
                assert_same_plan(plan, doc)
                if isinstance(start_q, (gp.Pose, gp.PoseBox)):
                    # The capture's margin leads: it is positive (the box is captured).
                    assert plan.margins[0] > 0 and plan.configurations[0].margin > 0
            else:
                with pytest.raises(gp.PlanError) as err:
                    client.plan(start_q, goal_q, robust=robust)
                assert err.value.status == doc["status"], args
    # Every kind of question was answered with a plan at least a few times.
    assert len(compared) == 4 and min(compared.values()) >= 3, compared


def test_captures_are_the_clis(client, default_graph, pairs):
    ok, _ = pairs
    seen_some = False
    for a, _ in ok[:10]:
        p = client.describe(a).pose
        for widths in [(0.0, 0.0, 0.0), (0.05, 0.05, 0.005), (2.0, 2.0, 0.5)]:
            _, doc = run_json(binary("planner"), "capture", "--graph", str(default_graph),
                              "--pose", pose_arg(p), "--uncertainty",
                              ",".join(map(repr, widths)), "--json")
            captures = client.capture(p, widths)
            assert [{"id": c.id, "margin": c.margin} for c in captures] == doc["captures"]
            assert all(c.configuration.id == c.id for c in captures)
            margins = [c.margin for c in captures]
            assert margins == sorted(margins, reverse=True)
            seen_some |= bool(captures)
    assert seen_some, "no pose of the sample was captured at all"


def test_describe_and_locate_give_the_clis_configuration(client, default_graph, pairs):
    ok, _ = pairs
    for a, _ in ok[:10]:
        _, doc = cli_plan(default_graph, "--from", str(a), "--to", str(a))
        c = client.describe(a)
        assert c.to_dict() == doc["configurations"][0]
        assert c.margin is None
        assert client.locate(c.pose).to_dict() == c.to_dict()
    n = client.info()["configurations"]
    with pytest.raises(gp.PlanError) as err:
        client.describe(n)
    assert err.value.status == "unknown_config" and err.value.detail == n
    status, doc = cli_plan(default_graph, "--from", str(n), "--to", "0")
    assert doc["status"] == "unknown_config" and status == 2


def test_bad_arguments_are_refused_before_sending(client):
    with pytest.raises(TypeError):
        client.plan("3", 4)
    with pytest.raises(ValueError):
        client.plan(-1, 4)
    with pytest.raises(ValueError):
        client.describe(2**32)
    # A box the server finds invalid comes back as a field error naming the field.
    with pytest.raises(gp.PlanError) as err:
        client.capture(gp.Pose(0, 1.0, 2.0, 0.0), (0.0, 0.0, 4.0))
    assert err.value.status == "bad_field"
    assert "observed_dtheta" in str(err.value)
