"""``corridor warm``: compile every numba kernel into the numba cache (``NUMBA_CACHE_DIR``), so the
next ``corridor serve``/``plan`` loads them in about a second instead of compiling them.

It loads the plant (the map kernels), then plans between the plant's first two stations (or
``--from``/``--to``) with each algorithm and once with a request obstacle (the search,
Reeds-Shepp, collision and heuristic kernels of every code path), building each reply as the
service does, and warms the traffic scheduler's cell kernels. On an empty cache a helper
process compiles the search kernel meanwhile, as for ``serve`` (``service/precompile.py``). A
first search compiles outside its time limit; a plan that still times out is tried again (up to
three times). Exit 0 when every plan ran."""

from __future__ import annotations

import argparse
import logging
import os
import sys
import time

from corridor.schemas.wire import ALGORITHMS

TRIES = 3


def _steps(plant: object, obstacle: dict) -> list[tuple[str, str, list]]:
    """(label, algorithm, obstacles) of every warm-up plan on ``plant``: each algorithm, then one with
    the obstacle and, for a circle, one with a square polygon of the same size in its place (the
    polygon kernels are also what applying a fleet state runs)."""
    algorithms = list(ALGORITHMS) if plant.has_zones else ["hybrid_astar"]  # type: ignore[attr-defined]
    steps = [(a, a, []) for a in algorithms] + [(f"{algorithms[0]} + obstacle", algorithms[0], [obstacle])]
    if obstacle.get("type") == "circle" and {"x", "y", "radius"} <= set(obstacle):
        x, y, r = obstacle["x"], obstacle["y"], obstacle["radius"]
        square = {"type": "polygon", "points": [[x - r, y - r], [x + r, y - r], [x + r, y + r], [x - r, y + r]]}
        steps.append((f"{algorithms[0]} + polygon obstacle", algorithms[0], [square]))
    return steps


def _obstacle(given: list[dict] | None, plant: object, start: str, goal: str) -> dict:
    """The first ``--obstacle`` (X,Y,R or wire JSON), else a 0.3 m circle half-way between the stations."""
    if given:
        return given[0]
    a, b = plant.stations[start].pose, plant.stations[goal].pose  # type: ignore[attr-defined]
    return {"type": "circle", "x": (a[0] + b[0]) / 2, "y": (a[1] + b[1]) / 2, "radius": 0.3}


def _require_stations(plant: object, chosen: dict[str, str]) -> None:
    """UnknownStationError for a ``--from``/``--to`` the plant does not define."""
    from corridor.core.errors import UnknownStationError

    known = list(plant.stations)  # type: ignore[attr-defined]
    for flag, station in chosen.items():
        if station not in known:
            raise UnknownStationError(flag, station, f"unknown station; known: {', '.join(known)}")


def run_warm(args: argparse.Namespace) -> int:
    """Load the plant and run every warm-up plan, logging each compiled kernel to stderr."""
    began = time.perf_counter()
    handler = logging.StreamHandler(sys.stderr)
    from corridor.service.log_format import TextFormatter

    handler.setFormatter(TextFormatter())
    log = logging.getLogger("corridor.warm")
    log.handlers[:] = [handler]
    log.setLevel(logging.WARNING if args.quiet else logging.INFO)
    log.propagate = False
    cache = os.environ.get("NUMBA_CACHE_DIR") or "next to the installed sources (__pycache__)"
    log.info("warming numba kernels into %s", cache)

    from corridor.core.planners import plan_route, route_request
    from corridor.service import precompile
    from corridor.service.commands.plan import load_plant_arg
    from corridor.service.progress import progress_steps
    from corridor.service.replies import reply_from_route
    from corridor.service.startup_log import compile_log, summary

    with compile_log(log) as compiled:
        log.info("loading the plant")
        with precompile.split_compile(log):  # an empty cache: a helper compiles the search kernel meanwhile
            plant = load_plant_arg(args)
        ids = list(plant.stations)
        if len(ids) < 2:
            log.warning("plant %s has fewer than two stations: only the map kernels were compiled", plant.name)
            return 0
        start, goal = str(args.start or ids[0]), str(args.goal or ids[1])
        _require_stations(plant, {"from": start, "to": goal})
        failed = []
        steps = _steps(plant, _obstacle(args.obstacles, plant, start, goal))
        shown = not (args.no_progress or args.quiet)
        for number, (label, algorithm, obstacles) in enumerate(
            progress_steps(steps, desc="warm", unit="plan", enabled=shown, loggers=[log]), 1
        ):
            log.info("[%d/%d] plan %s -> %s with %s", number, len(steps), start, goal, label)
            for attempt in range(1, TRIES + 1):
                result = plan_route(plant, route_request(start, goal, algorithm, obstacles=obstacles))
                reply_from_route(result, plant)  # the reply's metrics (clearance) as the service builds them
                status = getattr(result.status, "value", str(result.status))
                if status != "timeout":
                    break
                log.info("  %s timed out while compiling (try %d of %d)", label, attempt, TRIES)
            else:
                failed.append(label)
        precompile.complete_field_kernels()  # prepared fixed goals complete their fields at once
        from corridor.core.traffic.schedule import warm as warm_traffic

        warm_traffic()  # the traffic scheduler's cell kernels (reserved plans; serve's warm-up loads them)
    log.info(summary(compiled, time.perf_counter() - began, "warm"))
    if failed:
        print(f"error: timeout: warm-up plans timed out {TRIES} times: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``warm``."""
    from corridor.service.commands.plan import add_plant_arguments

    from .flags import add_obstacle_arguments
    from .parsers import add_command

    p = add_command(
        sub,
        "warm",
        "compile every numba kernel into the numba cache (NUMBA_CACHE_DIR) ahead of serve/plan",
        "Compile every numba kernel into the numba cache (NUMBA_CACHE_DIR), so that the next 'corridor serve'\n"
        "or 'corridor plan' loads them in about a second instead of compiling them. It loads the plant, then\n"
        "plans between its first two stations (or --from/--to) with each algorithm and once with a request\n"
        "obstacle. A plan that times out while compiling is tried again (up to three times). Exit status 0\n"
        "when every plan ran.",
        ["corridor warm", "NUMBA_CACHE_DIR=/var/cache/corridor corridor warm --plant plant.yaml --quiet",
         "corridor warm --from 13 --to 19 --obstacle 40,39,0.3"],
    )
    add_plant_arguments(p)
    p.add_argument("--from", dest="start", default=None, metavar="TARGET",
                   help="start station of the plans (default: the first)")
    p.add_argument("--to", dest="goal", default=None, metavar="TARGET",
                   help="goal station of the plans (default: the second)")
    add_obstacle_arguments(
        p, help="the request obstacle, X,Y,R or wire JSON (default: a 0.3 m circle half-way between; the first counts)"
    )
    p.add_argument("--quiet", action="store_true", help="log only warnings")
    from corridor.service.progress import add_progress_argument

    add_progress_argument(p)
    p.set_defaults(func=run_warm)
