"""``python -m corridor.tools.bench_failover``: how soon a client is served again after one of two
instances stops (docs/fleet.md, *Restore after a stop*). A Zenoh router, two ``corridor serve
--reservations postgresql://...`` instances on one PostgreSQL (a scratch server unless
``--reservations`` names one), client threads on one ``PlannerClient`` sending reserved requests
(each vehicle between its own two stations, each departure 1 s after its last arrival). Each
repetition kills one instance (SIGKILL) and later stops the other (SIGTERM), restarting each and
waiting until it is prepared (``health.prepared``) before the next stop.

Per stop: **restore**, from the signal to the first ok reply from the survivor to a request sent
after the signal (what the two-instance test prints); **in flight**, from the signal to the last
reply to a request sent before it and answered after it (re-sent to the survivor). Printed as
p50 / max over the repetitions, with the steady round trip of ok replies and the machine load
(a restore is counted within ``--settle`` seconds of the signal: nan when none came by then).
``--one-survivor`` stops ``fo-b`` each time (``fo-a`` survives, warm; the restarted ``fo-b`` is
only waited for until ready); ``--trace`` prints every request around each stop: sent and done
relative to the signal, the instance, its own time and traffic phases, the time outside it."""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from corridor.clients.client import PlannerClient
from corridor.tools.bench_fleet import start_router
from corridor.tools.processes import free_port, stop_process

#: Each vehicle shuttles between its own two stations of the default plant.
PAIRS = (("11", "15"), ("12", "16"), ("13", "17"), ("14", "18"), ("19", "20"), ("21", "22"))


@dataclass
class Asked:
    sent: float
    done: float
    ok: bool
    instance: str | None
    service_ms: float = 0.0  # the reply's timing.total_ms: query arrival to reply on the instance
    phases: str = ""


class Served:
    """One ``corridor serve`` process; ``ready`` is set at its ready line."""

    def __init__(self, name: str, router: str, url: str) -> None:
        command = [sys.executable, "-m", "corridor.service.cli", "serve", "--no-multicast", "--instance-id", name,
                   "--mode", "peer", "--connect", router, "--listen", f"tcp/127.0.0.1:{free_port()}",
                   "--workers", "2", "--reservations", url]
        self.proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.ready = threading.Event()
        self.tail: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.tail = [*self.tail[-40:], line]
            if " ready in " in line:
                self.ready.set()

    def wait_ready(self) -> None:
        """Block until the ready line; a RuntimeError with its last lines when it exits first or
        takes over 300 s."""
        deadline = time.monotonic() + 300.0
        while not self.ready.wait(0.2):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("corridor serve did not get ready:\n" + "".join(self.tail))


def _drive(client: PlannerClient, pairs: list[tuple[str, str]], tag: str, asked: list[Asked],
           stop: threading.Event) -> None:
    """Reserved missions of this thread's vehicles (the earliest departure next) until ``stop``."""
    vehicles = [[f"{tag}-{k}", a, b, time.time() + 3600.0 + 900.0 * k] for k, (a, b) in enumerate(pairs)]
    while not stop.is_set():
        v = min(vehicles, key=lambda v: v[3])
        sent = time.monotonic()
        reply = client.plan(v[1], v[2], vehicle=v[0], reserve=True, depart_at=v[3], poses="none", timeout=20.0)
        timing = reply.timing
        phases = " ".join(f"{k}={v:.0f}" for k, v in sorted((timing.phases if timing else {}).items())
                          if k.startswith(("traffic", "queue")) or v > 20)
        asked.append(Asked(sent, time.monotonic(), reply.status == "ok", reply.instance,
                           timing.total_ms if timing else 0.0, phases))
        if reply.status == "ok":
            v[1], v[2], v[3] = v[2], v[1], reply.arrive_at + 1.0
        else:  # start it over somewhere else in time (its windows freed)
            list(client.session.get(client.key("traffic/cancel"), payload=json.dumps({"vehicle": v[0]}), timeout=5))
            v[3] += 600.0


def restore_times(asked: list[Asked], at: float, survivor: str) -> tuple[float, float]:
    """(restore, in flight) seconds after a stop signalled at ``at`` (monotonic)."""
    after = [a.done - at for a in asked if a.sent >= at and a.ok and a.instance == survivor]
    flying = [a.done - at for a in asked if a.sent < at < a.done]
    return (min(after) if after else float("nan")), max(flying, default=0.0)


def timeline(asked: list[Asked], at: float, before: float = 2.0, after: float = 3.0) -> list[str]:
    """The requests around a stop at ``at``: sent and done relative to it (ms), where answered, the
    instance's own time and its traffic phases (the rest of the round trip is outside it)."""
    rows = sorted((a for a in asked if a.done > at - before and a.sent < at + after), key=lambda a: a.sent)
    return [f"  sent {(a.sent - at) * 1000:+6.0f} done {(a.done - at) * 1000:+6.0f} {a.instance} ok={a.ok} "
            f"service {a.service_ms:.0f} outside {(a.done - a.sent) * 1000 - a.service_ms:.0f} {a.phases}"
            for a in rows]


def _prepared(client: PlannerClient, name: str, wait: float = 300.0) -> None:
    """Until instance ``name`` reports ``prepared`` (its heuristic fields computed in the background
    after ready, which takes a core for a while) or ``wait`` seconds have passed."""
    deadline = time.monotonic() + wait
    while time.monotonic() < deadline and not client.health(timeout=2.0, instance=name).prepared:
        time.sleep(0.5)


@contextlib.contextmanager
def _database(url: str | None) -> Iterator[str]:
    if url:
        yield url
        return
    from corridor.tools.pg_scratch import postgres_server

    with postgres_server() as server:
        yield server.url


def run(repetitions: int, threads: int, settle: float, url: str | None, trace: bool = False,
        one_survivor: bool = False) -> dict[str, list[tuple[float, float]]]:
    """Measure; returns per stop kind the (restore, in flight) of each repetition. With
    ``one_survivor`` every stop is of ``fo-b`` (``fo-a`` survives each, warm), and the restarted
    ``fo-b`` is waited for until ready only, not until prepared (it never survives a stop)."""
    found: dict[str, list[tuple[float, float]]] = {"kill -9": [], "SIGTERM": []}
    with _database(url) as db:
        router_proc, router = start_router()
        served = {name: Served(name, router, db) for name in ("fo-a", "fo-b")}
        stop = threading.Event()
        workers: list[threading.Thread] = []
        try:
            for s in served.values():
                s.wait_ready()
            client = PlannerClient(connect=router, multicast_scouting=False, timeout=20.0)
            for a, b in PAIRS:  # every mission's path planned once (cached and shared) before the traffic
                client.plan(a, b, timeout=60.0)
                client.plan(b, a, timeout=60.0)
            asked: list[Asked] = []
            workers = [threading.Thread(target=_drive, args=(client, list(PAIRS[k::threads]), f"fo{k}", asked, stop))
                       for k in range(threads)]
            for w in workers:
                w.start()
            for rep in range(repetitions):
                victims = ("fo-b", "fo-b") if one_survivor else ("fo-a", "fo-b") if rep % 2 == 0 else ("fo-b", "fo-a")
                for how, name in zip(("kill -9", "SIGTERM"), victims, strict=True):
                    time.sleep(settle)
                    survivor = next(n for n in served if n != name)
                    at = time.monotonic()
                    served[name].proc.send_signal(signal.SIGKILL if how == "kill -9" else signal.SIGTERM)
                    served[name].proc.wait(60)
                    time.sleep(max(0.0, at + settle - time.monotonic()))  # the survivor alone for a while
                    found[how].append(restore_times(asked, at, survivor))
                    r, f = found[how][-1]
                    print(f"rep {rep + 1} {how} of {name}: restore {r * 1000:.0f} ms, in flight {f * 1000:.0f} ms",
                          flush=True)
                    if trace:
                        print("\n".join(timeline(asked, at)), flush=True)
                    served[name] = Served(name, router, db)
                    served[name].wait_ready()
                    if not one_survivor:
                        _prepared(client, name)  # a fresh instance is no survivor yet: its fields are still computed
            stop.set()
            for w in workers:
                w.join(60)
            trips = [a.done - a.sent for a in asked if a.ok]
            print(f"{len(asked)} requests, {sum(a.ok for a in asked)} ok; round trip of ok replies p50 "
                  f"{np.median(trips) * 1000:.0f} ms")
            client.close()
        finally:
            stop.set()
            for s in served.values():
                if s.proc.poll() is None:
                    s.proc.kill()
                s.proc.wait(30)
            stop_process(router_proc)
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m corridor.tools.bench_failover", description=__doc__)
    parser.add_argument("--repetitions", type=int, default=3, help="kill -9 + SIGTERM pairs (default 3)")
    parser.add_argument("--threads", type=int, default=2, help="client threads (default 2; 6 vehicles in all)")
    parser.add_argument("--settle", type=float, default=4.0, help="seconds of traffic before and after each stop")
    parser.add_argument("--trace", action="store_true", help="print every request around each stop")
    parser.add_argument("--one-survivor", action="store_true",
                        help="stop fo-b each time (fo-a survives, warm); do not wait for fo-b's fields")
    parser.add_argument("--reservations", default=None, help="postgresql://... (default: a scratch server)")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # a stopped bench still stops what it started
    found = run(args.repetitions, args.threads, args.settle, args.reservations, args.trace, args.one_survivor)
    for how, rows in found.items():
        restore = np.array([r for r, _ in rows]) * 1000.0
        flying = np.array([f for _, f in rows]) * 1000.0
        print(f"{how}: restore p50 {np.median(restore):.0f} / max {restore.max():.0f} ms; in flight p50 "
              f"{np.median(flying):.0f} / max {flying.max():.0f} ms ({len(rows)} stops)")
    print(f"load {os.getloadavg()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
