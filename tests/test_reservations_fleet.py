"""Two ``corridor serve --reservations postgresql://...`` instances behind a Zenoh router, sharing
one real PostgreSQL: concurrent reserved requests from several client threads (200; the issue's
1,000 with ``CORRIDOR_PG_FLEET_REQUESTS=1000``), vehicles chaining random station-to-station
missions on the default plant; one instance killed with
SIGKILL mid-run and restarted, the other stopped with SIGTERM later and restarted. Checked: no two
windows on a resource overlap in the table (a SQL self-join), every ok reply's plan holds windows
there, an independent space-time footprint check of every granted plan finds no overlap, the
first request sent after each stop is answered by the other instance, and a request re-sent after
its reply was lost gets its grant again (never ``bad_request``). The restore time (from the
signal to the first ok reply from the survivor to a request sent after it) is printed and only
bounded loosely (< 5 s, or 5 reserved round trips at p50 on a loaded machine): speed is
measured in ``python -m corridor.tools.bench_failover``, not timed in tests (``pytest -s``;
docs/benchmarks.md, *issue25-postgres*)."""

from __future__ import annotations

import math
import os
import random
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from support.fleet import zenoh_router
from support.logged_process import LoggedProcess, start_logged
from support.postgres import required_postgres_server
from support.service import default_backend
from support.spacetime import TimedTrack, poses_at, world_polygon

from corridor.clients.client import PlannerClient
from corridor.service.reservations.postgres import TABLE
from corridor.tools.processes import free_port
from corridor.tools.spacetime_check import polygons_overlap

pytestmark = pytest.mark.service

CORRIDOR = Path(sys.executable).with_name("corridor")
REQUESTS = int(os.environ.get("CORRIDOR_PG_FLEET_REQUESTS", "200"))
THREADS, VEHICLES_PER_THREAD = int(os.environ.get("CORRIDOR_PG_FLEET_THREADS", "4")), 2
KILL_AT, TERM_AT = 0.3, 0.65  # fractions of REQUESTS sent when an instance is stopped
#: How far ahead the missions start: no window the test checks ends (and expires) during the run.
AHEAD_S = 3600.0


@dataclass
class Asked:
    """One reserved request: who, from/to, when it was sent and answered, the reply."""

    vehicle: str
    start: str
    goal: str
    depart_at: float
    sent: float
    done: float
    reply: object


@dataclass
class Vehicle:
    name: str
    station: str
    clock: float  # its next departure (s since the epoch)
    tracks: list[TimedTrack] = field(default_factory=list)
    unknown: list[tuple[float, float]] = field(default_factory=list)  # spans a lost grant may cover
    lost_from: float | None = None


class Fleet:
    """The client side: vehicles, the stations they stand at or head to, every request asked."""

    def __init__(self, stations: list[str], vehicles: int, base: float) -> None:
        self.lock = threading.Lock()
        self.vehicles = [Vehicle(f"pg-{k}", stations[k], base) for k in range(vehicles)]
        self.stations = stations
        self.claimed = {v.station for v in self.vehicles}
        self.asked: list[Asked] = []
        self.sent = 0
        self.rng = random.Random(25)

    def next_mission(self, vehicle: Vehicle) -> str | None:
        """A goal no vehicle stands at or heads to (claimed), or None when the run is over."""
        with self.lock:
            if self.sent >= REQUESTS:
                return None
            self.sent += 1
            goal = self.rng.choice([s for s in self.stations if s not in self.claimed])
            self.claimed.add(goal)
            return goal

    def settle(self, vehicle: Vehicle, goal: str, moved: bool) -> None:
        with self.lock:
            self.claimed.discard(vehicle.station if moved else goal)
            if moved:
                vehicle.station = goal


def _serve(name: str, router: str, url: str) -> LoggedProcess:
    command = [str(CORRIDOR), "serve", "--no-multicast", "--instance-id", name, "--mode", "peer", "--connect", router,
               "--listen", f"tcp/127.0.0.1:{free_port()}", "--workers", "2", "--reservations", url]
    return start_logged(command, dict(os.environ))


def _ready(*served: LoggedProcess) -> None:
    for s in served:
        assert s.ready.wait(120), s.output()[-3000:]


def _track(reply) -> TimedTrack:
    poses = np.column_stack([reply.path.x, reply.path.y, reply.path.theta])
    return TimedTrack(poses, np.asarray(reply.path.t), tuple((w.index, w.start, w.duration) for w in reply.waits))


def _nearest_station(plan_id: str, poses: dict[str, tuple[float, float]]) -> str:
    x, y, _ = (float(v) for v in plan_id.partition("@")[2].split(","))
    return min(poses, key=lambda s: math.hypot(poses[s][0] - x, poses[s][1] - y))


def _drive(fleet: Fleet, client: PlannerClient, mine: list[Vehicle], db, poses) -> None:
    """Missions for this thread's vehicles (the one with the earliest clock next) until the run ends."""
    while True:
        vehicle = min(mine, key=lambda v: v.clock)
        goal = fleet.next_mission(vehicle)
        if goal is None:
            return
        sent = time.monotonic()
        reply = client.plan(vehicle.station, goal, vehicle=vehicle.name, reserve=True, depart_at=vehicle.clock,
                            poses="sampled", timeout=20.0)
        done = time.monotonic()
        with fleet.lock:
            fleet.asked.append(Asked(vehicle.name, vehicle.station, goal, vehicle.clock, sent, done, reply))
        if reply.status == "ok":
            if vehicle.lost_from is not None:
                vehicle.unknown.append((vehicle.lost_from, float(reply.path.t[0])))
                vehicle.lost_from = None
            vehicle.tracks.append(_track(reply))
            fleet.settle(vehicle, goal, moved=True)
            vehicle.clock = reply.arrive_at + 1.0
        elif reply.error.code == "blocked":
            fleet.settle(vehicle, goal, moved=False)
        else:  # no reply, or the retried request of a grant committed before its instance died:
            _resync(fleet, vehicle, goal, db, poses)  # the store says where the vehicle stands


def _resync(fleet: Fleet, vehicle: Vehicle, goal: str, db, poses) -> None:
    """The vehicle as the store has it (a fleet manager would read the reservations key)."""
    rows = db.execute(f"SELECT plan_id, start_t, end_t FROM {TABLE} WHERE vehicle = %s", (vehicle.name,)).fetchall()
    standing = [r for r in rows if math.isinf(r[2])]
    at = _nearest_station(standing[0][0], poses) if standing else vehicle.station
    if at != vehicle.station:  # granted, reply lost: its plan is unknown here from its departure on
        vehicle.lost_from = vehicle.lost_from or vehicle.clock
        vehicle.clock = max(r[2] for r in rows if math.isfinite(r[2])) + 1.0
    fleet.settle(vehicle, goal, moved=at == goal)


def _centres(poses: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """World positions of the vehicle-frame point ``centre`` at each pose (K, 3)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    return np.column_stack((poses[:, 0] + c * centre[0] - s * centre[1], poses[:, 1] + s * centre[0] + c * centre[1]))


def _outside_overlaps(vehicles: list[Vehicle], polygon: np.ndarray, step: float = 0.05) -> list[tuple]:
    """Pairs of footprints overlapping at one time (every ``step`` s), each vehicle standing at its
    start before its first plan and at each goal until its next; spans a lost grant covers skipped."""
    moving = [v for v in vehicles if v.tracks]
    begin = min(v.tracks[0].t[0] for v in moving)
    end = max(v.tracks[-1].t[-1] for v in moving) + 1.0
    times = np.arange(begin, end, step)
    at, known = {}, {}
    for v in moving:
        at[v.name] = poses_at(v.tracks, times)
        known[v.name] = np.ones(len(times), bool)
        for a, b in v.unknown:
            known[v.name][(times >= a) & (times < b)] = False
    centre = polygon.mean(axis=0)
    reach = float(np.max(np.hypot(*(polygon - centre).T)))
    found = []
    for i, a in enumerate(moving):
        for b in moving[i + 1:]:
            gap = np.hypot(*(_centres(at[a.name], centre) - _centres(at[b.name], centre)).T)
            for n in np.flatnonzero((gap <= 2 * reach) & known[a.name] & known[b.name]).tolist():
                pa, pb = world_polygon(polygon, at[a.name][n]), world_polygon(polygon, at[b.name][n])
                if polygons_overlap(pa[None], pb[None])[0]:
                    found.append((a.name, b.name, float(times[n])))
    return found


def _outside(a: Asked) -> float:
    """Seconds a request spent outside the instance that answered it (routing, re-sending after
    its first instance went away): its round trip less the service's arrival-to-reply time."""
    return a.done - a.sent - a.reply.timing.total_ms / 1000.0


def _restore(asked: list[Asked], stopped_at: float, survivor: str) -> tuple[float, float, float, float]:
    """After a stop: the restore time (from the stop to the first ok reply from ``survivor`` to a
    request sent after it), the round trip of the first request sent after it (answered by
    ``survivor``), the part of that spent outside the survivor, and the longest time outside an
    instance of any request sent before the stop and answered after it (re-sent to the survivor)."""
    after = sorted((a for a in asked if a.sent >= stopped_at and a.reply.instance), key=lambda a: a.sent)
    assert after, "no request was answered after the stop"
    first = after[0]
    assert first.reply.instance == survivor, (first.reply.instance, first.reply.error)
    served = [a.done for a in after if a.reply.instance == survivor and a.reply.status == "ok"]
    flying = [_outside(a) for a in asked if a.sent < stopped_at < a.done and a.reply.instance]
    return min(served) - stopped_at, first.done - first.sent, _outside(first), max(flying, default=0.0)


def test_two_instances_on_one_postgres_never_double_grant(tmp_path):
    import psycopg

    plant = default_backend().plant
    poses = {s: (st.pose[0], st.pose[1]) for s, st in plant.stations.items()}
    with required_postgres_server() as pg, zenoh_router() as router:
        served = {name: _serve(name, router, pg.url) for name in ("pg-a", "pg-b")}
        client = PlannerClient(connect=router, multicast_scouting=False, timeout=20.0)
        db = psycopg.connect(pg.url, autocommit=True)
        try:
            _ready(*served.values())
            warm = client.plan("11", "15", timeout=30.0)  # both up, numba kernels loaded
            assert warm.status == "ok", warm.error
            fleet = Fleet(sorted(poses), THREADS * VEHICLES_PER_THREAD, time.time() + AHEAD_S)
            groups = [fleet.vehicles[k::THREADS] for k in range(THREADS)]
            links = [psycopg.connect(pg.url, autocommit=True) for _ in groups]  # one per thread
            threads = [threading.Thread(target=_drive, args=(fleet, client, g, link, poses))
                       for g, link in zip(groups, links, strict=True)]
            begun = time.monotonic()
            for thread in threads:
                thread.start()
            stops = []
            for fraction, name, how in ((KILL_AT, "pg-a", "kill -9"), (TERM_AT, "pg-b", "SIGTERM")):
                while fleet.sent < fraction * REQUESTS and any(t.is_alive() for t in threads):
                    time.sleep(0.01)
                victim = served[name]
                signalled = time.monotonic()
                victim.proc.send_signal(signal.SIGKILL if how == "kill -9" else signal.SIGTERM)
                victim.proc.wait(60)
                stops.append((how, name, signalled, victim.proc.returncode))
                victim.stop(None)
                served[name] = _serve(name, router, pg.url)  # restarted under load
                _ready(served[name])
            for thread in threads:
                thread.join(600)
            elapsed = time.monotonic() - begun
            for link in links:
                link.close()
            for v in fleet.vehicles:  # a grant lost at the end: its plan unknown from then on
                if v.lost_from is not None:
                    v.unknown.append((v.lost_from, math.inf))

            asked = fleet.asked
            ok = [a for a in asked if a.reply.status == "ok"]
            codes = {}
            for a in asked:
                key = "ok" if a.reply.status == "ok" else a.reply.error.code
                codes[key] = codes.get(key, 0) + 1
            errors = sorted({(a.reply.error.code, a.reply.error.field, a.reply.error.message[:120])
                             for a in asked if a.reply.status != "ok" and a.reply.error.code != "blocked"})
            print(f"\nerrors other than blocked: {errors[:6]}")
            assert len(asked) == REQUESTS and len(ok) > REQUESTS // 3, codes
            # besides blocked: one lost with its instance (timeout / overloaded); nothing else, and
            # few of them. A re-sent request whose first grant went in gets that grant again (the
            # store's receipt), never bad_request on start
            lost = [a for a in asked if a.reply.status != "ok" and a.reply.error.code != "blocked"]
            refused = [a for a in lost if a.reply.error.code == "bad_request"]
            history = [[(b.start, b.goal, round(b.sent - begun, 2), round(b.done - begun, 2), b.reply.status,
                         b.reply.instance, b.reply.plan_id if b.reply.status == "ok" else b.reply.error.code)
                        for b in asked if b.vehicle == a.vehicle and b.sent <= a.sent][-3:] for a in refused[:2]]
            stopped = [(how, name, round(at - begun, 2)) for how, name, at, _ in stops]
            if refused:
                print(f"refused on start (none expected), the vehicle's last requests: {history}; stops {stopped}")
            assert {a.reply.error.code for a in lost} <= {"timeout", "overloaded"}, (errors, history, stopped)
            assert len(lost) <= max(4, REQUESTS // 50), errors
            assert stops[0][3] == -signal.SIGKILL and stops[1][3] == 0, stops

            doubled = db.execute(
                f"SELECT count(*) FROM {TABLE} a JOIN {TABLE} b ON a.plant = b.plant AND a.resource = b.resource"
                " AND a.ctid < b.ctid AND a.span && b.span").fetchone()[0]
            assert doubled == 0
            held = {r[0] for r in db.execute(f"SELECT DISTINCT plan_id FROM {TABLE}").fetchall()}
            missing = [a for a in ok if a.reply.plan_id not in held]
            detail = [(a.vehicle, a.start, a.goal, a.depart_at, a.reply.instance, a.reply.plan_id,
                       [(b.depart_at, b.reply.status, b.reply.plan_id if b.reply.status == "ok" else b.reply.error)
                        for b in asked if b.vehicle == a.vehicle and b.sent > a.sent][:2],
                       db.execute(f"SELECT plan_id, min(start_t), max(end_t), count(*) FROM {TABLE} WHERE vehicle = %s"
                                  " GROUP BY plan_id ORDER BY 2", (a.vehicle,)).fetchall()) for a in missing[:2]]
            assert missing == [], f"{len(missing)} ok replies whose grant is not in the table: {detail}"
            rows = db.execute(f"SELECT count(*) FROM {TABLE}").fetchone()[0]

            polygon = np.asarray(plant.profile(None).vehicle.footprint)
            assert _outside_overlaps(fleet.vehicles, polygon) == []

            latency = np.array([a.done - a.sent for a in ok]) * 1000.0
            print(f"\n{REQUESTS} reserved requests in {elapsed:.1f} s from {THREADS} threads, "
                  f"{len(fleet.vehicles)} vehicles: {codes}; {rows} windows in the table, 0 double-granted")
            print(f"grant latency through the service: p50 {np.percentile(latency, 50):.0f} ms, "
                  f"p99 {np.percentile(latency, 99):.0f} ms, max {latency.max():.0f} ms; "
                  f"by instance {_by_instance(ok)}")
            restores = []
            for (how, name, at, _), survivor in zip(stops, ("pg-b", "pg-a"), strict=True):
                restore, trip, outside, flying = _restore(asked, at, survivor)
                restores.append(restore)
                print(f"{how} of {name}: restored (first ok reply from {survivor} to a request sent after it) "
                      f"{restore * 1000:.0f} ms after the signal; the first request sent after it answered "
                      f"in {trip * 1000:.0f} ms "
                      f"({outside * 1000:.0f} ms of it outside the instance); requests in flight then spent up to "
                      f"{flying * 1000:.0f} ms outside an instance (re-sent)")
            print(f"load: {os.getloadavg()}")
            # loose on purpose (the bench measures it): a stop must not leave the client unserved
            # for longer than a few reserved round trips (the load sets those: 1.5 s at p50 at load 15)
            bound = max(5.0, 5.0 * float(np.percentile(latency, 50)) / 1000.0)
            assert max(restores) < bound, (restores, bound)
        finally:
            client.close()
            db.close()
            for s in served.values():
                s.stop(None)


def _by_instance(ok: list[Asked]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for a in ok:
        counts[a.reply.instance] = counts.get(a.reply.instance, 0) + 1
    return counts
