"""Fixtures: the project's binaries, graph files built with them, and real servers.

The binaries come from ``$PLANNER_BIN_DIR`` (default: the workspace's ``target/ci``, where
``.ci/run`` builds them, else ``target/release``); the long-plan fixture graph from the
``chain_graph`` example of the ``e2e-tests`` crate in the same directory's ``examples/``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

import gripper_planner as gp

REPO = Path(__file__).resolve().parents[3]


def bin_dir() -> Path:
    env = os.environ.get("PLANNER_BIN_DIR")
    if env:
        return Path(env)
    for profile in ("ci", "release"):
        d = REPO / "target" / profile
        if (d / "planner").exists():
            return d
    pytest.exit("no planner binary: build it (cargo build --profile ci --workspace --bins)", 2)


def binary(name: str) -> str:
    path = bin_dir() / name
    if not path.exists():
        pytest.exit(f"{path} is missing: build it first", 2)
    return str(path)


def run_json(*args: str, check_exit: int | None = 0) -> tuple:
    """Runs a project binary; (exit status, its JSON document on stdout)."""
    done = subprocess.run(list(args), capture_output=True, text=True, timeout=120)
    if check_exit is not None:
        assert done.returncode == check_exit, (args, done.returncode, done.stderr)
    return done.returncode, json.loads(done.stdout)


class Server:
    """A ``planner serve`` process on a service of its own."""

    def __init__(self, graph: Path, service: str, log: Path):
        self.service = service
        self.log = log
        self.proc = subprocess.Popen(
            [binary("planner"), "serve", "--graph", str(graph), "--service", service],
            stdout=subprocess.DEVNULL,
            stderr=open(log, "w"),
        )
        # Up once a client can connect.
        try:
            gp.PlannerClient(service, timeout=30.0).close()
        except gp.PlannerError:
            self.stop()
            raise

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        # A server stopped while clients of its service remain keeps its doorbell for the
        # next server (planner-server's doorbell module); a test's service has no next
        # one, so the file would stay in /dev/shm after every run.
        try:
            os.remove(doorbell_path(self.service))
        except FileNotFoundError:
            pass


def doorbell_path(service: str) -> str:
    """The file of ``service``'s doorbell: FNV-1a (64 bits) of its name, as the server
    names it."""
    h = 0xCBF29CE484222325
    for b in service.encode():
        h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return f"/dev/shm/planner-doorbell-{h:016x}"


def unique(tag: str) -> str:
    return f"pytest-{os.getpid()}-{time.monotonic_ns()}/{tag}"


@pytest.fixture(scope="session")
def workdir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("planner")


@pytest.fixture(scope="session")
def default_graph(workdir) -> Path:
    """The default graph (bundled tetrahedron, 5x5 gripper) without distance labels: the
    same configurations and edges, built in about a second (plans are searched)."""
    path = workdir / "default.graph"
    subprocess.run(
        [binary("planner"), "build", "--no-labels", "--out", str(path)],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return path


@pytest.fixture(scope="session")
def chain_graph(workdir) -> Path:
    """One chain 0 → 1 → … → 999: the plan 0 → k has k steps (long answers in parts)."""
    path = workdir / "chain.graph"
    subprocess.run(
        [str(bin_dir() / "examples" / "chain_graph"), str(path), "1000"],
        check=True,
        timeout=60,
    )
    return path


@pytest.fixture(scope="session")
def server(default_graph, workdir):
    s = Server(default_graph, unique("plan"), workdir / "serve.log")
    yield s
    s.stop()


@pytest.fixture(scope="session")
def chain_server(chain_graph, workdir):
    s = Server(chain_graph, unique("chain"), workdir / "chain-serve.log")
    yield s
    s.stop()


@pytest.fixture()
def client(server):
    with gp.PlannerClient(server.service, timeout=5.0) as c:
        yield c
