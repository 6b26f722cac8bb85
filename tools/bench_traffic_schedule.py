"""Latency of the traffic scheduler (``corridor.core.traffic.schedule``) on the warehouse plant:
``python -m corridor.tools.bench_traffic_schedule [--quick]``.

``--vehicles`` N random station-to-station missions (seeded; roadmap paths) depart every
``--spacing`` s; the first N - 1 are scheduled and granted one after the other into the tools'
in-memory window index (``traffic_windows.WindowTable``), each one's goal stand ending
``--dwell`` s after its arrival (as if its next plan left then, so later goals are not held for
ever); a mission that cannot be scheduled (another plan drives through its start: the bench's
vehicles stand nowhere before they depart) is redrawn. Then the N-th mission is scheduled
``--repeats`` times against the N - 1 granted plans (nothing granted): p50 / p99 of that
latency, with the number of windows it was checked against. The scheduler alone is timed (no
planning, no store I/O); the thread's CPU time is printed beside the wall time, and the load
average, since a shared machine stretches the wall time.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from corridor.core.planners import plan_route, route_request
from corridor.core.plant import load_plant, shipped_plant_path
from corridor.core.traffic.cells import CellGrid
from corridor.core.traffic.schedule import Blocked, TrafficSettings, schedule
from corridor.core.traffic.timeline import path_parts
from corridor.core.traffic.windows import Window

from .traffic_windows import WindowTable


class _Legs(dict):
    def get(self, key):  # type: ignore[override]
        return dict.get(self, key)

    def put(self, key, value) -> None:
        self[key] = value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m corridor.tools.bench_traffic_schedule", description=__doc__)
    parser.add_argument("--vehicles", type=int, default=60)
    parser.add_argument("--spacing", type=float, default=5.0, help="s between departures")
    parser.add_argument("--dwell", type=float, default=10.0, help="s a vehicle stands at its goal")
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument("--seed", type=int, default=25)
    parser.add_argument("--quick", action="store_true", help="30 repeats")
    args = parser.parse_args(argv)
    repeats = 30 if args.quick else args.repeats
    plant = load_plant(shipped_plant_path("warehouse"))
    profile = plant.profile(None)
    settings = TrafficSettings()
    grid = CellGrid.of_plant(plant, settings.cell)
    rng = np.random.default_rng(args.seed)
    ids = sorted(plant.stations)
    legs = _Legs()

    def mission() -> tuple:
        while True:
            a, b = rng.choice(ids, 2, replace=False).tolist()
            result = plan_route(plant, route_request(a, b, "roadmap"), leg_cache=legs)
            if result.ok:
                return a, b, result.path, path_parts(result.path, profile.speeds)

    index = WindowTable()
    t0 = 1_800_000_000.0
    redrawn = 0
    began = time.perf_counter()
    for i in range(args.vehicles):  # each vehicle's mission redrawn until it can be scheduled
        vehicle, depart = f"v{i}", t0 + i * args.spacing
        while True:
            a, b, path, parts = mission()
            try:
                timed = schedule(grid, profile, path.poses, parts, depart, vehicle, index.lookup_for(vehicle),
                                 settings, vehicle)
                break
            except Blocked:  # another plan drives through its start (the bench's vehicles stand nowhere before)
                redrawn += 1
        if i < args.vehicles - 1:  # its goal stand ends --dwell s after arrival
            until = timed.arrive_at + args.dwell
            index.grant(vehicle, [Window(w.vehicle, w.resource, w.start, max(until, w.start), w.plan_id)
                                  if math.isinf(w.end) else w for w in timed.windows], depart)
    print(f"planned and scheduled {args.vehicles} missions in {time.perf_counter() - began:.1f} s "
          f"(seed {args.seed}, {redrawn} redrawn because blocked at their start)")
    lookup = index.lookup_for(vehicle)
    times, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.thread_time()
        timed = schedule(grid, profile, path.poses, parts, depart, vehicle, lookup, settings, vehicle)
        times.append((time.perf_counter() - start) * 1000.0)
        cpu.append((time.thread_time() - start_cpu) * 1000.0)
    windows = index.count()
    times.sort()
    p99 = times[min(len(times) - 1, math.ceil(0.99 * len(times)) - 1)]
    print(f"{args.vehicles - 1} granted plans, {windows} windows")
    print(f"vehicle {args.vehicles} ({a} -> {b}, {len(path.poses)} poses, {path.length:.1f} m, "
          f"{len(timed.waits)} waits, {sum(w.duration for w in timed.waits):.1f} s waiting): "
          f"schedule p50 {statistics.median(times):.2f} ms, p99 {p99:.2f} ms over {repeats} runs "
          f"(CPU time p50 {statistics.median(cpu):.2f} ms; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
