"""Failover and drain as real processes on loopback: a Python Zenoh router, ``corridor serve``
instances connected to it as peers (the compose.yaml layout), client sessions asking for plans.

A reply from an instance carries its id in ``instance``; an error the client library makes up
because no instance answered (``timeout`` / ``unknown_plant``) has none, so a query without a
reply is one whose PlanReply has no ``instance``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from support.fleet import zenoh_router
from support.service import free_port
from support.slow_plant import slow_search_plant_file

from corridor.clients.client import PlannerClient
from corridor.schemas.wire import PlanReply

pytestmark = pytest.mark.service

CORRIDOR = Path(sys.executable).with_name("corridor")


#: Goal poses Hybrid A* from station 13 cannot reach before any deadline of a few seconds (it
#: searches until the deadline): a plan that is still running when a drain ends.
SLOW_GOALS = [(11.5, 28.8, -3.04), (56.2, 39.5, -1.45), (49.4, 30.3, -0.45), (25.3, 10.0, 1.48)]


@dataclass
class Served:
    """One ``corridor serve`` process and its output."""

    name: str
    proc: subprocess.Popen
    listen: str
    lines: list[str] = field(default_factory=list)
    ready: threading.Event = field(default_factory=threading.Event)
    reader: threading.Thread | None = None

    def stdout(self) -> str:
        return "".join(self.lines)


def _serve(name: str, *args: str, env: dict[str, str] | None = None) -> Served:
    listen = f"tcp/127.0.0.1:{free_port()}"
    proc = subprocess.Popen(
        [str(CORRIDOR), "serve", "--no-multicast", "--instance-id", name, "--listen", listen, "--workers", "2", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=dict(os.environ, **(env or {})),
    )
    served = Served(name, proc, listen)

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            served.lines.append(line)
            if " ready in " in line:
                served.ready.set()

    served.reader = threading.Thread(target=pump, daemon=True)
    served.reader.start()
    return served


def _wait_ready(*instances: Served) -> None:
    for served in instances:
        assert served.ready.wait(120), served.stdout()[-3000:]


def _stop(served: Served) -> tuple[int, str]:
    """Exit status and stderr of ``served`` (killed if still running)."""
    if served.proc.poll() is None:
        served.proc.kill()
    rc = served.proc.wait(30)
    stderr = served.proc.stderr.read() if served.proc.stderr else ""
    if served.reader is not None:
        served.reader.join(5)
    return rc, stderr


@pytest.fixture
def router():
    """A Zenoh router (a Python session in router mode) on a free loopback port."""
    with zenoh_router() as endpoint:
        yield endpoint


@pytest.fixture
def pair(router):
    """Two instances connected to the router as peers, as in compose.yaml."""
    instances = [_serve(name, "--mode", "peer", "--connect", router) for name in ("fo-a", "fo-b")]
    try:
        _wait_ready(*instances)
        yield router, instances
    finally:
        for served in instances:
            _stop(served)


def _ask_continuously(client: PlannerClient, stop: threading.Event, replies: list[tuple[float, PlanReply]]) -> None:
    while not stop.is_set():
        replies.append((time.monotonic(), client.plan(13, 19, timeout=5.0)))
        time.sleep(0.02)


def _failover(pair, kill) -> tuple[list[tuple[float, PlanReply]], Served, Served, float]:
    """Plan queries from two client threads through the router, spread over both instances;
    ``kill`` one of them. Returns the replies, the stopped and the other instance, and when the
    stopped one was gone."""
    router, instances = pair
    client = PlannerClient(connect=router, multicast_scouting=False, timeout=5.0)
    try:
        first = client.plan(13, 19, timeout=10.0)  # also computes the plan once
        assert first.status == "ok" and first.instance, first
        victim = next(s for s in instances if s.name == first.instance)
        other = next(s for s in instances if s is not victim)
        # the client spreads its queries over both instances (round robin over their tokens)
        assert {client.plan(13, 19, timeout=10.0).instance for _ in range(4)} == {victim.name, other.name}
        stop = threading.Event()
        replies: list[tuple[float, PlanReply]] = []
        threads = [threading.Thread(target=_ask_continuously, args=(client, stop, replies)) for _ in range(2)]
        for thread in threads:
            thread.start()
        time.sleep(1.0)
        kill(victim.proc)
        victim.proc.wait(30)
        gone = time.monotonic()
        time.sleep(1.5)
        stop.set()
        for thread in threads:
            thread.join(30)
        return replies, victim, other, gone
    finally:
        client.close()


def test_sigterm_behind_a_router_loses_no_query(pair):
    replies, victim, other, gone = _failover(pair, lambda proc: proc.send_signal(signal.SIGTERM))
    rc, stderr = _stop(victim)
    assert rc == 0, stderr[-2000:]
    unanswered = [(t, r.error) for t, r in replies if not r.instance]
    assert unanswered == [], f"{len(unanswered)} of {len(replies)} plan queries got no reply: {unanswered[:3]}"
    assert all(r.status == "ok" for _, r in replies), [r.error for _, r in replies if r.status != "ok"][:3]
    after = [r.instance for t, r in replies if t > gone]
    assert after and set(after) == {other.name}
    assert "FATAL" not in stderr and "Traceback" not in stderr
    print(f"SIGTERM failover: {len(replies)} plan queries, all answered; {len(after)} by {other.name} after the exit")


def test_kill_behind_a_router_fails_over(pair):
    replies, victim, other, gone = _failover(pair, lambda proc: proc.kill())
    assert _stop(victim)[0] == -signal.SIGKILL
    unanswered = [round(t - gone, 3) for t, r in replies if not r.instance]
    # The router had already sent a query or two to the killed process; it ends them without a
    # reply when the link closes, the client sends each once more, and the other instance answers.
    assert unanswered == [], f"{len(unanswered)} of {len(replies)} plan queries got no reply: {unanswered}"
    slowest = max(t2 - t1 for (t1, _), (t2, _) in zip(replies, replies[2:], strict=False))
    print(f"kill -9: the slowest reply came {slowest:.2f} s after the one two before it")
    after = [r for t, r in replies if t > gone]
    assert after and all(r.status == "ok" and r.instance == other.name for r in after)
    print(f"kill -9 failover: {len(replies)} plan queries, {len(unanswered)} without a reply")


def test_sigterm_mid_plan_the_draining_instance_answers_and_the_other_plans_nothing_twice(router, tmp_path):
    """SIGTERM while slow plans run on the victim: its token goes at once, but the client does not
    send those requests again (the draining instance answers them, or answers ``overloaded``,
    which goes on to the other): the other instance gets exactly the requests it answers
    (before, it planned a copy of each one in flight on the victim: docs/fleet.md)."""
    plant = slow_search_plant_file(tmp_path)
    instances = [_serve(name, "--plant", str(plant), "--mode", "peer", "--connect", router,
                        env={"CORRIDOR_DRAIN_TIMEOUT": "2"}) for name in ("fo-a", "fo-b")]  # < LOST_GRACE_S
    try:
        _wait_ready(*instances)
        client = PlannerClient(connect=router, multicast_scouting=False, timeout=5.0)
        try:
            seen = {client.plan(13, 19, timeout=30.0).instance for _ in range(6)}
            assert seen == {"fo-a", "fo-b"}, seen
            victim, other = instances
            before = client.telemetry(instance=other.name).requests
            replies, threads = _start_slow_plans(client, 6, 8.0)
            time.sleep(1.0)
            victim.proc.send_signal(signal.SIGTERM)
            for thread in threads:
                thread.join(30)
            asked = client.telemetry(instance=other.name).requests - before
        finally:
            client.close()
        victim.proc.wait(30)
        rc, stderr = _stop(victim)
    finally:
        for served in instances:
            _stop(served)
    assert rc == 0, stderr[-2000:]
    assert len(replies) == 6 and all(r.instance for r in replies), [r.error for r in replies]
    by_victim = [r for r in replies if r.instance == victim.name]
    # something was in flight there: it answered a request, or its drain answered some `overloaded`
    assert by_victim or "drain:" in victim.stdout(), [(r.instance, r.error and r.error.code) for r in replies]
    answered = sum(r.instance == other.name for r in replies)
    assert asked == answered, (asked, answered, [(r.instance, r.error and r.error.code) for r in replies])
    print(f"SIGTERM mid-plan: {len(by_victim)} answered by the draining {victim.name}, {answered} by "
          f"{other.name}, which got {asked} plan requests")


def _start_slow_plans(client: PlannerClient, count: int,
                      timeout: float) -> tuple[list[PlanReply], list[threading.Thread]]:
    """``count`` threads each asking a slow hybrid_astar plan (SLOW_GOALS in turn), started; their
    replies are appended to the list as they come."""
    replies: list[PlanReply] = []

    def slow(goal: tuple[float, float, float]) -> None:
        replies.append(client.plan(13, goal, algorithm="hybrid_astar", use_cache=False, timeout=timeout))

    threads = [threading.Thread(target=slow, args=(SLOW_GOALS[i % len(SLOW_GOALS)],)) for i in range(count)]
    for thread in threads:
        thread.start()
    return replies, threads


def test_drain_answers_every_accepted_request_and_exits_cleanly(tmp_path):
    # the default plant without the stall fallback: these goals search for seconds (with it they
    # end in ~0.1 s, found unreachable)
    plant = slow_search_plant_file(tmp_path)
    served = _serve("fo-drain", "--plant", str(plant), env={"CORRIDOR_DRAIN_TIMEOUT": "2"})
    try:
        _wait_ready(served)
        client = PlannerClient(connect=served.listen, multicast_scouting=False)
        began = time.monotonic()
        replies, threads = _start_slow_plans(client, 10, 6.0)
        time.sleep(1.0)
        served.proc.send_signal(signal.SIGTERM)
        for thread in threads:
            thread.join(30)
        client.close()
        served.proc.wait(30)
        stopped = time.monotonic() - began
    finally:
        rc, stderr = _stop(served)
    assert rc == 0, stderr[-2000:]
    assert "FATAL" not in stderr and "Traceback" not in stderr, stderr[-2000:]
    assert len(replies) == 10
    assert all(r.instance == "fo-drain" for r in replies), [r.error for r in replies if r.instance != "fo-drain"]
    codes = sorted(r.error.code if r.error else "ok" for r in replies)
    assert set(codes) <= {"ok", "timeout", "overloaded"}, codes
    assert served.stdout().rstrip().endswith("stopped")
    print(f"drain: replies {codes}; exited 0 after {stopped:.1f} s")
