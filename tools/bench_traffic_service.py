"""``corridor bench traffic --service`` (issue 25): reserved-plan latency through a real service.

A real ``corridor serve`` (subprocess, Zenoh TCP on loopback, multicast scouting off, embedded
reservation store) and ``--vehicles`` simulated vehicles at the sites of ``corridor bench traffic``
(the plant's stations, plus parking poses when there are more vehicles than stations); each first
holds where it stands (a reserved plan from its site to itself, not measured). Simulated
time runs faster than real time: whenever a vehicle's mission ends (the earliest first) it asks
for a reserved plan to a random free site, ``depart_at`` = the simulated clock mapped onto the
epoch, and drives it until the reply's ``arrive_at``; a ``blocked`` vehicle tries another site
10 simulated seconds later. Each mission's request is also sent unreserved (same start and goal,
no ``vehicle`` id), alternately before and after the reserved one, so both see the same mix of
plan-cache hits and misses. Latency is measured client side (query sent to reply decoded), one
request at a time. ``CORRIDOR_BENCH_SERVE_PYTHON`` (another checkout's venv python) serves with
that checkout's code instead, for a before/after in one session.
"""

from __future__ import annotations

import argparse
import heapq
import json
import os
import random
import socket
import sys
import tempfile
import time
from dataclasses import dataclass, field
from typing import Any

import msgspec

from .bench_service import client_session
from .bench_traffic import percentile, plant_file
from .processes import drain_output, stop_process
from .traffic_routes import Site, sites_for

#: Simulated seconds a blocked vehicle waits before it asks again (another goal).
RETRY_S = 10.0
#: Simulated seconds a vehicle stands at a reached goal before its next mission.
DWELL_S = 1.0
#: The simulated clock's zero, this far (s) after the bench starts (every depart_at in the future).
EPOCH_LEAD_S = 60.0


@dataclass
class Latencies:
    """Client-side latencies (ms) of one kind of request, and their replies' outcomes."""

    ms: list[float] = field(default_factory=list)
    hit_ms: list[float] = field(default_factory=list)
    ok_ms: list[float] = field(default_factory=list)
    codes: dict[str, int] = field(default_factory=dict)
    phases: dict[str, list[float]] = field(default_factory=dict)
    #: per reply: (latency ms, reply code, its ``timing`` total_ms, queue_ms and phases, ms), for the slowest 1 %
    each: list[tuple[float, str, dict[str, float]]] = field(default_factory=list)

    def add(self, ms: float, reply: dict[str, Any]) -> None:
        self.ms.append(ms)
        timing = reply.get("timing") or {}
        own = {k: float(timing[k]) for k in ("total_ms", "queue_ms") if isinstance(timing.get(k), (int, float))}
        for name, value in (timing.get("phases") or {}).items():
            own[name] = float(value)
            if name.startswith("traffic_") or name in ("total", "queue_ms"):
                self.phases.setdefault(name, []).append(float(value))
        if reply.get("cache_hit"):
            self.hit_ms.append(ms)
        code = reply["error"]["code"] if reply.get("status") != "ok" else "ok"
        if code == "ok":
            self.ok_ms.append(ms)
        if code != "ok" and os.environ.get("CORRIDOR_BENCH_VERBOSE"):
            print(reply["error"], file=sys.stderr)
        self.codes[code] = self.codes.get(code, 0) + 1
        self.each.append((ms, code, own))

    def slowest(self, share: float = 0.01) -> list[dict[str, Any]]:
        """The slowest ``share`` of the replies (at least one): latency, code, phases (ms)."""
        n = max(1, round(len(self.each) * share))
        return [{"ms": ms, "code": code, "phases": own} for ms, code, own in sorted(self.each, key=lambda e: -e[0])[:n]]

    def row(self, name: str) -> dict[str, Any]:
        return {"requests": name, "count": len(self.ms), "p50_ms": percentile(self.ms, 0.5),
                "p99_ms": percentile(self.ms, 0.99), "path_cached": len(self.hit_ms),
                "cached_p99_ms": percentile(self.hit_ms, 0.99), "ok_p50_ms": percentile(self.ok_ms, 0.5),
                "ok_p99_ms": percentile(self.ok_ms, 0.99), "codes": dict(sorted(self.codes.items())),
                "phases_p50_ms": {k: percentile(v, 0.5) for k, v in sorted(self.phases.items())},
                "phases_p99_ms": {k: percentile(v, 0.99) for k, v in sorted(self.phases.items())},
                "slowest_1pct": self.slowest()}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start_serve(plant: str, endpoint: str, state_dir: str, workers: int | None) -> Any:
    """``corridor serve`` on ``endpoint`` (loopback, scouting off, embedded store under
    ``state_dir``), returned once it logged ``ready``."""
    import subprocess

    python = os.environ.get("CORRIDOR_BENCH_SERVE_PYTHON") or sys.executable  # A/B: another checkout's venv
    command = [python, "-m", "corridor.service.cli", "serve", "--plant", plant, "--listen", endpoint,
               "--no-multicast-scouting", "--state-dir", state_dir, "--instance-id", "bench-traffic",
               "--no-progress"]
    if workers is not None:
        command += ["--workers", str(workers)]
    env = dict(os.environ, CORRIDOR_PREPARE="before_ready")
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None
    lines = []
    for line in proc.stdout:
        lines.append(line)
        if " ready in " in line:
            drain_output(proc)
            return proc
    raise RuntimeError(f"corridor serve exited with {proc.wait()} before 'ready':\n{''.join(lines[-20:])}")



def ask(session: Any, key: str, request: dict[str, Any]) -> tuple[float, dict[str, Any]]:
    """One plan query: client-side latency (ms) and the decoded reply."""
    payload = msgspec.json.encode(request)
    t0 = time.perf_counter()
    replies = [r for r in session.get(key, payload=payload, timeout=30.0)]
    ms = (time.perf_counter() - t0) * 1000.0
    if len(replies) != 1 or replies[0].ok is None:
        raise RuntimeError(f"{key}: expected one ok reply, got {len(replies)}")
    return ms, msgspec.json.decode(replies[0].ok.payload.to_bytes())


def target(site: Site) -> Any:
    return site.target if isinstance(site.target, str) else [float(v) for v in site.target]


#: Mission policies: ``random`` (a blocked vehicle tries another random free site later) and
#: ``dispatch`` (fleet-manager-like: the vehicle a blocked request names, when it stands with no
#: plan, is sent on first, on its own next mission at once; the blocked one asks for the same goal
#: again later, another if that was taken meanwhile).
POLICIES = ("random", "dispatch")


def blocker_of(reply: dict[str, Any]) -> str | None:
    """The vehicle a ``blocked`` reply names (None for any other reply)."""
    error = reply.get("error") or {}
    if error.get("code") != "blocked":
        return None
    _, found, rest = str(error.get("message", "")).partition("blocked by vehicle '")
    return rest.partition("'")[0] if found else None


def run_fleet(session: Any, key: str, sites: list[Site], vehicles: int, missions: int, seed: int,
              policy: str = "random") -> tuple[Latencies, Latencies, int, int]:
    """The simulated fleet: ``missions`` reserved requests (and as many unreserved ones) under the
    mission ``policy``; returns the reserved and unreserved latencies, the number of missions
    driven and of vehicles sent on (``dispatch``)."""
    rng = random.Random(seed)
    epoch = time.time() + EPOCH_LEAD_S
    at = list(range(vehicles))  # the site index each vehicle stands at (or drives to)
    due = [0.01 * v for v in range(vehicles)]  # simulated time each vehicle asks next
    busy_until = [0.0] * vehicles  # simulated time each vehicle's current plan arrives
    wanted: dict[int, int] = {}  # dispatch: the goal a blocked vehicle asks for again
    events = [(due[v], v) for v in range(vehicles)]  # (due time, vehicle); stale when due[v] moved
    heapq.heapify(events)
    reserved, plain = Latencies(), Latencies()
    for v in range(vehicles):  # every vehicle first holds where it stands (a plan from its site to itself)
        here = target(sites[at[v]])
        ask(session, key, {"start": here, "goal": here, "vehicle": f"agv{v}", "reserve": True, "depart_at": epoch,
                           "timeout": 20.0})
    driven = sent_on = 0
    for n in range(missions):
        now, v = heapq.heappop(events)
        while now != due[v]:
            now, v = heapq.heappop(events)
        taken = set(at)
        goal = wanted.pop(v, None)
        if goal is None or goal in taken:
            goal = rng.choice([i for i in range(len(sites)) if i not in taken])
        base = {"start": target(sites[at[v]]), "goal": target(sites[goal]), "timeout": 20.0}
        timed = dict(base, vehicle=f"agv{v}", reserve=True, depart_at=epoch + now)
        order = [(timed, reserved), (base, plain)] if n % 2 == 0 else [(base, plain), (timed, reserved)]
        outcome: dict[str, Any] = {}
        for request, into in order:
            ms, reply = ask(session, key, request)
            into.add(ms, reply)
            if request is timed:
                outcome = reply
        if outcome.get("status") == "ok":
            at[v] = goal
            driven += 1
            busy_until[v] = float(outcome["arrive_at"]) - epoch
            due[v] = busy_until[v] + DWELL_S
        else:
            due[v] = now + RETRY_S
            holder = blocker_of(outcome)
            if policy == "dispatch" and holder is not None:
                wanted[v] = goal
                k = int(holder[3:]) if holder.startswith("agv") and holder[3:].isdigit() else -1
                if 0 <= k < vehicles and k != v and busy_until[k] <= now and due[k] > now:
                    due[k] = now  # it stands with no plan: sent on first
                    heapq.heappush(events, (now, k))
                    sent_on += 1
        heapq.heappush(events, (due[v], v))
    return reserved, plain, driven, sent_on


def run_one(plant_name: str, vehicles: int, missions: int, seed: int, workers: int | None,
            policy: str = "random") -> dict[str, Any]:
    """One serve, one fleet under the mission ``policy``: the two latency rows and their ratio."""
    from corridor.core.plant import load_plant

    path = plant_file(plant_name)
    plant = load_plant(path)
    sites = sites_for(plant, vehicles, seed)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with tempfile.TemporaryDirectory(prefix="corridor-bench-traffic-") as state_dir:
        proc = start_serve(str(path), endpoint, state_dir, workers)
        session = None
        try:
            session = client_session(endpoint)
            key = f"corridor/{plant.name}/plan"
            t0 = time.perf_counter()
            reserved, plain, driven, sent_on = run_fleet(session, key, sites, vehicles, missions, seed, policy)
            wall = time.perf_counter() - t0
        finally:
            if session is not None:
                session.close()
            stop_process(proc)
    r, p = reserved.row("reserved"), plain.row("unreserved")
    return {"plant": plant.name, "policy": policy, "vehicles": vehicles, "sites": len(sites), "missions": driven,
            "sent_on": sent_on, "wall_s": wall,
            "rows": [r, p], "p99_ratio": r["p99_ms"] / p["p99_ms"] if p["p99_ms"] > 0 else float("nan"),
            "load": os.getloadavg()[0]}


def markdown(results: list[dict[str, Any]]) -> str:
    lines = ["| plant | policy | vehicles | requests | count | p50 ms | p99 ms | ok p50/p99 ms | path cached "
             "| p99 of those ms | replies |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        for row in res["rows"]:
            codes = ", ".join(f"{k} {v}" for k, v in row["codes"].items())
            lines.append(f"| {res['plant']} | {res['policy']} | {res['vehicles']} | {row['requests']} | "
                         f"{row['count']} | {row['p50_ms']:.1f} | {row['p99_ms']:.1f} | "
                         f"{row['ok_p50_ms']:.1f}/{row['ok_p99_ms']:.1f} | {row['path_cached']} | "
                         f"{row['cached_p99_ms']:.1f} | {codes} |")
    lines.append("")
    for res in results:
        for row in res["rows"]:
            if row["phases_p50_ms"]:
                lines.append(f"- {res['plant']}, {res['policy']}, {res['vehicles']} vehicles, {row['requests']}: "
                             "phases p50/p99 ms "
                             + ", ".join(f"{k} {row['phases_p50_ms'][k]:.1f}/{row['phases_p99_ms'][k]:.1f}"
                                         for k in row["phases_p50_ms"]))
    for res in results:
        for row in res["rows"]:
            slow = "; ".join(f"{e['ms']:.1f} ms {e['code']} (" + ", ".join(f"{k} {v:.1f}" for k, v in
                                                                     sorted(e["phases"].items())) + ")"
                             for e in row["slowest_1pct"])
            lines.append(f"- {res['plant']}, {res['policy']}, {row['requests']}: slowest 1 %: {slow}")
    for res in results:
        lines.append(f"- {res['plant']}, {res['policy']}, {res['vehicles']} vehicles ({res['sites']} sites): "
                     f"{res['missions']} missions driven, {res['sent_on']} vehicles sent on, reserved p99 / "
                     f"unreserved p99 = {res['p99_ratio']:.2f}, {res['wall_s']:.1f} s wall, "
                     f"load {res['load']:.1f}")
    return "\n".join(lines)


def run_traffic_service_bench(args: argparse.Namespace) -> int:
    """``corridor bench traffic --service``: print the latency table (or JSON)."""
    from corridor.core.errors import InputError

    try:
        policies = [name.strip() for name in args.policy.split(",")]
        bad = [name for name in policies if name not in POLICIES]
        if bad or not policies:
            raise ValueError(f"policy={args.policy!r}: each must be one of {', '.join(POLICIES)}")
        results = [run_one(p, v, args.missions, args.seed, None, policy)
                   for p in (args.plant or ["default"]) for policy in policies
                   for v in (int(n) for n in args.vehicles.split(","))]
    except (InputError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(results, indent=2) if args.json else markdown(results))
    return 0
