"""Flags several commands share, each with one meaning everywhere (docs/cli.md):

- ``--plant FILE``: a plant file the command reads; ``--plant-id ID``: a running plant it asks;
- ``--output FILE``: a file the command writes; ``--emit KIND``: what ``plan``/``request`` print;
- ``--obstacle X,Y,R|JSON`` (repeatable) and ``--obstacles JSON-LIST``: request obstacles;
- the spellings these replaced stay one release as deprecated aliases (:func:`add_deprecated_alias`),
  which print one warning line to stderr and do what the new flag does."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

#: What the output kinds of ``plan`` and ``request`` (``--emit``) print.
EMIT_KINDS = ("plan", "vda5050", "nav_msgs")
#: The obstacle syntax every ``--obstacle`` takes.
OBSTACLE_METAVAR = "X,Y,R|JSON"
OBSTACLE_HELP = (
    "an extra obstacle: a circle X,Y,R (metres) or wire JSON such as "
    '{"type": "polygon", "points": [[x, y], ...]} (repeatable)'
)


class DeprecatedAlias(argparse.Action):
    """An old spelling of ``target``'s flag: warns once on stderr, then does what ``target`` does."""

    def __init__(self, option_strings: list[str], dest: str, target: argparse.Action, **kwargs: Any) -> None:
        self.target = target
        kwargs.setdefault("help", f"deprecated spelling of {target.option_strings[-1]} (goes in the next release)")
        super().__init__(
            option_strings,
            dest,
            nargs=target.nargs,
            const=target.const,
            type=target.type,
            choices=target.choices,
            metavar=target.metavar,
            default=argparse.SUPPRESS,
            **kwargs,
        )

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        warn_deprecated(option_string or self.option_strings[0], self.target.option_strings[-1])
        self.target(parser, namespace, values, option_string)


_warned: set[str] = set()


def warn_deprecated(old: str, new: str) -> None:
    """One ``warning:`` line on stderr per old spelling and process."""
    if old not in _warned:
        _warned.add(old)
        print(f"warning: {old} is deprecated, use {new} (the old spelling goes in the next release)", file=sys.stderr)


def add_deprecated_alias(
    p: argparse.ArgumentParser, old: str, target: argparse.Action, **kwargs: Any
) -> argparse.Action:
    """Add ``old`` to ``p`` as a deprecated spelling of ``target`` (an action of ``p``)."""
    return p.add_argument(old, action=DeprecatedAlias, target=target, dest=target.dest, **kwargs)


def plant_file_argument(p: argparse.ArgumentParser, help: str, **kwargs: Any) -> argparse.Action:  # noqa: A002
    """``--plant FILE``: a plant file the command reads."""
    return p.add_argument("--plant", metavar="FILE", help=help, **kwargs)


def plant_id_argument(p: argparse.ArgumentParser, type: Any, old_plant: bool = True) -> argparse.Action:  # noqa: A002
    """``--plant-id ID`` (default ``default``); ``--plant`` stays a deprecated spelling of it unless
    ``old_plant`` is False (``request``, where ``--plant`` is the plant file)."""
    action = p.add_argument(
        "--plant-id",
        type=type,
        default="default",
        metavar="ID",
        help="id of the running plant to ask (default: default)",
    )
    if old_plant:
        add_deprecated_alias(p, "--plant", action)
    return action


def emit_argument(p: argparse.ArgumentParser) -> argparse.Action:
    """``--emit plan|vda5050|nav_msgs``, with ``--output`` as its deprecated spelling."""
    action = p.add_argument(
        "--emit",
        choices=list(EMIT_KINDS),
        default="plan",
        help="what to print: plan (a summary, or the PlanReply with --json), vda5050 (a VDA 5050 order, JSON) "
        "or nav_msgs (CDR bytes of a nav_msgs/msg/Path, needs rosbags); default: plan",
    )
    add_deprecated_alias(p, "--output", action)
    return action


def obstacle(text: str) -> dict[str, Any]:
    """``--obstacle``: ``X,Y,R`` -> a circle; else one wire obstacle as JSON (checked by the planner)."""
    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            value = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise argparse.ArgumentTypeError(f"is not valid JSON ({exc.msg}), got {text!r}") from None
        if not isinstance(value, dict):
            raise argparse.ArgumentTypeError(f"must be one JSON object, got {text!r}")
        return value
    try:
        x, y, radius = (float(v) for v in stripped.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f'must be X,Y,R (metres) or JSON like {{"type": "circle", "x": 1, "y": 2, "radius": 0.5}}, got {text!r}'
        ) from None
    return {"type": "circle", "x": x, "y": y, "radius": radius}


def obstacle_list(text: str) -> list[dict[str, Any]]:
    """``--obstacles``: a JSON list of wire obstacles."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"is not valid JSON ({exc.msg}), got {text!r}") from None
    if not isinstance(value, list) or not all(isinstance(o, dict) for o in value):
        raise argparse.ArgumentTypeError(f"must be a JSON list of obstacle objects, got {text!r}")
    return value


def add_obstacle_arguments(p: argparse.ArgumentParser, help: str = OBSTACLE_HELP) -> None:  # noqa: A002
    """``--obstacle X,Y,R|JSON`` (repeatable) and ``--obstacles JSON-LIST``, both into ``args.obstacles``."""
    p.add_argument("--obstacle", dest="obstacles", action="append", type=obstacle, metavar=OBSTACLE_METAVAR, help=help)
    p.add_argument(
        "--obstacles",
        dest="obstacles",
        action="extend",
        type=obstacle_list,
        metavar="JSON-LIST",
        help="several obstacles at once, a JSON list of the --obstacle JSON objects",
    )


def add_route_arguments(p: argparse.ArgumentParser) -> None:
    """``--from``, ``--to``, ``--algorithm``, ``--vehicle``, ``--profile``, the timed-plan options
    (``--depart-at``, ``--reserve``) and the obstacle options of a plan (``plan`` and ``request`` alike)."""
    from corridor.schemas.wire import ALGORITHMS

    from .argtypes import epoch_time

    p.add_argument(
        "--from",
        dest="start",
        required=True,
        metavar="TARGET",
        help="start: station id, pose x,y,theta, or @STATE.json (VDA 5050 state)",
    )
    p.add_argument("--to", dest="goal", required=True, metavar="TARGET", help="goal: station id or pose x,y,theta")
    p.add_argument(
        "--algorithm", choices=list(ALGORITHMS), default=ALGORITHMS[0], help="planner (default: %(default)s)"
    )
    p.add_argument(
        "--vehicle",
        default=None,
        metavar="ID",
        help="the vehicle's id (deprecated for one release: a profile name without --profile selects that profile)",
    )
    p.add_argument("--profile", default=None, metavar="NAME", help="vehicle profile (default: the plant's default)")
    p.add_argument(
        "--depart-at",
        type=epoch_time,
        default=None,
        metavar="TIME",
        help="a timed plan departing at TIME: seconds since the Unix epoch, now or now+SECONDS (path.t)",
    )
    p.add_argument(
        "--reserve",
        action="store_true",
        help="schedule the plan against the other vehicles' reservations and reserve it (needs --vehicle; service)",
    )
    add_obstacle_arguments(p)


def wire_obstacles(values: list[dict[str, Any]] | None) -> list[Any]:
    """The ``--obstacle``/``--obstacles`` values as wire Obstacles; a bad one is a CliError naming it."""
    import msgspec

    from corridor.schemas.wire import Obstacle
    from corridor.service.cli import CliError

    found = []
    for i, value in enumerate(values or []):
        try:
            found.append(msgspec.convert(value, Obstacle))
        except msgspec.ValidationError as exc:
            raise CliError(f"--obstacle #{i + 1} {json.dumps(value)}: {exc}") from None
    return found
