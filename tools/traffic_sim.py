"""The simulated fleet of ``corridor bench traffic``: one event loop in simulated time, three modes.

Every vehicle starts at its own site. When it wants a mission it draws an order of all sites from
its own seeded stream (one draw per mission, so every mode draws the same orders) and takes the
first free site in that order (neither held by a standing vehicle nor the goal of another), drives
there, stands ``DWELL_S`` and wants the next; after the run no mission starts, and one under way
that has not ended ``DRAIN_S`` later counts as a deadlock. A vehicle that wants a mission and gets
none for more than ``GRIDLOCK_S`` within the run (it stands idle: every site it tries is refused)
counts as gridlocked: a gridlock of standing vehicles, which the deadlock count (missions under way
that never end) does not see. Modes:

- ``none``: the plain route timed at the profile's speeds, no reservations;
- ``mutex``: one vehicle per corridor at a time, both directions: a vehicle waits at the last pose
  before its footprint touches a corridor zone's rectangle until no other vehicle holds any
  corridor that stretch touches, holds them all until its footprint has left (``corridor_runs``);
  nothing else is coordinated (vehicles may still meet in machine areas and at stations);
- ``reserved``: ``corridor.core.traffic.schedule`` against an in-memory window table, the route's
  windows granted before it departs. A blocked request tries the next free sites of its draw
  (up to ``CANDIDATES``), then retries when what blocked it is released: at the blocking window's
  end, or when the vehicle standing in the way departs (at the latest ``RETRY_S`` later).

With delays, a vehicle pauses a random 0-``MAX_DELAY_S`` s at a random point of a mission (with
probability ``DELAY_P``); reserved vehicles are then re-timed: the late vehicle's windows after
the pause move by its length, and every vehicle whose windows that meets pauses as well (until no
window meets another), the bench's model of "re-time and notify".
"""

from __future__ import annotations

import heapq
import math
import random
import time
from dataclasses import dataclass, field

import numpy as np

from .spacetime_check import TimedTrack, poses_at
from .traffic_routes import Route, RouteBook

DWELL_S = 1.0
RETRY_S = 5.0
#: Free sites of its draw a vehicle tries per attempt.
CANDIDATES = 3
DELAY_P = 0.5
MAX_DELAY_S = 5.0
MODES = ("none", "mutex", "reserved")
#: After the run, missions under way get this long (s, the default traffic horizon) to end;
#: a vehicle still short of its goal then is a deadlock.
DRAIN_S = 600.0
#: A vehicle wanting a mission that none was granted for this long (s, simulated) is gridlocked.
GRIDLOCK_S = 600.0


@dataclass
class Car:
    """One simulated vehicle."""

    name: str
    site: int
    dest: int | None = None
    ready_at: float = 0.0  # when the current mission was wanted
    wake_at: float = math.inf
    route: Route | None = None
    t: np.ndarray | None = None  # the current mission's timeline
    poses: np.ndarray | None = None
    tracks: list[TimedTrack] = field(default_factory=list)
    steps: list = field(default_factory=list)  # mutex: remaining steps
    holding: tuple[str, ...] = ()
    delay: tuple[float, float] | None = None  # (at, seconds) of a pending pause
    rng: random.Random = field(default_factory=random.Random)  # its own mission draws
    order: list[int] = field(default_factory=list)  # the current mission's site order
    retry_at: float = math.inf  # the pending "ready" event that counts


@dataclass
class Outcome:
    """What one mode's run measured."""

    mode: str
    missions: int = 0
    delays: list[float] = field(default_factory=list)
    latency_ms: list[float] = field(default_factory=list)
    blocked: int = 0
    retimed: int = 0
    deadlocks: int = 0
    #: Vehicles that wanted a mission and got none for more than ``GRIDLOCK_S`` within the run.
    gridlocked: int = 0
    #: The longest wait (s) of a vehicle for a mission to be granted, within the run.
    longest_idle_s: float = 0.0
    #: The longest stretch (s) of the run in which no mission ended fleet-wide.
    longest_gap_s: float = 0.0
    tracks: list[TimedTrack] = field(default_factory=list)
    sim_s: float = 0.0
    wall_s: float = 0.0


def insert_pause(t: np.ndarray, poses: np.ndarray, at: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """The timeline with a stand of ``seconds`` at time ``at`` (everything later moves by it)."""
    later = t > at
    moved = np.where(later, t + seconds, t)
    if not (t[0] <= at < t[-1]):
        return moved, poses
    here = poses_at(t, poses[:, :3], np.array([at]))[0]
    row = np.concatenate([here, poses[np.argmax(later), 3:]])
    k = int(np.argmax(later))
    return (np.concatenate([moved[:k], [at, at + seconds], moved[k:]]),
            np.concatenate([poses[:k], [row, row], poses[k:]]))


class Simulation:
    """The event loop shared by the modes; subclasses plan missions (``depart``) and steps."""

    mode = "none"

    def __init__(self, book: RouteBook, vehicles: int, seconds: float, seed: int, delays: bool,
                 drain: float = DRAIN_S, starts: list[int] | None = None):
        """``starts``: the vehicles' start sites (default: a seeded shuffle of the sites)."""
        self.book = book
        self.delay_rng = random.Random(seed + 1)
        self.seconds = seconds
        self.delays = delays
        self.drain = drain
        order = list(range(len(book.sites)))
        random.Random(seed).shuffle(order)
        order = list(starts) if starts is not None else order
        self.cars = [Car(f"v{i:02d}", order[i], rng=random.Random(seed * 1000 + i)) for i in range(vehicles)]
        self.out = Outcome(self.mode)
        self._events: list[tuple[float, int, int, str]] = []
        self._seq = 0
        self._gridlocked: set[str] = set()
        self._last_end = 0.0  # when the last mission ended (for the fleet-wide gap)
        for car in self.cars:
            pose = np.array([[*book.sites[car.site].pose, 1.0]])
            car.tracks.append(TimedTrack(car.name, pose, np.array([0.0])))

    def push(self, at: float, car: Car, kind: str) -> None:
        self._seq += 1
        heapq.heappush(self._events, (at, self._seq, self.cars.index(car), kind))

    def run(self) -> Outcome:
        wall = time.perf_counter()
        self.setup()
        for i, car in enumerate(self.cars):
            car.ready_at = 0.01 * i
            self.want(car, car.ready_at)
        while self._events and self._events[0][0] <= self.seconds + self.drain:
            at, _, index, kind = heapq.heappop(self._events)
            car = self.cars[index]
            if kind == "ready" and (at > self.seconds or at != car.retry_at or car.dest is not None):
                continue  # no new missions after the run (the drain only lets missions under way end), stale
            if kind == "ready":
                car.retry_at = math.inf
                self.start(car, at)
            elif kind == "wake" and at == car.wake_at:
                self.wake(car, at)
            elif kind == "delay" and car.delay is not None and at == car.delay[0]:
                self.pause(car, at, car.delay[1])
        for car in self.cars:
            if car.t is not None:
                car.tracks.append(TimedTrack(car.name, car.poses, car.t))
            if car.dest is None and car.ready_at < self.seconds:  # still waiting for a mission at the end
                self.idle(car, self.seconds)
            if car.dest is not None:  # its goal not reached within the drain after the run
                self.out.deadlocks += 1
            self.out.tracks += car.tracks
        self.out.gridlocked = len(self._gridlocked)
        self.out.longest_gap_s = max(self.out.longest_gap_s, self.seconds - self._last_end)
        self.out.sim_s = self.seconds
        self.out.wall_s = time.perf_counter() - wall
        return self.out

    def setup(self) -> None:
        """Before the first event."""

    def free_sites(self, car: Car) -> list[int]:
        """The free sites in the order of the car's current draw."""
        taken = {c.site for c in self.cars if c.dest is None} | {c.dest for c in self.cars if c.dest is not None}
        return [s for s in car.order if s not in taken and s != car.site]

    def want(self, car: Car, at: float) -> None:
        """The car wants its next mission at ``at``: one draw of its site order."""
        car.order = list(range(len(self.book.sites)))
        car.rng.shuffle(car.order)
        car.retry_at = math.inf
        self.retry(car, at)

    def retry(self, car: Car, at: float) -> None:
        """(Re)try the car's wanted mission at ``at`` (an earlier pending try stays; none while it drives)."""
        if car.dest is None and at < car.retry_at:
            car.retry_at = at
            self.push(at, car, "ready")

    def start(self, car: Car, now: float) -> None:
        """The car wants a new mission: try the first ``CANDIDATES`` free sites of its draw, else retry."""
        for dest in self.candidates(car):
            route = self.book.route(car.site, dest)
            if route is not None and self.depart(car, dest, route, now):
                self.idle(car, now)
                return
        self.retry(car, self.retry_time(car, now))

    def candidates(self, car: Car) -> list[int]:
        """The sites one attempt of the car tries: the first ``CANDIDATES`` free sites of its draw."""
        return self.free_sites(car)[:CANDIDATES]

    def idle(self, car: Car, now: float) -> None:
        """The car waited from ``ready_at`` to ``now`` for a mission: gridlocked past ``GRIDLOCK_S``."""
        waited = min(now, self.seconds) - car.ready_at
        self.out.longest_idle_s = max(self.out.longest_idle_s, waited)
        if waited > GRIDLOCK_S:
            self._gridlocked.add(car.name)

    def retry_time(self, car: Car, now: float) -> float:
        """When a car none of whose candidates departed tries again."""
        return now + RETRY_S

    def begin(self, car: Car, dest: int, route: Route, t: np.ndarray, poses: np.ndarray) -> None:
        """Record a departing mission's timeline and draw its pause (with delays)."""
        car.dest, car.route, car.t, car.poses = dest, route, t, poses
        car.delay = None
        if self.delays and self.delay_rng.random() < DELAY_P:
            self.plan_pause(car, self.delay_rng.random(), self.delay_rng.uniform(0.0, MAX_DELAY_S))

    def plan_pause(self, car: Car, fraction: float, seconds: float) -> None:
        """Pause at ``fraction`` of the mission's timeline."""
        at = float(car.t[0] + fraction * (car.t[-1] - car.t[0]))
        car.delay = (at, seconds)
        self.push(at, car, "delay")

    def arrive(self, car: Car, now: float) -> None:
        car.tracks.append(TimedTrack(car.name, car.poses, car.t))
        if now <= self.seconds:
            self.out.longest_gap_s = max(self.out.longest_gap_s, now - self._last_end)
            self._last_end = now
        self.out.missions += now <= self.seconds
        self.out.delays.append(now - car.ready_at - car.route.duration)
        car.site, car.dest, car.route, car.t, car.poses, car.delay = car.dest, None, None, None, None, None
        car.wake_at = math.inf
        car.ready_at = now + DWELL_S
        self.want(car, car.ready_at)

    def depart(self, car: Car, dest: int, route: Route, now: float) -> bool:
        t0 = time.perf_counter()
        self.begin(car, dest, route, now + route.tau, route.poses)
        self.out.latency_ms.append((time.perf_counter() - t0) * 1000.0)
        car.wake_at = float(car.t[-1])
        self.push(car.wake_at, car, "wake")
        return True

    def wake(self, car: Car, now: float) -> None:
        self.arrive(car, now)

    def pause(self, car: Car, at: float, seconds: float) -> None:
        """A late vehicle: its own timeline stands ``seconds`` at ``at``."""
        self.shift(car, at, seconds)
        car.delay = None

    def shift(self, car: Car, at: float, seconds: float) -> None:
        car.t, car.poses = insert_pause(car.t, car.poses, at, seconds)
        if car.wake_at > at and math.isfinite(car.wake_at):
            car.wake_at += seconds
            self.push(car.wake_at, car, "wake")


class MutexSimulation(Simulation):
    """One vehicle per corridor zone at a time."""

    mode = "mutex"

    def setup(self) -> None:
        self.holder: dict[str, str] = {}
        self.waiting: list[Car] = []

    def depart(self, car: Car, dest: int, route: Route, now: float) -> bool:
        steps: list[tuple] = []
        previous = 0
        for first, last, zones in route.corridor_runs:
            steps += [("drive", previous, first), ("acquire", zones), ("drive", first, last), ("release", zones)]
            previous = last
        steps.append(("drive", previous, len(route.poses) - 1))
        self.begin(car, dest, route, np.array([now]), route.poses[:1])
        car.steps = steps
        self.advance(car, now)
        return True

    def advance(self, car: Car, now: float) -> None:
        """Run the car's steps from ``now`` until it drives, waits for a corridor or arrives."""
        route = car.route
        while car.steps:
            step = car.steps[0]
            if step[0] == "acquire":
                if any(self.holder.get(z, car.name) != car.name for z in step[1]):
                    if car not in self.waiting:
                        self.waiting.append(car)
                    return
                for z in step[1]:
                    self.holder[z] = car.name
                if car in self.waiting:
                    self.waiting.remove(car)
                self._stand_until(car, now)
                car.steps.pop(0)
            elif step[0] == "release":
                car.steps.pop(0)
                for z in step[1]:
                    self.holder.pop(z, None)
                for other in list(self.waiting):
                    self.advance(other, now)
            else:
                _, a, b = car.steps.pop(0)
                if b <= a:
                    continue
                t = now + route.tau[a : b + 1] - route.tau[a]
                poses = route.poses[a : b + 1]
                if car.delay is not None and a <= car.delay[0] < b:
                    t, poses = insert_pause(t, poses, float(t[int(car.delay[0]) - a]), car.delay[1])
                    car.delay = None
                car.t = np.concatenate([car.t, t[1:]])
                car.poses = np.concatenate([car.poses, poses[1:]])
                car.wake_at = float(car.t[-1])
                self.push(car.wake_at, car, "wake")
                return
        self.arrive(car, now)

    def _stand_until(self, car: Car, now: float) -> None:
        if now > car.t[-1]:
            car.t = np.concatenate([car.t, [now]])
            car.poses = np.concatenate([car.poses, car.poses[-1:]])

    def wake(self, car: Car, now: float) -> None:
        self.advance(car, now)

    def pause(self, car: Car, at: float, seconds: float) -> None:
        """Mutex delays are applied when the drive step holding them is timed (``advance``)."""

    def plan_pause(self, car: Car, fraction: float, seconds: float) -> None:
        """Pause at the pose ``fraction`` of the free-running trip reaches (timed in ``advance``)."""
        index = int(np.searchsorted(car.route.tau, fraction * car.route.duration))
        car.delay = (float(index), seconds)
