"""``corridor bench core|service|soak|deadlines|fleet|draft|startup``: benchmarks that print their markdown (``core``,
``service`` and ``soak`` update that section of ``--output FILE`` or ``$CORRIDOR_BENCH_REPORT``
when given); ``deadlines`` prints how late ``timeout`` replies come under load; ``startup`` times
``corridor serve`` from spawn to its first answered plan with an empty and a filled numba cache."""

from __future__ import annotations

import argparse


def _with_progress(args: argparse.Namespace) -> argparse.Namespace:
    """Hand the benchmark the shared progress bar (``args.progress``): corridor.tools may not
    import the service, so the command injects it."""
    from corridor.service.progress import progress_factory

    args.progress = progress_factory(enabled=not args.no_progress)
    return args


def _run_core(args: argparse.Namespace) -> int:
    from corridor.tools.bench_core import run_core_bench

    return run_core_bench(_with_progress(args))


def _run_service(args: argparse.Namespace) -> int:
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


def _run_startup(args: argparse.Namespace) -> int:
    from corridor.tools.startup_probe import run_startup_bench

    return run_startup_bench(_with_progress(args))


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``bench`` with its ``core`` and ``service`` subcommands."""
    from corridor.service.progress import add_progress_argument
    from corridor.tools.benchmark_report import add_output_arguments

    bench = sub.add_parser("bench", help="run a benchmark; --output FILE records it in a markdown report")
    kinds = bench.add_subparsers(dest="bench_kind", metavar="KIND")
    kinds.required = True
    core = kinds.add_parser("core", help="Hybrid A* on generated and public maps")
    core.add_argument("--quick", action="store_true", help="fewer queries (for smoke tests)")
    add_output_arguments(core)
    core.add_argument("--maps-dir", default=None, help="folder of public maps (default ../shared/maps)")
    core.add_argument("--peer", choices=["ompl"], default=None,
                      help="also run OMPL RRTConnect on the narrow sets' queries (dev extra ompl)")
    core.add_argument("--peer-budget", type=float, default=10.0, help="seconds per OMPL query (default 10)")
    add_progress_argument(core)
    core.set_defaults(func=_run_core)
    service = kinds.add_parser("service", help="Zenoh round trip, cache hits, cold plans, throughput")
    service.add_argument("--quick", action="store_true", help="fewer queries (for smoke tests)")
    add_output_arguments(service)
    service.add_argument("--round-trips", type=int, default=None, help="round trips per latency row (default 3000)")
    service.add_argument("--seconds", type=float, default=None, help="seconds per throughput row (default 4)")
    add_progress_argument(service)
    service.set_defaults(func=_run_service)
    soak = kinds.add_parser("soak", help="memory under distinct goals; replies and deadlines under 1-128 clients")
    soak.add_argument("--quick", action="store_true", help="200 goals, 1 and 8 clients for 3 s")
    add_output_arguments(soak)
    soak.add_argument("--goals", type=int, default=None, help="distinct goal poses of the memory phase (default 5000)")
    soak.add_argument("--seconds", type=float, default=None, help="seconds per client count (default 60)")
    soak.add_argument("--clients", default=None, help="comma-separated client counts (default 1,8,32,128)")
    soak.add_argument("--seed", type=int, default=7, help="seed of the goal poses and traffic")
    add_progress_argument(soak)
    soak.set_defaults(func=_run_soak)
    deadlines = kinds.add_parser("deadlines", help="lateness of 'timeout' replies with N concurrent clients")
    deadlines.add_argument("--clients", default="1,8,32,128", help="comma-separated client counts")
    deadlines.add_argument("--seconds", type=float, default=20.0, help="seconds per client count")
    add_progress_argument(deadlines)
    deadlines.set_defaults(func=_run_deadlines)
    fleet = kinds.add_parser("fleet", help="1-3 instances behind a Zenoh router: scale, kill one, fleet state")
    fleet.add_argument("--quick", action="store_true", help="4 s phases (for smoke tests)")
    add_output_arguments(fleet)
    fleet.add_argument("--seconds", type=float, default=None, help="seconds per phase (default 20)")
    fleet.add_argument("--vehicles", type=int, default=50, help="simulated vehicles (default 50)")
    fleet.add_argument("--block", default="C3", help="the corridor the state phase blocks (default C3)")
    fleet.add_argument("--seed", type=int, default=13, help="seed of the missions")
    fleet.set_defaults(func=_run_fleet)
    draft = kinds.add_parser("draft", help="draft plants from the public maps; roadmap vs hybrid_astar on pose pairs")
    add_output_arguments(draft)
    draft.add_argument("--maps-dir", default=None, help="folder of public maps (default ../shared/maps)")
    draft.add_argument("--pairs", type=int, default=60, help="pose pairs per map (default 60)")
    draft.add_argument("--repeats", type=int, default=3, help="timed plans per pair and algorithm; a pair's time "
                       "is their median (default 3)")
    draft.add_argument("--seed", type=int, default=2026, help="seed of the first map's pairs (+1 per map)")
    draft.add_argument("--only", default=None, help="only maps whose name contains this text")
    draft.add_argument("--print-pairs", action="store_true", help="print every pose pair")
    draft.set_defaults(func=_run_draft)
    startup = kinds.add_parser("startup", help="serve start-up to the first answered plan, cold and warm numba cache")
    from corridor.tools.startup_probe import add_arguments

    add_arguments(startup)
    add_output_arguments(startup)
    add_progress_argument(startup)
    startup.set_defaults(func=_run_startup)
