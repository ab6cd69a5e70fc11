#!/usr/bin/env python3
"""Round trips of the Python client against a running server: back to back, and after
the server has gone idle (it then blocks on its listener and is woken by the request).

    python latency.py --service planner/plan [--queries 2000] [--idle 20]

Prints one JSON line: percentiles in microseconds, and the CPU time this process used per
query (a busy-waiting client would use about its whole wall time).
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import time

from gripper_planner import PlanError, PlannerClient


def percentiles(xs: list) -> dict:
    xs = sorted(xs)
    pick = lambda q: xs[min(len(xs) - 1, int(q * len(xs)))]  # noqa: E731
    return {"p50": pick(0.5), "p90": pick(0.9), "p99": pick(0.99), "max": xs[-1]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--service", default="planner/plan")
    parser.add_argument("--queries", type=int, default=2000, help="back-to-back plans")
    parser.add_argument("--idle", type=int, default=20, help="requests after 50 ms idle")
    args = parser.parse_args()
    client = PlannerClient(args.service, timeout=5.0)
    n = client.info()["configurations"]
    rng = random.Random(1)
    pairs = [(rng.randrange(n), rng.randrange(n)) for _ in range(args.queries)]
    times, answered = [], 0
    cpu = time.process_time()
    for a, b in pairs:
        t = time.perf_counter()
        try:
            client.plan(a, b)
            answered += 1
        except PlanError:
            pass  # a refusal is an answer too: it took a round trip
        times.append((time.perf_counter() - t) * 1e6)
    cpu_per_query = (time.process_time() - cpu) / len(pairs) * 1e6
    idle = []
    for _ in range(args.idle):
        time.sleep(0.05)
        t = time.perf_counter()
        client.describe(0)
        idle.append((time.perf_counter() - t) * 1e6)
    print(json.dumps({
        "queries": len(pairs),
        "plans": answered,
        "back_to_back_us": {k: round(v, 1) for k, v in percentiles(times).items()},
        "cpu_us_per_query": round(cpu_per_query, 1),
        "after_idle_us": {k: round(v, 1) for k, v in percentiles(idle).items()},
        "after_idle_mean_us": round(statistics.mean(idle), 1),
    }))


if __name__ == "__main__":
    main()
