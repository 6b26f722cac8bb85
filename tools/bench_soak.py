"""``corridor bench soak``: memory and reply guarantees of ``corridor serve`` under hostile load.

Two phases, each against a fresh ``corridor serve`` process with default settings on loopback:

- **memory**: after a warm-up, ``--goals`` plan requests from station 13 to distinct free goal
  poses with ``use_cache: false`` (each needs a heuristic field of its own: the traffic that grew
  memory without bound before the caches were bounded); the service's RSS is sampled from
  ``/proc/<pid>/status`` as it goes. Target: the last RSS within the configured cache bytes
  (the field cache of every vehicle profile) + 300 MB of the RSS after warm-up.
- **clients**: for each of ``--clients`` (default 1, 8, 32, 128) concurrent clients, each with one
  query in flight at a time, ``--seconds`` of mixed traffic: cached station pairs, uncached
  pairs, far free poses with ``hybrid_astar`` and short timeouts (0.05–1 s). Counts queries
  without a reply (no reply within timeout + 5 s) and, for every ``timeout`` reply, how late it
  came after the request's own deadline. Targets: 0 without a reply; every ``timeout`` within
  its deadline + 50 ms.
"""

from __future__ import annotations

import argparse
import random
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from corridor.schemas.keys import plant_key
from corridor.schemas.wire import PlanReply, TelemetrySummary

from .bench_service import _percentile, _start_service, client_session
from .benchmark_report import progress_of
from .processes import free_port, stop_process

MB = 1024 * 1024
MEMORY_MARGIN = 300 * MB
LATE_LIMIT_MS = 50.0


def _rss(pid: int) -> int:
    """Resident set size of process ``pid`` in bytes (Linux)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise RuntimeError(f"no VmRSS for pid {pid}")


def free_goal_poses(count: int, seed: int) -> list[tuple[float, float, float]]:
    """``count`` distinct collision-free poses of the default plant's default vehicle."""
    from corridor.core.plant import load_plant

    plant = load_plant()
    checker = plant.profile().checker
    grid = checker.grid
    rng = random.Random(seed)
    width, height = grid.occupied.shape[1] * grid.resolution, grid.occupied.shape[0] * grid.resolution
    poses: list[tuple[float, float, float]] = []
    while len(poses) < count:
        x = grid.origin_x + rng.uniform(0.0, width)
        y = grid.origin_y + rng.uniform(0.0, height)
        theta = rng.uniform(-3.14159, 3.14159)
        if checker.pose_free(x, y, theta):
            poses.append((round(x, 4), round(y, 4), round(theta, 4)))
    return poses


@dataclass
class Tally:
    """What the clients of one phase saw."""

    sent: int = 0
    replies: int = 0
    lost: int = 0
    by_status: dict[str, int] = field(default_factory=dict)
    late_ms: list[float] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _drive(
    sessions: list[Any], key: str, payloads: list[tuple[bytes, float]], clients: int, seconds: float, tally: Tally
) -> None:
    """``clients`` loops, each one query in flight, over ``sessions``, for ``seconds``."""
    import zenoh

    end = time.perf_counter() + seconds
    done = threading.Semaphore(0)
    rng = random.Random(clients)

    def one(client: int) -> None:
        if time.perf_counter() >= end:
            done.release()
            return
        payload, timeout = payloads[rng.randrange(len(payloads))]
        sent_at = time.perf_counter()
        got: list[bytes] = []

        def on_reply(reply: Any) -> None:
            if reply.ok is not None:
                got.append(reply.ok.payload.to_bytes())

        def on_done() -> None:
            elapsed_ms = (time.perf_counter() - sent_at) * 1000.0
            with tally.lock:
                if not got:
                    tally.lost += 1
                else:
                    tally.replies += 1
                    answer = msgspec.msgpack.decode(got[0], type=PlanReply)
                    code = answer.error.code if answer.error is not None else answer.status
                    tally.by_status[code] = tally.by_status.get(code, 0) + 1
                    if code == "timeout":
                        tally.late_ms.append(elapsed_ms - timeout * 1000.0)
            threading.Thread(target=one, args=(client,), daemon=True).start()

        with tally.lock:
            tally.sent += 1
        session = sessions[client % len(sessions)]
        session.get(key, zenoh.handlers.Callback(on_reply, on_done), payload=payload, timeout=timeout + 5.0)

    for client in range(clients):
        one(client)
    for _ in range(clients):
        done.acquire()


def _mixed_payloads(poses: list[tuple[float, float, float]], client_tag: str) -> list[tuple[bytes, float]]:
    """Cached pairs, uncached pairs and far free poses with short timeouts, with their timeouts."""
    out: list[tuple[bytes, float]] = []
    from corridor.core.plant import load_plant

    stations = sorted(load_plant().stations)[:6]
    for i, (a, b) in enumerate((a, b) for a in stations for b in stations if a != b):
        out.append((msgspec.msgpack.encode({"start": a, "goal": b, "request_id": f"{client_tag}:{i}"}), 5.0))
        out.append((msgspec.msgpack.encode({"start": a, "goal": b, "use_cache": False, "timeout": 2.0}), 2.0))
    for i, pose in enumerate(poses):
        timeout = (0.05, 0.1, 0.3, 1.0)[i % 4]
        body = {
            "start": "13",
            "goal": {"kind": "pose", "x": pose[0], "y": pose[1], "theta": pose[2]},
            "algorithm": "hybrid_astar",
            "use_cache": False,
            "timeout": timeout,
        }
        out.append((msgspec.msgpack.encode(body), timeout))
    return out


def memory_phase(goals: int, seed: int, bar: Any = None) -> dict[str, Any]:
    """RSS of a default ``corridor serve`` before and while it plans to ``goals`` distinct poses
    (``bar``: a progress-bar factory, ``benchmark_report.progress_of``)."""
    bar = bar or progress_of(None)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc, _startup, _line = _start_service(endpoint, "background")
    try:
        session = client_session(endpoint)
        key = plant_key("default", "plan")
        poses = free_goal_poses(goals + 20, seed)
        for pose in poses[:20]:  # warm-up: kernels, the first fields
            body = {"start": "13", "goal": {"kind": "pose", "x": pose[0], "y": pose[1], "theta": pose[2]}}
            next(iter(session.get(key, payload=msgspec.msgpack.encode(body), timeout=60)))
        time.sleep(2.0)  # the background preparation of fixed-goal fields settles
        warm = _rss(proc.pid)
        samples: list[tuple[int, int]] = [(0, warm)]
        tally = Tally()
        payloads = [
            (
                msgspec.msgpack.encode(
                    {
                        "start": "13",
                        "goal": {"kind": "pose", "x": p[0], "y": p[1], "theta": p[2]},
                        "use_cache": False,
                        "algorithm": "hybrid_astar",
                        "timeout": 10.0,
                    }
                ),
                10.0,
            )
            for p in poses[20:]
        ]
        step = max(1, goals // 10)
        for begin in bar(range(0, goals, step), desc="memory", unit="chunk"):
            chunk = payloads[begin : begin + step]
            _drive_list([session], key, chunk, tally)
            samples.append((begin + len(chunk), _rss(proc.pid)))
            print(f"  {begin + len(chunk)} goals: RSS {samples[-1][1] / MB:.0f} MB", file=sys.stderr)
        raw = next(iter(session.get(plant_key("default", "telemetry"), timeout=10))).ok.payload.to_bytes()
        caches = msgspec.msgpack.decode(raw, type=TelemetrySummary).cache.profiles
    finally:
        stop_process(proc)
    profiles = len(caches)
    configured = sum(p.fields.max_bytes for p in caches)
    return {
        "goals": goals,
        "warm_rss": warm,
        "final_rss": samples[-1][1],
        "max_rss": max(s[1] for s in samples),
        "samples": samples,
        "configured": configured,
        "profiles": profiles,
        "tally": tally,
    }


def _drive_list(sessions: list[Any], key: str, payloads: list[tuple[bytes, float]], tally: Tally) -> None:
    """Send every payload once, four in flight."""
    import zenoh

    permits = threading.Semaphore(4)
    finished = threading.Semaphore(0)
    for payload, timeout in payloads:
        permits.acquire()
        got: list[bytes] = []

        def on_reply(reply: Any, got: list[bytes] = got) -> None:
            if reply.ok is not None:
                got.append(reply.ok.payload.to_bytes())

        def on_done(got: list[bytes] = got) -> None:
            with tally.lock:
                tally.sent += 1
                if got:
                    tally.replies += 1
                    status = msgspec.msgpack.decode(got[0], type=PlanReply).status
                    tally.by_status[status] = tally.by_status.get(status, 0) + 1
                else:
                    tally.lost += 1
            permits.release()
            finished.release()

        sessions[0].get(key, zenoh.handlers.Callback(on_reply, on_done), payload=payload, timeout=timeout + 5.0)
    for _ in payloads:
        finished.acquire()


def clients_phase(counts: list[int], seconds: float, seed: int, bar: Any = None) -> list[tuple[int, Tally]]:
    """Mixed traffic from each number of concurrent clients against one fresh service."""
    bar = bar or progress_of(None)
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    proc, _startup, _line = _start_service(endpoint, "before_ready")
    results: list[tuple[int, Tally]] = []
    try:
        sessions = [client_session(endpoint) for _ in range(min(16, max(counts)))]
        key = plant_key("default", "plan")
        poses = free_goal_poses(400, seed + 1)
        for count in bar(counts, desc="clients", unit="run"):
            tally = Tally()
            payloads = _mixed_payloads(poses, f"soak{count}")
            print(f"  {count} clients for {seconds:.0f} s ...", file=sys.stderr)
            _drive(sessions[: min(len(sessions), count)], key, payloads, count, seconds, tally)
            results.append((count, tally))
    finally:
        stop_process(proc)
    return results


def report(memory: dict[str, Any] | None, clients: list[tuple[int, Tally]]) -> tuple[str, bool]:
    """The Markdown section and whether every target was met."""
    lines = ["## `corridor bench soak`", ""]
    ok = True
    if memory is not None:
        limit = memory["warm_rss"] + memory["configured"] + MEMORY_MARGIN
        met = memory["final_rss"] <= limit
        ok &= met and memory["tally"].lost == 0
        trail = ", ".join(f"{n}: {rss / MB:.0f}" for n, rss in memory["samples"])
        lines += [
            f"Memory: {memory['goals']} distinct free goal poses from station 13, `use_cache: false`, default "
            f"settings ({memory['profiles']} vehicle profiles × field cache "
            f"{memory['configured'] // memory['profiles'] // MB} MB).",
            "",
            f"- RSS after warm-up {memory['warm_rss'] / MB:.0f} MB, at the end {memory['final_rss'] / MB:.0f} MB, "
            f"peak {memory['max_rss'] / MB:.0f} MB; limit warm + configured + 300 MB = {limit / MB:.0f} MB: "
            f"{'met' if met else 'MISSED'}.",
            f"- RSS (MB) by goals planned: {trail}.",
            f"- replies {memory['tally'].replies}, without a reply {memory['tally'].lost}, "
            f"statuses {dict(sorted(memory['tally'].by_status.items()))}.",
            "",
        ]
    if clients:
        lines += [
            "| clients | queries | without a reply | timeouts | timeout lateness p50 / p99 / max ms | statuses |",
            "|---:|---:|---:|---:|---|---|",
        ]
        for count, tally in clients:
            late = tally.late_ms
            lateness = (
                f"{_percentile(late, 0.5):.1f} / {_percentile(late, 0.99):.1f} / {max(late):.1f}" if late else "-"
            )
            ok &= tally.lost == 0 and (not late or max(late) <= LATE_LIMIT_MS)
            statuses = ", ".join(f"{k} {v}" for k, v in sorted(tally.by_status.items()))
            lines.append(
                f"| {count} | {tally.sent} | {tally.lost} | {len(late)} | {lateness} | {statuses} |"
            )
        lines += ["", f"Targets: 0 without a reply; every `timeout` within its deadline + {LATE_LIMIT_MS:.0f} ms."]
    return "\n".join(lines) + "\n", ok


def run_soak_bench(args: argparse.Namespace) -> int:
    """Run the soak benchmark, print it, write it to docs/benchmarks.md unless ``--no-write``."""
    from corridor.tools.benchmark_report import machine_description, write_report

    quick = bool(getattr(args, "quick", False))
    goals = args.goals or (200 if quick else 5000)
    seconds = args.seconds or (3.0 if quick else 60.0)
    counts = [int(c) for c in (args.clients or ("1,8" if quick else "1,8,32,128")).split(",")]
    print(f"memory: {goals} distinct goal poses ...", file=sys.stderr)
    memory = memory_phase(goals, args.seed, progress_of(args)) if goals > 0 else None
    print("clients ...", file=sys.stderr)
    clients = clients_phase(counts, seconds, args.seed, progress_of(args)) if seconds > 0 else []
    section, ok = report(memory, clients)
    text = f"{section}\nMachine: {machine_description()}.\n"
    print(text)
    path = write_report("soak", text, args)
    if path is not None:
        print(f"written to {path}", file=sys.stderr)
    return 0 if ok else 1
