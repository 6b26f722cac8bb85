"""The PostgreSQL reservation store under concurrency, on a real server (tests/support/postgres.py;
skipped without it unless CORRIDOR_CI=1): 1,000 concurrent grants of overlapping windows from
several threads, and from two separate processes, leave 0 double-granted windows (a self-join
over the table, independent of the constraint) and only whole grants; an instance killed with
SIGKILL mid-grant and another SIGTERM'd leave only whole grants, and a new connection grants
within 1 s; the store reconnects after the server restarts."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from support.postgres import Server, required_postgres_server
from support.reservation_worker import random_windows

from corridor.core.traffic.windows import Window
from corridor.service.reservations import GrantConflict
from corridor.service.reservations.postgres import TABLE, PostgresStore
from corridor.tools.processes import stop_process

pytestmark = pytest.mark.service

WORKER = Path(__file__).resolve().parent / "support" / "reservation_worker.py"
PLANT = "plant-x"  # the worker's


@pytest.fixture(scope="module")
def server() -> Iterator[Server]:
    with required_postgres_server() as running:
        yield running


@pytest.fixture
def store(server: Server) -> Iterator[PostgresStore]:
    opened = PostgresStore(server.url)
    opened._run(lambda conn: conn.execute(f"TRUNCATE {TABLE}"))
    yield opened
    opened.close()


def double_granted(store: PostgresStore) -> int:
    """Pairs of windows on one resource of one plant that overlap, by their columns (not the
    constraint's range)."""
    return store._run(lambda conn: conn.execute(
        f"SELECT count(*) FROM {TABLE} a JOIN {TABLE} b ON a.plant = b.plant AND a.resource = b.resource"
        " AND a.ctid < b.ctid AND a.start_t < b.end_t AND b.start_t < a.end_t").fetchone()[0])


def partial_grants(store: PostgresStore) -> list[tuple[str, int]]:
    """Plan ids whose row count differs from the count their name carries (``...n<count>``)."""
    rows = store._run(lambda conn: conn.execute(
        f"SELECT plan_id, count(*) FROM {TABLE} GROUP BY plan_id").fetchall())
    return [(p, n) for p, n in rows if n != int(p.rsplit("n", 1)[1])]


def granted_plans(store: PostgresStore) -> int:
    return store._run(lambda conn: conn.execute(f"SELECT count(DISTINCT plan_id) FROM {TABLE}").fetchone()[0])


def worker(server: Server, prefix: str, grants: int, threads: int, seed: int, span: float) -> subprocess.Popen:
    proc = subprocess.Popen(
        [sys.executable, str(WORKER), server.url, prefix, str(grants), str(threads), str(seed), str(span)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


def test_1000_concurrent_grants_from_threads(store: PostgresStore):
    refused: list[int] = []

    def run(t: int) -> None:
        rng = random.Random(t)
        for k in range(t, 1000, 8):
            count = rng.randint(1, 6)
            windows = random_windows(rng, f"t-v{k}", f"t-{k}n{count}", count, 2000.0)
            try:
                store.grant(PLANT, f"t-v{k}", windows, min(x.start for x in windows))
            except GrantConflict as conflict:
                assert conflict.vehicle != f"t-v{k}" and conflict.window.resource == conflict.resource
                refused.append(k)

    threads = [threading.Thread(target=run, args=(t,)) for t in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert 0 < len(refused) < 1000  # overlapping windows: some grants are refused, others go in
    assert double_granted(store) == 0
    assert partial_grants(store) == []
    assert granted_plans(store) == 1000 - len(refused)


def test_1000_concurrent_grants_from_two_processes(server: Server, store: PostgresStore):
    procs = [worker(server, f"p{i}", 500, 4, seed=i, span=2000.0) for i in (1, 2)]
    for proc in procs:
        proc.stdin.write("go\n")  # type: ignore[union-attr]
        proc.stdin.flush()  # type: ignore[union-attr]
    verdicts = []
    for proc in procs:
        out, _ = proc.communicate(timeout=300)
        assert proc.returncode == 0 and out.rstrip().endswith("done")
        verdicts += [line.split()[0] for line in out.splitlines() if line.split()[0] in ("granted", "refused")]
    assert len(verdicts) == 1000
    granted = verdicts.count("granted")
    assert 0 < granted < 1000
    assert double_granted(store) == 0
    assert partial_grants(store) == []
    assert granted_plans(store) == granted


def _in_grant(store: PostgresStore, prefix: str, timeout: float = 30.0) -> None:
    """Wait until the worker ``prefix``'s connections have a transaction open (mid-grant)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        busy = store._run(lambda conn: conn.execute(
            "SELECT count(*) FROM pg_stat_activity WHERE application_name = %s AND xact_start IS NOT NULL",
            (f"corridor-{prefix}",)).fetchone()[0])
        if busy:
            return
    raise AssertionError(f"worker {prefix} never was mid-grant")


def _new_connection_grants(server: Server) -> float:
    """Seconds a new store (a new connection) takes to open and grant one window."""
    t0 = time.monotonic()
    fresh = PostgresStore(server.url)
    fresh.grant(PLANT, "after-kill", [Window("after-kill", "corridor C1/1,0", 1e9, 1e9 + 10, "after-n1")], 1e9)
    fresh.close()
    return time.monotonic() - t0


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["kill-9", "sigterm"])
def test_an_instance_killed_mid_grant_leaves_whole_grants(server: Server, store: PostgresStore, sig: int):
    """Two instances grant 60-window plans (mostly accepted: long transactions); one is killed
    (``sig``) while a grant of it is open, the other finishes its grants."""
    victim = worker(server, "k1", 100_000, 4, seed=7, span=1e6)
    other = worker(server, "k2", 200, 2, seed=8, span=1e6)
    for proc in (victim, other):
        proc.stdin.write("go\n")  # type: ignore[union-attr]
        proc.stdin.flush()  # type: ignore[union-attr]
    try:
        for _ in range(20):  # some grants of the victim committed first
            assert victim.stdout.readline().split()[0] in ("granted", "refused")  # type: ignore[union-attr]
        _in_grant(store, "k1")
        os.kill(victim.pid, sig)
        assert victim.wait(10) == -sig
        elapsed = _new_connection_grants(server)
        assert elapsed < 1.0, f"a new connection granted {elapsed:.2f} s after the kill"
        out, _ = other.communicate(timeout=300)
        assert other.returncode == 0 and out.rstrip().endswith("done")
        others = out.split().count("granted")
    finally:
        for proc in (victim, other):
            stop_process(proc, 5.0)
    assert double_granted(store) == 0
    assert partial_grants(store) == []
    assert granted_plans(store) > others + 1  # the other's, the new connection's and some of the victim's


def test_the_store_reconnects_after_the_server_restarts(server: Server, store: PostgresStore):
    store.grant(PLANT, "agv-1", [Window("agv-1", "a", 0, 10, "r-n1")], 0)
    server.stop()
    server.start()
    assert store.active(PLANT, -1) == [Window("agv-1", "a", 0, 10, "r-n1")]
    with pytest.raises(GrantConflict):
        store.grant(PLANT, "agv-2", [Window("agv-2", "a", 5, 6)], 5)
