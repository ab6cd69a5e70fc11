"""ExecutorClient against real processes: ``planner serve``, ``gripper-bridge sim`` and
``gripper-bridge executor``, compared with the command-line clients ``gripper-bridge
status --json`` and ``watch --json`` on the same executor."""

from __future__ import annotations

import ctypes
import json
import random
import subprocess
import time

import pytest

import gripper_planner as gp
from conftest import binary, unique


class Cell:
    """A simulated controller and an executor over the session's planner server."""

    def __init__(self, server, workdir, time_scale: float, tag: str, faults=(), sim_args=()):
        self.controller = unique(f"{tag}-sim")
        self.name = unique(f"{tag}-exec")
        self.procs = []
        self.sim = self._spawn(
            ["sim", "--controller", self.controller, "--time-scale", str(time_scale),
             *[a for f in faults for a in ("--fault", f)], *sim_args],
            workdir / f"{tag}-sim.log",
        )
        self.executor = self._spawn(
            ["executor", "--service", server.service, "--controller", self.controller,
             "--name", self.name],
            workdir / f"{tag}-exec.log",
        )

    def _spawn(self, args, log):
        p = subprocess.Popen([binary("gripper-bridge"), *args], stdout=subprocess.DEVNULL,
                             stderr=open(log, "w"))
        self.procs.append(p)
        deadline = time.monotonic() + 20
        while "ready" not in log.read_text():
            assert p.poll() is None, f"{args[0]} exited early: {log.read_text()}"
            assert time.monotonic() < deadline, f"{args[0]} did not come up"
            time.sleep(0.01)
        return p

    def cli(self, *args: str) -> tuple:
        """``gripper-bridge ARGS --executor NAME --json``: (exit status, JSON lines)."""
        done = subprocess.run([binary("gripper-bridge"), *args, "--executor", self.name, "--json"],
                              capture_output=True, text=True, timeout=60)
        return done.returncode, [json.loads(line) for line in done.stdout.splitlines()]

    def cli_status(self) -> dict:
        code, lines = self.cli("status")
        assert code == 0 and len(lines) == 1
        d = lines[0]
        assert d.pop("schema_version") >= 1
        return d

    def watcher(self, log):
        """``gripper-bridge watch --json --until-finished``, subscribed once it says so."""
        p = subprocess.Popen(
            [binary("gripper-bridge"), "watch", "--executor", self.name, "--json",
             "--until-finished"],
            stdout=subprocess.PIPE, stderr=open(log, "w"), text=True)
        deadline = time.monotonic() + 10
        while "watching" not in log.read_text():
            assert p.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.01)
        return p

    def stop(self):
        for p in reversed(self.procs):
            p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def a_pair(client, min_steps: int, seed: int) -> tuple:
    """A start and a goal at least ``min_steps`` apart, and the server's plan."""
    rng = random.Random(seed)
    n = client.info()["configurations"]
    for _ in range(20000):
        a, b = rng.randrange(n), rng.randrange(n)
        try:
            plan = client.plan(a, b)
        except gp.PlanError:
            continue
        if min_steps <= plan.steps <= min_steps + 2:
            return a, b, plan
    pytest.fail(f"no pair {min_steps} steps apart")


@pytest.fixture()
def fast_cell(server, workdir):
    c = Cell(server, workdir, 0.0, "fast")
    yield c
    c.stop()


def without_latency(d: dict) -> dict:
    # Each side measures its own receipt; everything else is the executor's.
    d = dict(d)
    d.pop("latency_us")
    d.pop("schema_version", None)
    return d


def assert_status_matches_cli(status: dict, cell: Cell):
    cli = cell.cli_status()
    # The controller reports its pose at its own rate: compare it apart, to within 1e-9.
    mine_pose, cli_pose = status.pop("controller_pose"), cli.pop("controller_pose")
    assert (mine_pose is None) == (cli_pose is None)
    if mine_pose:
        assert mine_pose["base_face"] == cli_pose["base_face"]
        for k in ("x", "y", "theta"):
            assert abs(mine_pose[k] - cli_pose[k]) < 1e-9
    assert abs((status.pop("controller_jaw") or 0) - (cli.pop("controller_jaw") or 0)) < 1e-9
    assert status == cli


def test_a_whole_plan_with_its_progress_counted(fast_cell, client, workdir):
    a, b, plan = a_pair(client, 3, seed=11)
    watch = fast_cell.watcher(workdir / "watch-whole.log")
    with gp.ExecutorClient(fast_cell.name, timeout=5.0) as ex:
        assert ex.status()["state"] == "idle"
        result = ex.submit(b, start=a, wait=True)
        assert result.succeeded and result.reason is None
        assert result.configuration == b
        kinds = [p.kind for p in result.progress]
        n = plan.steps
        # accepted, planned, placed, then per step: started, 5 sent, 5 done, done; finished.
        assert kinds[:3] == ["accepted", "planned", "placed"]
        assert kinds[-1] == "finished"
        assert kinds.count("step_started") == kinds.count("step_done") == n
        assert kinds.count("command_sent") == kinds.count("command_done") == 5 * n
        assert len(kinds) == 4 + 12 * n
        # Numbered without gaps, every message of this goal.
        seqs = [p.msg_seq for p in result.progress]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        assert {p.goal_id for p in result.progress} == {result.progress[0].goal_id}
        # The steps are the server's plan.
        started = [p for p in result.progress if p.kind == "step_started"]
        assert [p.from_config for p in started] + [started[-1].to_config] == plan.path
        planned = result.progress[1]
        assert (planned.steps, planned.from_config, planned.to_config) == (n, a, b)
        assert [p.phase for p in result.progress if p.kind == "command_sent"] == [1, 2, 3, 4, 4] * n
        # The object ends at the goal's pose, as the controller reports it.
        last_done = [p for p in result.progress if p.kind == "step_done"][-1]
        want = client.describe(b)
        assert last_done.pose.base_face == want.base_face
        assert abs(last_done.pose.x - want.x) < 0.01 and abs(last_done.pose.y - want.y) < 0.01

        out, _ = watch.communicate(timeout=30)
        assert watch.returncode == 0
        lines = [json.loads(line) for line in out.splitlines()]
        assert [without_latency(line) for line in lines] == [
            without_latency(p.to_dict()) for p in result.progress]

        status = ex.status()
        assert (status["state"], status["outcome"], status["configuration"]) == ("idle", "succeeded", b)
        assert (status["completed_steps"], status["steps"], status["resumable"]) == (n, n, False)
        assert_status_matches_cli(status, fast_cell)

        # From where the object is now (no start), to a pose: the configuration nearest it.
        rng = random.Random(12)
        n_configs = client.info()["configurations"]
        while True:
            c = rng.randrange(n_configs)
            try:
                onward = client.plan(b, c)
            except gp.PlanError:
                continue
            if onward.steps >= 1 and client.locate(client.describe(c).pose).id == c:
                break
        second = ex.submit(client.describe(c).pose, wait=True)
        assert second.succeeded and second.configuration == c
        assert second.progress[1].from_config == b
        assert second.progress[1].steps == onward.steps


def test_refusals_and_a_missing_executor(fast_cell, client):
    with gp.ExecutorClient(fast_cell.name, timeout=5.0) as ex:
        with pytest.raises(gp.ExecutorError) as e:
            ex.cancel()
        assert e.value.status == "not_running"
        assert e.value.reply["state"] == "idle"
        # A fresh executor does not know where the object is.
        with pytest.raises(gp.ExecutorError) as e:
            ex.submit(5)
        assert e.value.status == "start_unknown"
        with pytest.raises(gp.ExecutorError) as e:
            ex.resume()
        assert e.value.status == "nothing_to_resume"
        # The CLI answers the same refusal with its documented exit status.
        code, _ = fast_cell.cli("cancel")
        assert code == 1
        with pytest.raises(ValueError):
            ex.submit(gp.Pose(0, float("nan"), 0.0, 0.0), start=1)
    t0 = time.monotonic()
    with pytest.raises(gp.ServerNotFound):
        gp.ExecutorClient(unique("nobody"), timeout=0.3)
    assert time.monotonic() - t0 < 3


def nominal_seconds(default_graph, a: int, b: int) -> float:
    done = subprocess.run(
        [binary("gripper-bridge"), "schedule", "--graph", str(default_graph), "--from", str(a),
         "--to", str(b)], capture_output=True, text=True, timeout=60, check=True)
    return sum(c["duration"] for c in json.loads(done.stdout)["commands"])


def test_cancel_then_resume_to_success(server, client, workdir, default_graph):
    a, b, plan = a_pair(client, 3, seed=21)
    # About 1.5 s of motion for the whole plan: a cancel lands in step 2 well before the end.
    scale = 1.5 / nominal_seconds(default_graph, a, b)
    cell = Cell(server, workdir, scale, "cancel")
    try:
        with gp.ExecutorClient(cell.name, timeout=5.0) as ex:
            goal = ex.submit(b, start=a)
            # Blocks on progress until step 2 starts.
            seen = []
            for p in ex.watch(goal_id=goal, timeout=10):
                seen.append(p)
                if p.kind == "step_started" and p.step == 2:
                    break
            assert seen and seen[-1].kind == "step_started"
            with pytest.raises(gp.ExecutorError) as e:
                ex.submit(b, start=a)
            assert e.value.status == "busy" and e.value.reply["goal_id"] == goal
            stopped = ex.cancel()
            assert (stopped["outcome"], stopped["reason"]) == ("cancelled", None)
            assert stopped["goal_id"] == goal and stopped["state"] == "idle"
            assert stopped["resumable"] is True
            assert stopped["completed_steps"] >= 1
            assert stopped["completed_steps"] < plan.steps
            # Where the object is: the last configuration completed.
            assert stopped["configuration"] == plan.path[stopped["completed_steps"]]
            assert_status_matches_cli(dict(stopped), cell)

            result = ex.resume(wait=True)
            assert result.goal_id != goal
            assert result.succeeded and result.configuration == b
            planned = [p for p in result.progress if p.kind == "planned"][0]
            assert planned.completed_steps == stopped["completed_steps"]
            left = plan.steps - stopped["completed_steps"]
            kinds = [p.kind for p in result.progress]
            assert kinds.count("step_done") == left

            after = ex.status()
            assert (after["outcome"], after["configuration"], after["resumable"]) == (
                "succeeded", b, False)
            assert_status_matches_cli(after, cell)
    finally:
        cell.stop()


def test_an_observed_start_and_a_goal_region(server, client, workdir):
    a, b, _ = a_pair(client, 2, seed=31)
    start_pose, goal_pose = client.describe(a).pose, client.describe(b).pose
    observed = gp.PoseBox(start_pose, 0.05, 0.05, 0.005)
    region = gp.PoseBox(goal_pose, 0.5, 0.5, 0.05)
    # The plan the executor runs is the one the planner gives for the same question.
    plan = client.plan(observed, region, robust=True)
    # A plan from an observed box begins with the capture: the object lies on the plate
    # (inside the box), no pin set.
    pose_arg = f"{start_pose.base_face},{start_pose.x},{start_pose.y},{start_pose.theta}"
    cell = Cell(server, workdir, 0.0, "observed", sim_args=("--object-pose", pose_arg))
    try:
        with gp.ExecutorClient(cell.name, timeout=5.0) as ex:
            result = ex.submit(region, start=observed, robust=True, wait=True)
    finally:
        cell.stop()
    assert result.succeeded, result
    kinds = [p.kind for p in result.progress]
    assert kinds.index("capture_started") < kinds.index("captured") < kinds.index("step_started")
    captured = [p for p in result.progress if p.kind == "captured"][0]
    assert captured.to_config == plan.path[0]
    started = [p for p in result.progress if p.kind == "step_started"]
    assert [p.from_config for p in started] + [started[-1].to_config] == plan.path
    assert result.configuration == plan.path[-1]
    end = client.describe(result.configuration)
    assert end.base_face == goal_pose.base_face
    assert abs(end.x - goal_pose.x) <= 0.5 and abs(end.y - goal_pose.y) <= 0.5


def test_a_rejected_command_fails_with_its_reason(server, client, workdir):
    a, b, _ = a_pair(client, 2, seed=41)
    cell = Cell(server, workdir, 0.0, "reject", faults=["reject@3"])
    try:
        with gp.ExecutorClient(cell.name, timeout=5.0) as ex:
            result = ex.submit(b, start=a, wait=True)
            assert (result.outcome, result.reason) == ("failed", "rejected_command")
            assert not result.succeeded and result.text
            end = result.progress[-1]
            assert end.finished and end.fault == result.text
            status = ex.status()
            assert (status["outcome"], status["reason"]) == ("failed", "rejected_command")
            assert status["configuration"] == result.configuration
            assert_status_matches_cli(status, cell)
    finally:
        cell.stop()


def test_watch_blocks_without_spinning(fast_cell):
    with gp.ExecutorClient(fast_cell.name, timeout=5.0) as ex:
        cpu, wall = time.process_time(), time.monotonic()
        assert list(ex.watch(timeout=0.5)) == []
        wall = time.monotonic() - wall
        cpu = time.process_time() - cpu
    # Half a second with no message: it waited the whole time, on a few wake-ups.
    assert 0.5 <= wall < 1.5
    assert cpu < 0.05, f"{cpu:.3f} s of CPU in a {wall:.3f} s idle watch"


class _ReplyAfterLookingPending:
    """A request whose reply lands, and whose executor lets go of it, just after a
    receive that found nothing: an order a live executor produces when it answers and
    drops the request at once (seen once in CI as a "closed without a reply")."""

    number_of_server_connections = 1

    def __init__(self, reply):
        self._reply, self.receives = reply, 0

    @property
    def is_connected(self) -> bool:
        return self.receives == 0

    def receive(self):
        self.receives += 1
        if self.receives == 1 or self._reply is None:
            return None
        reply, self._reply = self._reply, None
        return _Response(reply)

    def delete(self):
        pass


class _Response:
    def __init__(self, reply):
        self._reply = reply  # holds the buffer that payload_ptr points into
        self.payload_ptr = ctypes.addressof(reply)

    def delete(self):
        pass


class _Port:
    def __init__(self, pending):
        self._pending = pending

    def loan_uninit(self):
        return self

    def write_payload(self, wire):
        self._pending.wire = wire
        return self

    def send(self):
        return self._pending


class _Wake:
    def notify(self):
        pass


def test_a_reply_that_lands_as_the_executor_lets_go_is_taken():
    from gripper_planner import _exec_wire as x

    reply = x.ExecReply(version=x.EXECUTOR_PROTOCOL_VERSION, status=x.ReplyStatus.OK,
                        state=x.ExecState.IDLE, goal_id=7)
    pending = _ReplyAfterLookingPending(reply)
    ex = object.__new__(gp.ExecutorClient)
    ex.name, ex.timeout, ex._next_id = "fake", 1.0, 41
    ex._port, ex._wake = _Port(pending), _Wake()
    reply.request_id = 42  # the id the client gives its next request
    got = ex._request(x.ExecRequest())
    assert (got.request_id, got.goal_id) == (42, 7)
    assert pending.receives == 2
