"""``corridor plan``: plan one path on a plant (or a bare ROS map) and print it.

Exit status: 0 path found, 1 planning failed (no_path / timeout: the message names the leg),
2 bad input (unknown station or vehicle, pose out of map or in collision, malformed plant).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import Any

from corridor.core.errors import InputError

from .argtypes import seconds
from .files import require_image_file, require_text_file
from .flags import add_route_arguments, plant_file_argument
from .parsers import add_command
from .reply_options import add_reply_options, pose_choice


def add_plant_arguments(p: argparse.ArgumentParser) -> None:
    """``--plant`` plus the options for a bare ROS map YAML."""
    plant_file_argument(p, "plant file (YAML/JSON) or a bare ROS map YAML (default: the embedded plant)", default=None)
    p.add_argument("--footprint", default=None, metavar="JSON",
                   help="with a bare map: footprint polygon '[[x, y], ...]' (m)")
    p.add_argument("--turning-radius", type=float, default=None, metavar="M",
                   help="with a bare map: minimum turning radius (m)")


def load_plant_arg(args: argparse.Namespace) -> Any:
    """The Plant named by ``--plant`` (a plant file, or a bare map with --footprint/--turning-radius)."""
    from pathlib import Path

    from corridor.core.plant import is_bare_map, load_plant, plant_from_map, read_plant_document

    if args.plant is None:
        return load_plant()
    require_text_file("plant", args.plant, must_exist=True)
    path = Path(args.plant)
    data = read_plant_document(path)
    if is_bare_map(data):
        if args.footprint is None or args.turning_radius is None:
            raise InputError(
                "plant",
                args.plant,
                "is a bare ROS map: give --footprint '[[x,y],...]' and --turning-radius R to plan with hybrid_astar",
            )
        try:
            footprint = json.loads(args.footprint)
        except json.JSONDecodeError:
            raise InputError("footprint", args.footprint, "must be JSON like [[-0.4,-0.5],[1.4,-0.5],...]") from None
        return plant_from_map(path, footprint, args.turning_radius)
    return load_plant(path)


def parse_target(text: str, role: str) -> Any:
    """``13`` -> station '13'; ``x,y,theta`` (or ``x,y``) -> a pose."""
    if "," in text:
        try:
            numbers = [float(v) for v in text.split(",")]
        except ValueError:
            raise InputError(role, text, "is neither a station id nor x,y,theta") from None
        if len(numbers) == 2:
            numbers.append(0.0)
        if len(numbers) != 3:
            raise InputError(role, text, "a pose is x,y,theta (metres, radians)")
        return tuple(numbers)
    return text


def summary_text(reply: Any, result: Any) -> str:
    """A human summary of a PlanReply."""
    lines = [f"{reply.algorithm} on plant {reply.plant} (version {reply.plant_version}), vehicle {reply.vehicle}"]
    if len(reply.path) == 0:
        lines.append("poses not sampled (--poses sampled adds them)")
    if getattr(result, "route", None):
        lines.append("zones: " + " -> ".join(result.route))
    if reply.metrics is not None:
        m = reply.metrics
        lines.append(
            f"{len(reply.path)} poses, length {m.length:.2f} m, cusps {m.cusps}, max curvature "
            f"{m.max_curvature:.3f} 1/m, heading change {m.heading_change:.2f} rad, "
            f"min clearance {m.min_clearance:.3f} m"
        )
        lines.append(f"duration {reply.duration:.1f} s at the vehicle's speed limits")
    if reply.depart_at is not None:
        from .request import timed_line

        lines.append(timed_line(reply))
    for part in reply.parts:
        lines.append(f"  {part.kind:<12} [{part.start:>5}, {part.end:>5})  {part.label}  {part.duration:.1f} s")
    t = reply.timing
    lines.append(
        f"time {t.total_ms:.1f} ms (" + ", ".join(f"{k} {v:.1f}" for k, v in t.phases.items() if k != "total") + ")"
    )
    for leg in t.legs:
        lines.append(
            f"  leg {leg.index} {leg.label}: {leg.time_ms:.1f} ms, {leg.expansions} expansions, "
            f"{leg.status}{' (cached)' if leg.cached else ''}"
        )
    for note in getattr(result, "notes", []) or []:
        lines.append(f"note: {note}")
    return "\n".join(lines)


def with_pose_choice(reply: Any, poses: str, spacing: float | None) -> Any:
    """``reply`` with the sampled poses ``--poses``/``--spacing`` ask for (default: the planner's),
    as a PlanReply whose path and parts are values again (the cache hands them pre-encoded)."""
    import msgspec

    from corridor.schemas.wire import PlanReply
    from corridor.service.cache import CachedPlan
    from corridor.service.codec import encode

    if reply.status != "ok" or (poses == "sampled" and spacing is None):
        return reply
    if spacing is not None and not 0.01 <= spacing <= 10.0:
        raise InputError("spacing", spacing, "must be between 0.01 and 10 metres")
    entry = CachedPlan(reply, 0)
    return msgspec.json.decode(encode(entry.reply_for("json", poses, spacing), "json"), type=PlanReply)


def run_plan(args: argparse.Namespace) -> int:
    """``corridor plan``; a first run on an empty numba cache says that it compiles."""
    from corridor.service.startup_log import first_compile_notice

    with first_compile_notice():
        return _plan_and_print(args)


def _plan_and_print(args: argparse.Namespace) -> int:
    import time

    import msgspec

    from corridor.core.planners import plan_route, route_request
    from corridor.service import precompile
    from corridor.service.replies import reply_from_route

    from .reply_options import read_state_start, vda_cli_options, warn_unused_vda_options

    warn_unused_vda_options(args)
    if args.reserve:
        raise InputError("reserve", True, "reservations are held by the service: use corridor request --reserve")

    state = read_state_start(args.start)
    start = None if state is not None else parse_target(args.start, "from")
    goal = parse_target(args.goal, "to")
    release, driving = vda_cli_options(args) if args.emit == "vda5050" else (None, None)
    if args.plot is not None:
        require_image_file("plot", args.plot)
    with precompile.split_compile(logging.getLogger("corridor.plan")):
        plant = load_plant_arg(args)
    if state is not None:
        from corridor.schemas.vda5050_state import StateError
        from corridor.service.state_start import state_target

        try:
            start = state_target(state, plant, "from")
        except StateError as exc:
            raise InputError(exc.field, exc.value, exc.message) from None
    deadline = time.perf_counter() + args.timeout if args.timeout is not None else None
    request = route_request(
        start,
        goal,
        args.algorithm,
        vehicle=_local_profile(args, plant),
        obstacles=args.obstacles or [],
        deadline=deadline,
    )
    result = plan_route(plant, request)
    poses = "sampled" if args.emit == "nav_msgs" else pose_choice(args)  # a nav_msgs/Path is poses
    reply = with_pose_choice(reply_from_route(result, plant), poses, args.spacing)
    if args.vehicle is not None and reply.profile:  # the vehicle id echoed, as the service does (docs/wire.md)
        reply = msgspec.structs.replace(reply, vehicle=args.vehicle)
    if args.depart_at is not None and reply.status == "ok":
        from corridor.service.traffic.timed import timed_reply

        reply = timed_reply(reply, reply.path, list(reply.parts), args.depart_at)
    if args.plot is not None:
        from corridor.tools.plotting import plot_plant

        length = f", {reply.metrics.length:.1f} m" if reply.metrics else ""
        title = (
            f"{args.algorithm}: {args.start} -> {args.goal} ({result.status}{length}, {reply.timing.total_ms:.0f} ms)"
        )
        plot_plant(plant, args.plot, result, title=title)
    if args.emit == "nav_msgs" and reply.status == "ok":
        from corridor.schemas.ros2_path import nav_path_cdr

        sys.stdout.buffer.write(nav_path_cdr(reply, args.frame_id, time.time()))
        sys.stdout.flush()
    elif args.emit == "vda5050" and reply.status == "ok":
        order = _local_order(args, reply, plant, release, driving)
        sys.stdout.write(json.dumps(order) + "\n")
    elif args.json:
        sys.stdout.write(msgspec.json.encode(reply).decode() + "\n")
    elif reply.status == "ok":
        print(summary_text(reply, result))
    if reply.status != "ok":
        err = reply.error
        print(f"error: {err.code}: {err.message}", file=sys.stderr)
        return 1
    return 0


def _local_profile(args: argparse.Namespace, plant: Any) -> str | None:
    """The profile of a local plan: ``--profile``, else (deprecated) a ``--vehicle`` naming a
    profile, else the plant's default; an unknown ``--profile`` is an InputError naming it."""
    if args.profile is not None:
        if args.profile not in plant.profiles:
            from corridor.core.errors import UnknownVehicleError

            raise UnknownVehicleError("profile", args.profile, f"unknown vehicle profile; this plant has "
                                      f"{sorted(plant.profiles)}")
        return args.profile
    return args.vehicle if args.vehicle in plant.profiles else None


def _local_order(args: argparse.Namespace, reply: Any, plant: Any, release: Any, driving: Any) -> dict:
    """The VDA 5050 order (or, with ``--driving-order``, the update) of a local plan; options that
    do not fit the plan are an InputError naming the option."""
    import numpy as np

    from corridor.schemas.vda5050 import default_order_id, order_from_reply, update_order

    checker = plant.profile(reply.profile or reply.vehicle).checker
    options: dict[str, Any] = {
        "release": release,
        "node_to_node": args.node_to_node,
        "chord_free": lambda poses: checker.path_free(np.asarray(poses, dtype=float)),
    }
    if args.serial_number is not None:
        options["serial_number"] = args.serial_number
    try:
        if driving is not None:
            return update_order(driving, reply, version=args.vda_version, **options)
        # from a state file: the library names the order by its first node (not by the file's path)
        order_id = args.order_id or (None if args.start.startswith("@") else default_order_id(args.start, args.goal))
        return order_from_reply(reply, args.vda_version or "2.1.0", order_id=order_id, **options)
    except ValueError as exc:
        text = str(exc)
        name = text.split("=", 1)[0].split(":", 1)[0].split(".", 1)[0]
        raise InputError(name.replace("_", "-") if name else "vda5050", getattr(args, name, None), text) from None


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``plan``."""
    p = add_command(
        sub,
        "plan",
        "plan a path between stations or poses on a plant (here, without the service)",
        "Plan one path on a plant file (or a bare ROS map with --footprint and --turning-radius) in this\n"
        "process and print a summary, the PlanReply (--json), a VDA 5050 order or a nav_msgs/Path (--emit).\n"
        "Exit status: 0 path found, 1 planning failed (no_path, timeout), 2 bad input.",
        [
            "corridor plan --from 13 --to 19",
            "corridor plan --plant plant.yaml --from 1 --to 2 --algorithm waypoint --json --poses sampled",
            "corridor plan --from 13 --to 19 --obstacle 40,39,0.5 --emit vda5050",
            "corridor plan --plant map.yaml --footprint '[[-0.4,-0.5],[1.4,-0.5],[1.4,0.5],[-0.4,0.5]]' "
            "--turning-radius 1.6 --from 5,5,0 --to 22,7,0",
        ],
    )
    add_plant_arguments(p)
    add_route_arguments(p)
    p.add_argument("--timeout", type=seconds, default=None, help="planning time limit in seconds")
    p.add_argument("--json", action="store_true", help="print the PlanReply as JSON (docs/wire.md)")
    add_reply_options(p)
    p.add_argument("--plot", default=None, metavar="FILE.png", help="draw the plant and the path (needs matplotlib)")
    p.set_defaults(func=run_plan)
