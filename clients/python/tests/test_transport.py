"""Reaching the server: no server, a stuck one, one that stops; how the client waits."""

from __future__ import annotations

import os
import signal
import statistics
import time

import pytest

import gripper_planner as gp
from conftest import Server, unique


def test_no_server_raises_server_not_found_within_the_timeout():
    start = time.monotonic()
    with pytest.raises(gp.ServerNotFound) as err:
        gp.PlannerClient(unique("nobody"), timeout=0.3)
    waited = time.monotonic() - start
    assert 0.3 <= waited < 2.0
    assert "planner serve" in str(err.value)


def test_a_stuck_server_times_out_without_spinning_and_recovers(default_graph, workdir):
    server = Server(default_graph, unique("stuck"), workdir / "stuck.log")
    try:
        client = gp.PlannerClient(server.service, timeout=1.0)
        assert client.plan(5, 5).path == [5]
        os.kill(server.proc.pid, signal.SIGSTOP)
        try:
            wall, cpu = time.monotonic(), time.process_time()
            with pytest.raises(gp.PlannerTimeout):
                client.plan(5, 5)
            wall, cpu = time.monotonic() - wall, time.process_time() - cpu
        finally:
            os.kill(server.proc.pid, signal.SIGCONT)
        assert 1.0 <= wall < 3.0
        # Blocked on the listener, not polling: a spinning wait would burn ~1 s of CPU.
        assert cpu < 0.1 * wall, (cpu, wall)
        # The server resumes; the late reply to the abandoned request is not taken for
        # the next one's (request ids are checked).
        assert client.plan(5, 5).path == [5]
    finally:
        server.stop()


def test_a_stopped_server_is_reported_not_waited_for(default_graph, workdir):
    server = Server(default_graph, unique("stopped"), workdir / "stopped.log")
    client = gp.PlannerClient(server.service, timeout=2.0)
    assert client.describe(5).id == 5
    server.stop()
    start = time.monotonic()
    with pytest.raises((gp.ServerNotFound, gp.ConnectionLost)):
        client.describe(5)
    assert time.monotonic() - start < 2.0


def test_an_idle_server_is_woken_by_the_request(client):
    # Idle past its polling window (1 ms) the server blocks on its listener; unless the
    # client notifies, a request waits for the end of that block (up to 100 ms, ~50 ms
    # on average). Woken, it answers in well under a millisecond of server time.
    latencies = []
    for _ in range(9):
        time.sleep(0.05)
        start = time.monotonic()
        client.describe(5)
        latencies.append(time.monotonic() - start)
    assert statistics.median(latencies) < 0.02, latencies


def _allowed_cpus(pid: int) -> set:
    """The processors the main thread of process ``pid`` may run on."""
    with open(f"/proc/{pid}/task/{pid}/status") as f:
        line = next(l for l in f if l.startswith("Cpus_allowed_list:"))
    cpus = set()
    for part in line.split(":", 1)[1].strip().split(","):
        a, _, b = part.partition("-")
        cpus.update(range(int(a), int(b or a) + 1))
    return cpus


def test_a_sleeping_server_waits_on_the_processor_of_its_python_client(default_graph, workdir):
    server = Server(default_graph, unique("follow"), workdir / "follow.log")
    mine = os.sched_getaffinity(0)
    try:
        own = _allowed_cpus(server.proc.pid)
        shared = sorted(mine & own)
        client = gp.PlannerClient(server.service, timeout=5.0)
        for cpu in reversed(shared):
            os.sched_setaffinity(0, {cpu})
            client.describe(5)
            # Asleep a millisecond after the answer; on this processor by then, unless
            # the server may use only one.
            want = {cpu} if len(shared) >= 2 else own
            deadline = time.monotonic() + 5.0
            while _allowed_cpus(server.proc.pid) != want and time.monotonic() < deadline:
                time.sleep(0.01)
            assert _allowed_cpus(server.proc.pid) == want, cpu
        client.close()
    finally:
        os.sched_setaffinity(0, mine)
        server.stop()


def test_an_invalid_service_name_is_a_planner_error():
    with pytest.raises(gp.PlannerError) as err:
        gp.PlannerClient("", timeout=0.1)
    assert not isinstance(err.value, gp.PlanError)
    assert "invalid service name" in str(err.value)


def test_reload_answers_with_the_graph_served_or_the_reason_it_failed(chain_graph, workdir):
    import shutil

    path = workdir / "reloaded.graph"
    shutil.copyfile(chain_graph, path)
    server = Server(path, unique("reload"), workdir / "reload.log")
    try:
        client = gp.PlannerClient(server.service, timeout=10.0)
        before = client.info()
        assert client.reload() == before
        # A file that is no graph: refused with the reason, the old graph still served.
        tmp = workdir / "garbage.tmp"
        tmp.write_bytes(b"not a graph file" * 100)
        tmp.replace(path)
        with pytest.raises(gp.PlanError) as err:
            client.reload()
        assert err.value.status == "reload_failed"
        assert err.value.text and err.value.text in str(err.value)
        assert client.info() == before
        assert client.plan(0, 300).steps == 300
    finally:
        server.stop()
