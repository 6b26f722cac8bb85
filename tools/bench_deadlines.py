"""``corridor bench deadlines``: how late ``timeout`` replies come under load.

Starts ``corridor serve`` in its own process and runs N concurrent clients (threads spread over
a few Zenoh sessions, one query in flight each) sending slow uncached requests with mixed short
and long timeouts, some with a new obstacle set. For every ``timeout`` reply it records the
lateness: reply time minus the request's timeout. Prints p50 / p99 / max lateness, the replies by
status, and queries without a reply, per client count.
"""

from __future__ import annotations

import argparse
import random
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import msgspec

from corridor.schemas.keys import plant_key
from corridor.schemas.wire import PlanReply

from .bench_service import _percentile, _start_service, client_session
from .benchmark_report import progress_of
from .processes import free_port, stop_process

TIMEOUTS = (0.05, 0.1, 0.2, 0.5, 2.0)
STATIONS = tuple(range(11, 25))


@dataclass
class LoadResult:
    """What one client count produced."""

    clients: int
    lateness_ms: list[float] = field(default_factory=list)
    server_lateness_ms: list[float] = field(default_factory=list)
    codes: dict[str, int] = field(default_factory=dict)
    no_reply: int = 0

    def line(self) -> str:
        codes = ", ".join(f"{k} {v}" for k, v in sorted(self.codes.items()))
        return (
            f"{self.clients:4d} clients, {len(self.lateness_ms)} timeouts: lateness seen by the client "
            f"{_spread(self.lateness_ms)}; by the service {_spread(self.server_lateness_ms)}; "
            f"{codes}; no reply {self.no_reply}"
        )


def _spread(values: list[float]) -> str:
    values = values or [0.0]
    return f"p50 {_percentile(values, 0.5):.1f} / p99 {_percentile(values, 0.99):.1f} / max {max(values):.1f} ms"


def _request(rng: random.Random, client: int, n: int) -> tuple[bytes, float]:
    start, goal = rng.sample(STATIONS, 2)
    timeout = rng.choice(TIMEOUTS)
    body: dict[str, Any] = {
        "start": start,
        "goal": goal,
        "algorithm": rng.choice(("hybrid_astar", "roadmap")),
        "use_cache": False,
        "timeout": timeout,
        "request_id": f"bench{client}:{n}",
    }
    if rng.random() < 0.2:  # a new obstacle set (built before planning)
        body["obstacles"] = [{"type": "circle", "x": rng.uniform(5, 75), "y": rng.uniform(5, 45), "radius": 0.4}]
    return msgspec.json.encode(body), timeout


def run_load(endpoint: str, clients: int, seconds: float, seed: int = 1) -> LoadResult:
    """``clients`` concurrent clients for ``seconds`` against the service at ``endpoint``."""
    sessions = [client_session(endpoint) for _ in range(min(clients, 8))]
    key = plant_key("default", "plan")
    result = LoadResult(clients)
    lock = threading.Lock()
    end = time.perf_counter() + seconds

    def client(index: int) -> None:
        rng = random.Random(seed * 1000 + index)
        session = sessions[index % len(sessions)]
        n = 0
        while time.perf_counter() < end:
            payload, timeout = _request(rng, index, n)
            n += 1
            t0 = time.perf_counter()
            replies = list(session.get(key, payload=payload, timeout=timeout + 10.0))
            elapsed = time.perf_counter() - t0
            with lock:
                if not replies or replies[0].ok is None:
                    result.no_reply += 1
                    continue
                reply = msgspec.json.decode(replies[0].ok.payload.to_bytes(), type=PlanReply)
                code = reply.error.code if reply.error else "ok"
                result.codes[code] = result.codes.get(code, 0) + 1
                if code == "timeout":
                    result.lateness_ms.append((elapsed - timeout) * 1000.0)
                    result.server_lateness_ms.append(reply.timing.total_ms - timeout * 1000.0)

    threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for session in sessions:
        session.close()
    return result


def run_deadline_bench(args: argparse.Namespace) -> int:
    """Run the load at each client count and print one line per count."""
    counts = [int(c) for c in str(getattr(args, "clients", "1,8,32,128")).split(",")]
    seconds = float(getattr(args, "seconds", 20.0))
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc, _startup, _ready = _start_service(endpoint, "before_ready")
    try:
        for count in progress_of(args)(counts, desc="deadlines", unit="run"):
            print(run_load(endpoint, count, seconds).line(), flush=True)
    finally:
        stop_process(proc)
    return 0


def _main() -> int:  # pragma: no cover - ``python -m corridor.tools.bench_deadlines``
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--clients", default="1,8,32,128")
    parser.add_argument("--seconds", type=float, default=20.0)
    return run_deadline_bench(parser.parse_args())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main())
