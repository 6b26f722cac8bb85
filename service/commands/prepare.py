"""``corridor plant prepare``: search a plant's prepared legs once and write them beside the plant
file (``corridor.service.leg_snapshot``), so that ``serve`` answers station pairs from its first
second, even while a cold start still compiles the search kernel."""

from __future__ import annotations

import argparse
import logging
import sys
import time


def run_prepare(args: argparse.Namespace) -> int:
    """Load the plant, prepare every vehicle profile's legs, write the snapshot; print a summary."""
    from corridor.core.errors import InputError
    from corridor.core.leg_preparation import prepare_legs
    from corridor.core.plant import default_plant_path
    from corridor.service import precompile
    from corridor.service.commands.plan import load_plant_arg
    from corridor.service.leg_snapshot import snapshot_path, write_snapshot

    args.plant = args.plant_path or args.plant
    log = logging.getLogger("corridor.prepare")
    began = time.perf_counter()
    with precompile.split_compile(log):  # an empty numba cache: compile on both cores
        plant = load_plant_arg(args)
    if not plant.has_zones:
        raise InputError("plant", args.plant, "has no zones: only roadmap plants have prepared legs")
    out = snapshot_path(args.plant or default_plant_path())
    for prof in plant.profiles.values():
        for goal in plant.fixed_goals():
            prof.field(goal, complete=True)
    reports = prepare_legs(plant)
    if not any(len(prof.legs) for prof in plant.profiles.values()):
        print(f"no prepared legs (the plant has {len(plant.stations)} station(s)): nothing written to {out}")
        return 0
    try:
        written = write_snapshot(plant, out)
    except OSError as exc:
        raise InputError("plant", str(out), f"cannot write the snapshot beside the plant file: "
                         f"{exc.strerror or exc}") from None
    failed = sum(r.failed for r in reports)
    print(f"{written} prepared legs of {len(reports)} vehicle profile(s) written to {out} "
          f"({out.stat().st_size / 1024:.0f} KiB, {time.perf_counter() - began:.1f} s)")
    if failed:
        print(f"warning: {failed} station pair(s) found no roadmap plan; their legs are searched on demand",
              file=sys.stderr)
    return 0


def add_prepare_parser(kinds: argparse._SubParsersAction) -> None:
    """Add ``plant prepare``."""
    from corridor.service.commands.parsers import add_command
    from corridor.service.commands.plan import add_plant_arguments

    p = add_command(
        kinds, "prepare", "search the plant's prepared legs once and write them beside the plant file",
        "Plan every ordered station pair with roadmap once (no request obstacles) and write the Hybrid A*\n"
        "legs it searched, per vehicle profile, beside the plant file (its stem + .legs.json.gz). 'corridor\n"
        "serve' loads that file with the plant when it was prepared for the same plant version and corridor\n"
        "version, checks every leg (ends, curvature, footprint), and then answers station pairs without\n"
        "searching: a cold start answers them before the search kernel is compiled. Run it again after\n"
        "changing the plant, its map or its vehicles.",
        ["corridor plant prepare maps/warehouse_plant.yaml", "corridor plant prepare --plant plant.yaml"],
    )
    p.add_argument("plant_path", nargs="?", default=None, metavar="PLANT", help="plant file (default: embedded)")
    add_plant_arguments(p)
    p.set_defaults(func=run_prepare)
