"""``corridor bench service``: the service's latency and throughput over real Zenoh on loopback.

In one run, with the service (``corridor serve``) and an empty queryable each in their own
process and the measuring client in this one:

- bare round trip: a query to a queryable that answers an empty payload (the floor), and the
  same with a reply as large as the cached plan (what moving the bytes costs), and that again
  with the plan request as the query's payload (the same bytes both ways as a cache hit: the
  yardstick of the cache-hit targets);
- cache hit: the same station pair again and again through ``corridor/default/plan``;
- cold ``roadmap``: every ordered station pair with ``use_cache: false`` (no plan cache, no leg
  cache), and each pair's first request with the caches on (leg cache warm from earlier pairs);
- throughput: cached replies per second with 1, 4 and 16 concurrent clients (one Zenoh session
  each, one query in flight each), next to the same for the bare queryable with a reply as large.

Round trips are timed from ``get`` to the final reply with the payload as bytes (what any
client pays), the four kinds interleaved in chunks of 50; the Python client's decode of a
PlanReply is reported on its own row.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import threading
import time
from dataclasses import dataclass
from typing import Any

import msgspec

from corridor.schemas.keys import plant_key
from corridor.schemas.wire import PlanReply, StationsReply, TelemetrySummary

from .processes import drain_output, free_port, stop_process

ECHO_SCRIPT = """
import sys, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"peer"')
c.insert_json5("listen/endpoints", '["%s"]')
c.insert_json5("scouting/multicast/enabled", "false")
payload = b"x" * int(sys.argv[1])
s = zenoh.open(c)
def answer(q):
    q.reply(q.key_expr, payload)
    q.drop()
qa = s.declare_queryable("bench/echo", zenoh.handlers.Callback(answer, indirect=False), complete=True)
print("ready", flush=True)
sys.stdin.read()
qa.undeclare()
s.close()
"""


@dataclass
class Row:
    """One line of the report."""

    name: str
    count: int
    p50_ms: float
    p95_ms: float
    p99_ms: float
    note: str = ""


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    index = min(len(ordered) - 1, max(0, int(round(q * (len(ordered) - 1)))))
    return ordered[index]


def _row(name: str, values_ms: list[float], note: str = "") -> Row:
    p50, p95, p99 = (_percentile(values_ms, q) for q in (0.5, 0.95, 0.99))
    return Row(name, len(values_ms), p50, p95, p99, note)


def client_session(endpoint: str) -> Any:
    """A Zenoh client session on ``endpoint`` (multicast scouting off), retried while the
    service's listener comes up."""
    import zenoh

    from corridor.clients.client import make_config

    config = make_config(connect=endpoint, mode="client", multicast_scouting=False)
    for _ in range(100):
        try:
            return zenoh.open(config)
        except zenoh.ZError:
            time.sleep(0.05)
    return zenoh.open(config)


def _timed_gets(session: Any, key: str, payload: bytes | None, count: int, warmup: int = 50) -> list[float]:
    out: list[float] = []
    for i in range(count + warmup):
        t0 = time.perf_counter()
        n = 0
        for reply in session.get(key, payload=payload, timeout=30):
            reply.ok.payload.to_bytes()
            n += 1
        elapsed = (time.perf_counter() - t0) * 1000.0
        if n != 1:
            raise RuntimeError(f"{key}: expected one reply, got {n}")
        if i >= warmup:
            out.append(elapsed)
    return out


def _throughput(
    sessions: list[Any], key: str, payload: bytes | None, in_flight: int, seconds: float
) -> tuple[float, int]:
    """Replies per second with ``in_flight`` queries outstanding, spread round-robin over
    ``sessions`` (one per client; callbacks, no thread per query)."""
    import zenoh

    permits = threading.Semaphore(in_flight)
    lock = threading.Lock()
    done = 0
    errors = 0

    def on_reply(reply: Any) -> None:
        nonlocal errors
        if reply.ok is None:
            with lock:
                errors += 1

    def on_done() -> None:
        nonlocal done
        with lock:
            done += 1
        permits.release()

    t0 = time.perf_counter()
    end = t0 + seconds
    sent = 0
    while time.perf_counter() < end:
        permits.acquire()
        session = sessions[sent % len(sessions)]
        session.get(key, zenoh.handlers.Callback(on_reply, on_done, indirect=False), payload=payload, timeout=30)
        sent += 1
    for _ in range(in_flight):
        permits.acquire()
    elapsed = time.perf_counter() - t0
    return done / elapsed, errors


def _start_service(
    endpoint: str, prepare: str = "before_ready", extra: list[str] | None = None
) -> tuple[subprocess.Popen, float, str]:
    env = dict(os.environ, CORRIDOR_PREPARE=prepare, CORRIDOR_INSTANCE_ID="bench")
    command = [sys.executable, "-m", "corridor.service.cli", "serve", "--listen", endpoint, "--no-multicast"]
    command += extra or []
    t0 = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    assert proc.stdout is not None
    for line in proc.stdout:
        if " ready in " in line:
            startup = time.perf_counter() - t0
            drain_output(proc)
            return proc, startup, line.strip()
    raise RuntimeError(f"corridor serve exited with {proc.wait()} before 'ready'")


def _start_echo(endpoint: str, size: int) -> subprocess.Popen:
    command = [sys.executable, "-c", ECHO_SCRIPT % endpoint, str(size)]
    proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    if proc.stdout.readline().strip() != "ready":
        raise RuntimeError("the empty queryable did not start")
    return proc


def run_service_bench(args: argparse.Namespace) -> int:
    """Run the benchmark, print the table, write it to docs/benchmarks.md unless ``--no-write``
    (``--uncached`` runs ``bench_uncached`` instead: the command chooses)."""
    from corridor.tools.benchmark_report import machine_description, progress_of, write_report

    quick = bool(getattr(args, "quick", False))
    n_rt = getattr(args, "round_trips", None) or (300 if quick else 3000)
    seconds = getattr(args, "seconds", None) or (1.0 if quick else 4.0)
    load_before = os.getloadavg()[0]
    bar = progress_of(args)
    print("startup of corridor serve with default settings ...", file=sys.stderr)
    default_proc, default_startup, _ = _start_service(f"tcp/127.0.0.1:{free_port()}", "background")
    stop_process(default_proc)
    service_ep = f"tcp/127.0.0.1:{free_port()}"
    print("starting corridor serve (prepare before ready) ...", file=sys.stderr)
    service, startup, ready_line = _start_service(service_ep)
    procs: list[tuple[subprocess.Popen, bool]] = [(service, False)]
    rows: list[Row] = []
    notes: list[str] = []
    try:
        session = client_session(service_ep)
        plan_key = plant_key("default", "plan")
        request = msgspec.msgpack.encode({"start": 13, "goal": 19})
        first = next(iter(session.get(plan_key, payload=request, timeout=60))).ok.payload.to_bytes()
        reply = msgspec.msgpack.decode(first, type=PlanReply)
        if reply.status != "ok":
            raise RuntimeError(f"13 -> 19 failed: {reply.error}")
        reply_size = len(first)

        echo_ep = f"tcp/127.0.0.1:{free_port()}"
        echo_big_ep = f"tcp/127.0.0.1:{free_port()}"
        echo = _start_echo(echo_ep, 0)
        echo_big = _start_echo(echo_big_ep, reply_size)
        procs += [(echo, True), (echo_big, True)]
        echo_session = client_session(echo_ep)
        echo_big_session = client_session(echo_big_ep)

        print("round trips ...", file=sys.stderr)
        # interleave them in small chunks so machine noise (other work's load changes within
        # seconds) hits them alike
        bare: list[float] = []
        bare_big: list[float] = []
        bare_same: list[float] = []  # the query carries the plan request's bytes too
        hits: list[float] = []
        chunk = 50
        for _ in bar(range(max(1, n_rt // chunk)), desc="round trips", unit="chunk"):
            bare += _timed_gets(echo_session, "bench/echo", None, chunk, warmup=5)
            bare_big += _timed_gets(echo_big_session, "bench/echo", None, chunk, warmup=5)
            bare_same += _timed_gets(echo_big_session, "bench/echo", request, chunk, warmup=5)
            hits += _timed_gets(session, plan_key, request, chunk, warmup=5)
        rows.append(_row("bare round trip, empty queryable", bare, "the floor"))
        rows.append(_row(f"bare round trip, {reply_size / 1024:.1f} KiB reply", bare_big, "same bytes as the plan"))
        rows.append(
            _row("bare round trip, same query and reply bytes", bare_same, "the plan request as query payload")
        )
        rows.append(
            _row(
                f"cache hit 13 -> 19 ({reply_size / 1024:.1f} KiB, geometry only)", hits, "MessagePack, raw bytes"
            )
        )

        t_dec: list[float] = []
        for _ in range(200):
            t0 = time.perf_counter()
            msgspec.msgpack.decode(first, type=PlanReply)
            t_dec.append((time.perf_counter() - t0) * 1000.0)
        rows.append(_row("client decode of that PlanReply", t_dec, "msgspec, in the client"))

        stations_raw = next(iter(session.get(plant_key("default", "stations"), timeout=10))).ok.payload.to_bytes()
        ids = [s.id for s in msgspec.msgpack.decode(stations_raw, type=StationsReply).stations]
        pairs = [(a, b) for a in ids for b in ids if a != b]
        if quick:
            pairs = pairs[:: max(1, len(pairs) // 20)]
        print(f"cold roadmap plans over {len(pairs)} station pairs ...", file=sys.stderr)
        cold: list[float] = []
        cold_server: list[float] = []
        failures = 0
        for a, b in bar(pairs, desc="cold plans", unit="plan"):
            payload = msgspec.msgpack.encode({"start": a, "goal": b, "use_cache": False})
            t0 = time.perf_counter()
            data = next(iter(session.get(plan_key, payload=payload, timeout=60))).ok.payload.to_bytes()
            cold.append((time.perf_counter() - t0) * 1000.0)
            answer = msgspec.msgpack.decode(data, type=PlanReply)
            failures += answer.status != "ok"
            cold_server.append(answer.timing.total_ms)
        rows.append(_row("cold roadmap, no caches (all pairs)", cold, f"{failures} failed"))
        rows.append(_row("  of which in the service", cold_server, "query arrival to reply"))
        first_time: list[float] = []
        for a, b in bar(pairs, desc="new pairs", unit="plan"):
            payload = msgspec.msgpack.encode({"start": a, "goal": b})
            t0 = time.perf_counter()
            next(iter(session.get(plan_key, payload=payload, timeout=60))).ok.payload.to_bytes()
            first_time.append((time.perf_counter() - t0) * 1000.0)
        rows.append(_row("new pair, plan cache miss, leg cache warm", first_time, ""))

        print("throughput ...", file=sys.stderr)
        rates: list[tuple[int, float, int, float]] = []
        clients = [session] + [client_session(service_ep) for _ in range(15)]
        echo_clients = [echo_big_session] + [client_session(echo_big_ep) for _ in range(15)]
        for n in bar((1, 4, 16), desc="throughput", unit="run"):
            rate, errors = _throughput(clients[:n], plan_key, request, n, seconds)
            bare_rate, _ = _throughput(echo_clients[:n], "bench/echo", None, n, seconds / 2)
            rates.append((n, rate, errors, bare_rate))
        for extra in clients[1:] + echo_clients[1:]:
            extra.close()
        tele_raw = next(iter(session.get(plant_key("default", "telemetry"), timeout=10))).ok.payload.to_bytes()
        telemetry = msgspec.msgpack.decode(tele_raw, type=TelemetrySummary)
        road = next((a for a in telemetry.algorithms if a.algorithm == "roadmap"), None)
        for s in (session, echo_session, echo_big_session):
            s.close()
    finally:
        for proc, by_stdin in procs:
            stop_process(proc, close_stdin=by_stdin)

    # the bare round trip of the same bytes: a reply as large, to a query with the same payload
    bare_p50, bare_p99 = rows[2].p50_ms, rows[2].p99_ms
    hit = rows[3]
    cold_p50 = rows[5].p50_ms
    best_rate = max(rate for _, rate, _, _ in rates)
    checks = [
        ("default reply 13 -> 19 <= 12 kB", reply_size <= 12_000, f"{reply_size:,} B"),
        ("cache-hit p50 <= 1.5x bare p50 (same size)", hit.p50_ms <= 1.5 * bare_p50, f"{hit.p50_ms / bare_p50:.2f}x"),
        ("cache-hit p99 <= 2.5x bare p99 (same size)", hit.p99_ms <= 2.5 * bare_p99, f"{hit.p99_ms / bare_p99:.2f}x"),
        (">= 2,000 cached replies/s", best_rate >= 2000, f"{best_rate:,.0f}/s"),
        ("cold roadmap p50 <= 15 ms", cold_p50 <= 15.0, f"{cold_p50:.1f} ms"),
    ]
    lines = [
        "## Service (`corridor bench service`)",
        "",
        f"Machine: {machine_description()}. {'Quick run. ' if quick else ''}Service, empty queryable and client "
        "in separate processes on one machine, Zenoh TCP on loopback, multicast scouting off. "
        f"Load average (1 min) at the start / end of the run: {load_before:.2f} / {os.getloadavg()[0]:.2f}.",
        f"Startup of `corridor serve`, spawn to the ready line: {default_startup:.2f} s with default settings "
        f"(heuristic fields in the background after ready); {startup:.2f} s with `prepare: before_ready` "
        "(the service measured below).",
        "",
        "| measurement | n | p50 ms | p95 ms | p99 ms | note |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        lines.append(f"| {r.name} | {r.count} | {r.p50_ms:.3f} | {r.p95_ms:.3f} | {r.p99_ms:.3f} | {r.note} |")
    lines += [
        "",
        "| concurrent clients (sessions, one query in flight each) | cached plan replies/s | errors "
        f"| bare {reply_size / 1024:.0f} KiB replies/s |",
        "|---:|---:|---:|---:|",
    ]
    for n, rate, errors, bare_rate in rates:
        lines.append(f"| {n} | {rate:,.0f} | {errors} | {bare_rate:,.0f} |")
    if road is not None:
        notes.append(
            f"Service-side (telemetry, query arrival to the reply's bytes, not the send): cache-hit p50 "
            f"{road.hit_total.p50_ms:.3f} ms, p99 {road.hit_total.p99_ms:.3f} ms "
            f"over {road.hit_total.count} hits; misses p50 {road.miss_total.p50_ms:.1f} ms."
        )
    lines += ["", "| target | met | measured |", "|---|---|---|"]
    for name, ok, value in checks:
        lines.append(f"| {name} | {'yes' if ok else '**no**'} | {value} |")
    if notes:
        lines += [""] + notes
    markdown = "\n".join(lines) + "\n"
    print(markdown)
    print(ready_line, file=sys.stderr)
    path = write_report("service", markdown, args)
    if path is not None:
        print(f"written to {path}", file=sys.stderr)
    return 0


def _main() -> int:  # pragma: no cover - ``python -m corridor.tools.bench_service``
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--no-write", action="store_true")
    parser.add_argument("--output", default=None)
    return run_service_bench(parser.parse_args())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(_main())

