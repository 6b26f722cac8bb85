"""``corridor bench core|service|soak|deadlines|fleet|draft|startup``: benchmarks that print their markdown (``core``,
``service`` and ``soak`` update that section of ``--output FILE`` or ``$CORRIDOR_BENCH_REPORT``
when given); ``deadlines`` prints how late ``timeout`` replies come under load; ``startup`` times
``corridor serve`` from spawn to its first answered plan with an empty and a filled numba cache."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from .argtypes import counts, positive_int, seconds, seed
from .files import require_report_file
from .parsers import add_actions, add_command


def _with_progress(args: argparse.Namespace) -> argparse.Namespace:
    """Hand the benchmark the shared progress bar (``args.progress``): corridor.tools may not
    import the service, so the command injects it."""
    from corridor.service.progress import progress_factory

    args.progress = progress_factory(enabled=not args.no_progress)
    return args


def _run_core(args: argparse.Namespace) -> int:
    stall = args.stall_expansions
    if stall is not None and (not args.hard or stall < 0):
        print(f"error: --stall-expansions={stall}: needs --hard and a count >= 0", file=sys.stderr)
        return 2
    if args.hard:
        from corridor.tools.bench_hard import run_hard_bench

        return run_hard_bench(_with_progress(args))
    from corridor.tools.bench_core import run_core_bench

    return run_core_bench(_with_progress(args))


def _run_service(args: argparse.Namespace) -> int:
    if args.requests == "pose-station":
        from corridor.tools.bench_pose_station import run_pose_station_bench

        return run_pose_station_bench(_with_progress(args))
    if args.uncached:
        from corridor.tools.bench_uncached import run_uncached_bench

        return run_uncached_bench(_with_progress(args))
    from corridor.tools.bench_service import run_service_bench

    return run_service_bench(_with_progress(args))


def _run_soak(args: argparse.Namespace) -> int:
    from corridor.tools.bench_soak import run_soak_bench

    return run_soak_bench(_with_progress(args))


def _run_deadlines(args: argparse.Namespace) -> int:
    from corridor.tools.bench_deadlines import run_deadline_bench

    return run_deadline_bench(_with_progress(args))


def _run_fleet(args: argparse.Namespace) -> int:
    from corridor.tools.bench_fleet import run_fleet_bench

    return run_fleet_bench(args)


def _run_draft(args: argparse.Namespace) -> int:
    from corridor.tools.bench_draft import run_draft_bench

    return run_draft_bench(args)


def _run_traffic(args: argparse.Namespace) -> int:
    if args.service:
        from corridor.tools.bench_traffic_service import run_traffic_service_bench

        return run_traffic_service_bench(args)
    from corridor.tools.bench_traffic import run_traffic_bench

    return run_traffic_bench(args)


def _run_startup(args: argparse.Namespace) -> int:
    from corridor.core.errors import InputError
    from corridor.tools.startup_probe import run_startup_bench

    if args.runs < 1:  # the probe declares --runs itself
        raise InputError("runs", args.runs, "must be a whole number >= 1")
    return run_startup_bench(_with_progress(args))


def _kind(
    kinds: argparse._SubParsersAction,
    name: str,
    func: Callable[[argparse.Namespace], int],
    help: str,  # noqa: A002 - argparse's own name
    quick: str | None = None,
    output: bool = True,
    progress: bool = True,
) -> argparse.ArgumentParser:
    """Add benchmark ``name`` running ``func``, with ``--quick`` (helped by ``quick``), the report
    flags ``--output``/``--no-write`` and ``--no-progress`` when asked for."""
    from corridor.service.progress import add_progress_argument
    from corridor.tools.benchmark_report import add_output_arguments

    description = help[:1].upper() + help[1:] + "; it prints a markdown table."
    examples = [f"corridor bench {name}" + (" --quick" if quick is not None else "")]
    if output:
        description += (
            "\nWith --output FILE (or $CORRIDOR_BENCH_REPORT) its section of that markdown report is updated."
        )
        examples.append(f"corridor bench {name} --output docs/benchmarks.md")
    p = add_command(kinds, name, help, description, examples)
    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)
    if output:
        add_output_arguments(p)
    if progress:
        add_progress_argument(p)
    p.set_defaults(func=_checked(func))
    return p


def _checked(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """``func`` after checking the report it will update, up front rather than after the benchmark."""

    def run(args: argparse.Namespace) -> int:
        require_report_file(args)
        return func(args)

    return run


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``bench`` with its ``core``, ``service``, ``soak``, ``deadlines``, ``fleet``, ``draft``,
    ``traffic`` and ``startup`` subcommands."""
    from corridor.service.progress import add_progress_argument
    from corridor.tools.benchmark_report import add_output_arguments
    from corridor.tools.startup_probe import add_arguments

    kinds = add_actions(
        sub, "bench", "run a benchmark; --output FILE records it in a markdown report", "bench_kind", metavar="KIND",
        description="Run one benchmark and print its markdown; core, service, soak, draft and startup update their\n"
        "section of --output FILE (or $CORRIDOR_BENCH_REPORT) when given (docs/benchmarks.md).",
        examples=["corridor bench core --quick", "corridor bench startup --clone --output docs/benchmarks.md"],
    )
    core = _kind(kinds, "core", _run_core, "Hybrid A* on generated and public maps", "fewer queries (for smoke tests)")
    core.add_argument("--maps-dir", default=None, help="folder of public maps (default ../shared/maps)")
    core.add_argument("--peer", choices=["ompl", "native", "both"], default=None,
                      help="also run OMPL RRTConnect on every set's queries: ompl = pip bindings (dev extra "
                      "ompl), native = C++ against Debian's libompl-dev, both = the two rows")
    core.add_argument("--peer-budget", type=seconds, default=10.0, help="seconds per OMPL query (default 10)")
    core.add_argument("--hard", action="store_true",
                      help="only the hard goals (maps/hard_goals.json: poses against walls and station fronts, "
                      "headings against the lane) on both shipped plants, every algorithm: solved / p50 / p95")
    core.add_argument("--stall-expansions", type=int, default=None, metavar="N",
                      help="with --hard: the planners' stall_expansions (0: no stall fallback, as before it existed)")
    service = _kind(kinds, "service", _run_service, "Zenoh round trip, cache hits, cold plans, throughput",
                    "fewer queries (for smoke tests)")
    service.add_argument("--round-trips", type=positive_int, default=None,
                         help="round trips per latency row (default 3000)")
    service.add_argument("--seconds", type=seconds, default=None, help="seconds per throughput row (default 4)")
    service.add_argument("--uncached", action="store_true",
                         help="instead: per-phase medians of uncached plans on both shipped plants (issue 23)")
    service.add_argument("--requests", choices=["pose-station"], default=None,
                         help="instead: pose-station = random free poses (machine areas, lanes, junctions) to "
                         "random stations on both shipped plants, per algorithm p50/p95/max and cusps")
    service.add_argument("--pose-requests", type=positive_int, default=None,
                         help="requests per plant of --requests pose-station (default 60, --quick 12)")
    soak = _kind(kinds, "soak", _run_soak, "memory under distinct goals; replies and deadlines under 1-128 clients",
                 "200 goals, 1 and 8 clients for 3 s")
    soak.add_argument("--goals", type=positive_int, default=None,
                      help="distinct goal poses of the memory phase (default 5000)")
    soak.add_argument("--seconds", type=seconds, default=None, help="seconds per client count (default 60)")
    soak.add_argument("--clients", type=counts, default=None, help="comma-separated client counts (default 1,8,32,128)")
    soak.add_argument("--seed", type=seed, default=7, help="seed of the goal poses and traffic")
    deadlines = _kind(kinds, "deadlines", _run_deadlines, "lateness of 'timeout' replies with N concurrent clients",
                      output=False)
    deadlines.add_argument("--clients", type=counts, default="1,8,32,128", help="comma-separated client counts")
    deadlines.add_argument("--seconds", type=seconds, default=20.0, help="seconds per client count")
    fleet = _kind(kinds, "fleet", _run_fleet, "1-3 instances behind a Zenoh router: scale, kill one, fleet state",
                  "4 s phases (for smoke tests)", progress=False)
    fleet.add_argument("--seconds", type=seconds, default=None, help="seconds per phase (default 20)")
    fleet.add_argument("--vehicles", type=positive_int, default=50, help="simulated vehicles (default 50)")
    fleet.add_argument("--block", default="C3", metavar="ZONE", help="the corridor the state phase blocks (default C3)")
    fleet.add_argument("--seed", type=seed, default=13, help="seed of the missions")
    draft = _kind(kinds, "draft", _run_draft,
                  "draft plants from the public maps; roadmap vs hybrid_astar on pose pairs", progress=False)
    draft.add_argument("--maps-dir", default=None, help="folder of public maps (default ../shared/maps)")
    draft.add_argument("--pairs", type=positive_int, default=60, help="pose pairs per map (default 60)")
    draft.add_argument("--repeats", type=positive_int, default=3, help="timed plans per pair and algorithm; a pair's "
                       "time is their median (default 3)")
    draft.add_argument("--seed", type=seed, default=2026, help="seed of the first map's pairs (+1 per map)")
    draft.add_argument("--only", default=None, help="only maps whose name contains this text")
    draft.add_argument("--print-pairs", action="store_true", help="print every pose pair")
    traffic = _kind(kinds, "traffic", _run_traffic, "a simulated fleet in simulated time: reservations vs none vs "
                    "a corridor mutex (issue 25)", progress=False)
    traffic.add_argument("--vehicles", type=counts, default="10,30,60", metavar="LIST",
                         help="comma-separated fleet sizes (default 10,30,60)")
    traffic.add_argument("--plant", action="append", default=None, metavar="FILE",
                         help="a plant file, or default / warehouse for the shipped plants; repeatable "
                         "(default: warehouse and default)")
    traffic.add_argument("--minutes", type=seconds, default=30.0, help="simulated minutes per run (default 30)")
    traffic.add_argument("--delays", action="store_true", help="half the missions pause a random 0-5 s once")
    traffic.add_argument("--seed", type=seed, default=7, help="seed of the sites and missions (default 7)")
    traffic.add_argument("--json", action="store_true", help="print the results as JSON instead of markdown")
    traffic.add_argument("--service", action="store_true", help="reserved-plan latency through a real corridor serve: "
                         "each mission asked reserved and unreserved over Zenoh (default plant unless --plant)")
    traffic.add_argument("--missions", type=positive_int, default=300,
                         help="with --service: missions (reserved requests) per fleet size (default 300)")
    traffic.add_argument("--policy", default="random,dispatch", metavar="LIST",
                         help="with --service: comma-separated mission policies, one row each: random (a blocked "
                         "vehicle tries another free site later), dispatch (the standing vehicle a blocked request "
                         "names is sent on first; the same goal asked again later) (default random,dispatch)")
    startup = add_command(
        kinds, "startup", "serve start-up to the first answered plan, cold and warm numba cache",
        "Time 'corridor serve' from spawn to its first answered plan, with an empty and with a filled numba\n"
        "cache (--clone: from a fresh git clone of this checkout).",
        ["corridor bench startup --runs 1", "corridor bench startup --clone --output docs/benchmarks.md"],
    )
    add_arguments(startup)
    add_output_arguments(startup)
    add_progress_argument(startup)
    startup.set_defaults(func=_checked(_run_startup))
