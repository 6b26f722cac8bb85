"""``corridor request``: ``corridor plan`` through the running service (a Zenoh client)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from .argtypes import key_chunk, seconds
from .files import require_image_file, require_text_file
from .flags import (
    add_deprecated_alias,
    add_route_arguments,
    plant_id_argument,
    warn_deprecated,
    wire_obstacles,
)
from .parsers import add_command
from .reply_options import add_reply_options, pose_choice


def add_zenoh_arguments(p: argparse.ArgumentParser, modes: tuple[str, ...] = ("peer", "client")) -> None:
    """The Zenoh session options as the zenoh tools spell them (the older names stay as aliases):
    ``-c/--config``, ``-e/--connect``, ``-l/--listen``, ``-m/--mode``, ``--no-multicast-scouting``."""
    p.add_argument(
        "-c",
        "--config",
        "--zenoh-config",
        dest="zenoh_config",
        default=None,
        metavar="FILE",
        help="Zenoh JSON5 configuration file (default: $ZENOH_CONFIG); its keys win over our defaults",
    )
    p.add_argument(
        "-e", "--connect", action="append", metavar="ENDPOINT", help="Zenoh endpoint to connect to (repeatable)"
    )
    p.add_argument("-l", "--listen", action="append", metavar="ENDPOINT", help="Zenoh endpoint to listen on")
    p.add_argument(
        "-m",
        "--mode",
        choices=list(modes),
        default=None,
        help="Zenoh session mode (default: the configuration file's mode; without a file peer, or client with "
        "--connect)",
    )
    p.add_argument(
        "--no-multicast-scouting",
        "--no-multicast",
        dest="no_multicast",
        action="store_true",
        help="disable Zenoh multicast scouting",
    )


def add_connection_arguments(p: argparse.ArgumentParser, old_plant: bool = True) -> None:
    """``--plant-id`` (``--plant`` its deprecated spelling unless ``old_plant`` is False) and the
    Zenoh options of the commands that ask the running service."""
    plant_id_argument(p, key_chunk, old_plant=old_plant)
    add_zenoh_arguments(p)


class PlantFileOrOldId(argparse.Action):
    """``request --plant``: a plant file (one that exists, or a name ending in .yaml/.yml/.json); any
    other value is the plant id of the deprecated spelling (``--plant-id``), with a warning."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        from pathlib import Path

        text = str(values)
        named_file = bool(text) and (Path(text).suffix.lower() in (".yaml", ".yml", ".json") or Path(text).is_file())
        if option_string == "--plant-file" or named_file:
            namespace.plant_file = text
            return
        warn_deprecated("--plant ID", "--plant-id ID (--plant names a plant file now)")
        try:
            namespace.plant_id = key_chunk(text)
        except argparse.ArgumentTypeError as exc:
            parser.error(f"argument --plant-id: {exc}")


def open_client(args: argparse.Namespace, timeout: float) -> Any:
    """A PlannerClient from the connection arguments."""
    from corridor.clients.client import PlannerClient

    return PlannerClient(
        args.plant_id,
        config=session_config(args),
        timeout=timeout,
        format=getattr(args, "wire_format", "msgpack"),
    )


def session_config(args: argparse.Namespace) -> Any:
    """The zenoh.Config of a command that asks the service (request, health, stations, telemetry,
    state): the ``--zenoh-config`` file (its ``mode`` kept unless ``--mode`` is given), then the flags."""
    from corridor.clients.session import make_config

    require_zenoh_config(args)
    return make_config(
        connect=args.connect,
        listen=args.listen,
        mode=args.mode,
        config_file=args.zenoh_config,
        multicast_scouting=False if args.no_multicast else None,
    )


def require_zenoh_config(args: argparse.Namespace) -> None:
    """Refuse a ``-c/--config`` file that is a device or not text (Zenoh would read it whole)."""
    if args.zenoh_config:
        require_text_file("zenoh_config", args.zenoh_config, "JSON5", must_exist=True)


def connect_client(args: argparse.Namespace, timeout: float) -> Any:
    """``open_client``, with a session that cannot open (nothing listens at ``--connect``, a bad
    configuration) as a CliError: one ``error:`` line and exit status 2, no traceback."""
    import zenoh

    from corridor.core.errors import CorridorError
    from corridor.service.cli import CliError
    from corridor.service.settings import zenoh_error_text

    try:
        return open_client(args, timeout)
    except CorridorError:  # a flag's file refused (a device, not text): said in CLI words
        raise
    except zenoh.ZError as exc:
        raise CliError(f"unreachable: cannot open a Zenoh session: {zenoh_error_text(exc)}") from None
    except ValueError as exc:  # the client refuses a plant id that is not one key chunk
        raise CliError(f"bad_request: {exc}") from None


def parse_target(text: str, flag: str) -> Any:
    """``13`` -> station 13; ``x,y,theta`` -> a pose; else a CliError naming ``flag``."""
    from corridor.service.cli import CliError

    if "," in text:
        try:
            numbers = [float(v) for v in text.split(",")]
        except ValueError:
            raise CliError(f"{flag}: {text!r} is neither a station id nor x,y,theta") from None
        if len(numbers) not in (2, 3):
            raise CliError(f"{flag}: pose {text!r} needs x,y[,theta]")
        return tuple(numbers)
    return text


def timed_line(reply: Any) -> str:
    """One line of a timed reply: departure, arrival (UTC), waits, and the reservation."""
    import datetime

    def utc(t: float) -> str:
        return datetime.datetime.fromtimestamp(t, datetime.UTC).strftime("%H:%M:%S.%f")[:-3]

    waited = sum(w.duration for w in reply.waits)
    held = f", reserved as {reply.plan_id}" if reply.reserved else ""
    return (f"departs {utc(reply.depart_at)} UTC, arrives {utc(reply.arrive_at)} UTC, "
            f"{len(reply.waits)} waits ({waited:.1f} s){held}")


def _summary(reply: Any) -> str:
    lines = [
        f"{reply.algorithm} {reply.plant} (version {reply.plant_version}) vehicle {reply.vehicle}: "
        f"{len(reply.path)} poses, answered by {reply.instance}{' from cache' if reply.cache_hit else ''}"
    ]
    if len(reply.path) == 0:
        lines.append("poses not sampled (--poses sampled adds them)")
    if reply.metrics is not None:
        m = reply.metrics
        lines.append(
            f"length {m.length:.2f} m, cusps {m.cusps}, max curvature {m.max_curvature:.3f} 1/m, "
            f"heading change {m.heading_change:.2f} rad, min clearance {m.min_clearance:.3f} m"
        )
    if reply.depart_at is not None:
        lines.append(timed_line(reply))
    for part in reply.parts:
        lines.append(f"  {part.kind:<12} [{part.start:>5}, {part.end:>5})  {part.label}")
    t = reply.timing
    phases = ", ".join(f"{k} {v:.1f}" for k, v in t.phases.items())
    lines.append(
        f"time {t.total_ms:.1f} ms (queue {t.queue_ms:.1f}, decode {t.decode_ms:.2f}, "
        f"encode {t.encode_ms:.2f}{', ' + phases if phases else ''})"
    )
    for leg in t.legs:
        cached = " cached" if leg.cached else ""
        lines.append(
            f"  leg {leg.index} {leg.label}: {leg.time_ms:.1f} ms, {leg.expansions} expansions{cached}"
        )
    return "\n".join(lines)


def _wire_poses(args: argparse.Namespace) -> str:
    """What to ask the service for: ``--poses`` as given, except that a nav_msgs/Path needs
    sampled poses and a VDA 5050 order does not (its edges carry the exact geometry)."""
    if args.emit == "nav_msgs" or (args.plot is not None and args.emit == "plan"):
        return "sampled"
    if args.emit == "vda5050":
        return "none"
    return pose_choice(args)


def run_request(args: argparse.Namespace) -> int:
    """Send one PlanRequest and print the reply (or the order, or the nav_msgs/Path bytes that
    ``--emit`` asks for); exit 1 on an error reply."""
    import time

    import msgspec

    from corridor.schemas.wire import Vda5050Request

    if args.plot is not None:
        require_image_file("plot", args.plot)
        if args.plant_file is not None:
            require_text_file("plant", args.plant_file, must_exist=True)
    obstacles = wire_obstacles(args.obstacles)
    from corridor.schemas.vda5050 import default_order_id
    from corridor.schemas.wire import Vda5050Release, Vda5050State

    from .reply_options import read_state_start, vda_cli_options, warn_unused_vda_options

    warn_unused_vda_options(args)

    state = read_state_start(args.start)
    start = Vda5050State(state) if state is not None else parse_target(args.start, "--from")
    vda = None
    if args.emit == "vda5050":
        release, driving = vda_cli_options(args)
        vda = Vda5050Request(
            version=args.vda_version,
            order_id=None
            if driving or (args.order_id is None and args.start.startswith("@"))  # a state: named by its first node
            else args.order_id or default_order_id(args.start, args.goal),
            release=None if release is None else Vda5050Release(release.kind, release.value),
            driving_order=driving,
            node_to_node=args.node_to_node,
            serial_number=args.serial_number,
        )
    client = connect_client(args, args.timeout if args.timeout is not None else 10.0)
    try:
        reply = client.plan(
            start,
            parse_target(args.goal, "--to"),
            algorithm=args.algorithm,
            vehicle=args.vehicle,
            profile=args.profile,
            depart_at=args.depart_at,
            reserve=args.reserve,
            obstacles=obstacles,
            timeout=args.timeout,
            use_cache=not args.no_cache,
            poses=_wire_poses(args),
            spacing=args.spacing,
            vda5050=vda,
        )
    finally:
        client.close()
    if reply.status == "ok" and args.emit == "nav_msgs":
        from corridor.schemas.ros2_path import nav_path_cdr

        sys.stdout.buffer.write(nav_path_cdr(reply, args.frame_id, time.time()))
        sys.stdout.flush()
    elif reply.status == "ok" and args.emit == "vda5050":
        sys.stdout.write(json.dumps(reply.vda5050_order) + "\n")
    elif args.json:
        sys.stdout.write(msgspec.json.format(msgspec.json.encode(reply), indent=2).decode() + "\n")
    elif reply.status == "ok":
        print(_summary(reply))
    if reply.status != "ok":
        assert reply.error is not None
        field = f" ({reply.error.field})" if reply.error.field else ""
        print(f"error: {reply.error.code}{field}: {reply.error.message}", file=sys.stderr)
        return 1
    if args.plot is not None:
        _plot(reply, args.plot, args.plant_file)
        print(f"plot written to {args.plot}", file=sys.stderr)
    return 0


def _plot(reply: Any, out: str, plant_file: str | None) -> None:
    """Draw the plant (loaded locally: the reply carries only the path) and the reply's path."""
    from types import SimpleNamespace

    import numpy as np

    from corridor.core.plant import default_plant_path, load_plant
    from corridor.tools.plotting import plot_plant

    plant = load_plant(plant_file or default_plant_path())
    if str(plant.version) != reply.plant_version:
        print(
            f"warning: local plant version {plant.version} != the service's {reply.plant_version}",
            file=sys.stderr,
        )
    poses = np.array([(p.x, p.y, p.theta, p.direction) for p in reply.path], dtype=float)
    route = SimpleNamespace(path=SimpleNamespace(poses=poses, parts=reply.parts), waypoints=[])
    title = f"{reply.algorithm} {reply.plant}: {len(reply.path)} poses via the service"
    plot_plant(plant, out, route, title=title)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``request``."""
    p = add_command(
        sub,
        "request",
        "plan through the running service (the options of 'corridor plan')",
        "Send one PlanRequest to corridor/<plant-id>/plan and print the PlanReply as a summary, as JSON\n"
        "(--json), as a VDA 5050 order or as a nav_msgs/Path (--emit). Exit status: 0 a path, 1 an error\n"
        "reply, 2 bad input or no Zenoh session.",
        [
            "corridor request --connect tcp/127.0.0.1:7447 --from 13 --to 19",
            "corridor request -e tcp/127.0.0.1:7447 --plant-id warehouse --from 7 --to 14 --json --poses sampled",
            "corridor request -e tcp/127.0.0.1:7447 --from 13 --to 19 --obstacle 40,39,0.5 --emit vda5050",
            "corridor request --zenoh-config client.json5 --from 13 --to 19 --plot path.png --plant plant.yaml",
        ],
    )
    add_route_arguments(p)
    p.add_argument("--timeout", type=seconds, default=None, help="request deadline in seconds")
    p.add_argument("--no-cache", action="store_true", help="ask the service not to use its caches")
    wire = p.add_argument(
        "--wire-format", choices=["msgpack", "json"], default="msgpack", help="encoding of the request and reply"
    )
    add_deprecated_alias(p, "--format", wire)
    p.add_argument("--json", action="store_true", help="print the PlanReply as JSON")
    add_reply_options(p)
    p.add_argument("--plot", default=None, metavar="FILE.png", help="draw the plant and the path")
    plant = p.add_argument(
        "--plant",
        dest="plant_file",
        action=PlantFileOrOldId,
        metavar="FILE",
        default=None,
        help="plant file for --plot (default: the embedded plant)",
    )
    add_deprecated_alias(p, "--plant-file", plant)
    add_connection_arguments(p, old_plant=False)
    p.set_defaults(func=run_request)
