"""The checks of ``scripts/container-smoke`` (the script keeps only the buildah orchestration):
the wheel's contents, the image's configuration, plan replies through the container (validated
with ``corridor.core.path``) and the error lines of a misconfigured container.

``python -m corridor.tools.container_smoke COMMAND ...``; every command prints its result on
stdout (NUL-separated for an argv) and its complaints on stderr, and exits 1 on a failed check.
Imports of the planning core and the client are inside the functions that need them, so the
small commands the script calls often (``free-port``, ``image-config``) start fast.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import socket
import sys
import time
import tomllib
import zipfile
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from corridor.core.collision import CollisionChecker
    from corridor.core.path import Path as CorePath
    from corridor.schemas.wire import PlanReply, StationInfo

PREFIX = "container-smoke"
SMOKE_OBSTACLE = {"type": "circle", "x": 40.0, "y": 39.0, "radius": 0.3}
START_STATION, GOAL_STATION = 13, 19
ENDPOINT_TOLERANCE_M = 0.05  # first/last pose to the station pose
# A timestamped log record "2026-01-02 03:04:05,678 LEVEL ..." (the service's log format).
LOG_RECORD = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\S* (\w+) ")


def _say(text: str) -> None:
    print(f"{PREFIX}: {text}", file=sys.stderr)


# -- the wheel -------------------------------------------------------------------------------------


def wheel_problems(src: Path, names: Iterable[str]) -> list[str]:
    """What the wheel (its file ``names``) lacks of the source tree ``src``: a subpackage of any
    package in pyproject's package-dir, or a data file of ``corridor.maps``."""
    names = set(names)
    setuptools = tomllib.loads((src / "pyproject.toml").read_text())["tool"]["setuptools"]
    missing = []
    for package, folder in setuptools.get("package-dir", {}).items():
        root = src / folder
        prefix = package.replace(".", "/")
        for init in sorted(root.rglob("__init__.py")):
            rel = init.relative_to(root).as_posix()
            if f"{prefix}/{rel}" not in names:
                missing.append(f"{package}: {folder}/{rel} (add the subpackage to [tool.setuptools] packages)")
        if package == "corridor.maps":
            for data in sorted(root.rglob("*")):
                if data.is_file() and data.suffix not in {".py", ".pyc"} and "__pycache__" not in data.parts:
                    rel = data.relative_to(root).as_posix()
                    if f"{prefix}/{rel}" not in names:
                        missing.append(f"{package}: {folder}/{rel} (package data)")
    return missing


# -- the image's configuration (``buildah inspect --type image`` JSON) ------------------------------


def image_config(inspect: dict, field: str) -> Any:
    """One field of the image's Docker config (None when unset)."""
    return inspect["Docker"]["config"].get(field)


def image_argv(inspect: dict) -> list[str]:
    """The image's ENTRYPOINT + CMD (``buildah run`` does not apply them itself)."""
    return [*(image_config(inspect, "Entrypoint") or []), *(image_config(inspect, "Cmd") or [])]


def health_argv(inspect: dict) -> list[str]:
    """The image's HEALTHCHECK test as an argv; ValueError when the image has none."""
    test = (image_config(inspect, "Healthcheck") or {}).get("Test") or []
    if not test or test[0] == "NONE":
        raise ValueError("no HEALTHCHECK in the image (build with --format docker)")
    return ["/bin/sh", "-c", test[1]] if test[0] == "CMD-SHELL" else list(test[1:])


# -- plan replies ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReplyExpectation:
    """What a plan reply from the container must be: for ``plant``, answered by ``instance``,
    from station ``start`` to station ``goal``, valid under ``checker`` (the plant's vehicle, with
    the request's obstacles) with steps up to ``max_step`` metres."""

    plant: str
    instance: str
    start: StationInfo
    goal: StationInfo
    checker: CollisionChecker
    max_step: float


def core_path(reply: PlanReply) -> CorePath:
    """The reply's path as a ``corridor.core.path.Path`` (poses and parts as sent)."""
    import numpy as np

    from corridor.core.path import Path as CorePath
    from corridor.core.path import PathPart

    poses = np.array([[p.x, p.y, p.theta, p.direction] for p in reply.path], dtype=np.float64).reshape(-1, 4)
    return CorePath(poses, [PathPart(p.kind, p.start, p.end, p.label) for p in reply.parts])


def reply_problems(reply: PlanReply, expected: ReplyExpectation) -> list[str]:
    """Every problem of a plan reply: not ok, another plant or instance, fewer than two poses, no
    parts, a pose that is not finite, ends away from the stations, and whatever
    ``corridor.core.path.validate_path`` finds (collisions, curvature over the vehicle's limit,
    gaps, direction flags against the motion, parts that do not tile the path or do not meet)."""
    from corridor.core.path import validate_path

    if reply.status != "ok":
        return [f"replied {reply.status}: {reply.error}"]
    problems = []
    if reply.plant != expected.plant:
        problems.append(f"reply for plant {reply.plant!r}, asked {expected.plant!r}")
    if reply.instance != expected.instance:
        problems.append(f"answered by instance {reply.instance!r}, not {expected.instance!r}")
    if len(reply.path) < 2:
        problems.append(f"{len(reply.path)} poses")
    if not reply.parts:
        problems.append("no parts")
    bad = next((i for i, p in enumerate(reply.path) if not all(map(math.isfinite, (p.x, p.y, p.theta)))), None)
    if bad is not None:
        problems.append(f"pose {bad} is not finite: {reply.path[bad]}")
    if problems:
        return problems
    for end, station, pose in (("start", expected.start, reply.path[0]), ("goal", expected.goal, reply.path[-1])):
        if math.hypot(pose.x - station.x, pose.y - station.y) > ENDPOINT_TOLERANCE_M:
            problems.append(
                f"{end} ({pose.x:.3f}, {pose.y:.3f}) is not station {station.id} ({station.x:.3f}, {station.y:.3f})"
            )
    return problems + validate_path(core_path(reply), expected.checker, expected.max_step)


def reply_summary(reply: PlanReply, ms: float) -> str:
    """One line: poses, length, part kinds, time."""
    length = reply.metrics.length if reply.metrics else float("nan")
    kinds = " ".join(part.kind for part in reply.parts)
    return f"{len(reply.path)} poses, {length:.1f} m, parts [{kinds}], {ms:.0f} ms"


@dataclass(frozen=True)
class HostPlant:
    """The plant the container serves, loaded on the host to validate its replies."""

    plant: Any

    @classmethod
    def load(cls, plant_file: str | None) -> HostPlant:
        from corridor.core.plant import load_plant

        return cls(load_plant(plant_file, validate=False))

    def checker(self, vehicle: str, obstacles: Sequence[dict] = ()) -> CollisionChecker:
        """The vehicle's checker on the plant's map plus circle ``obstacles``."""
        checker = self.plant.profile(vehicle or None).checker
        circles = [(o["x"], o["y"], o["radius"]) for o in obstacles]
        return checker.with_obstacles(circles=circles)

    def max_step(self, vehicle: str) -> float:
        """Twice the vehicle's path spacing (looser than the planner's own bound: a step over it
        is a real gap)."""
        return 2.0 * max(self.plant.profile(vehicle or None).params.path_spacing, 0.05)


def check_plans(plant: str, endpoint: str, instance: str, every: bool, host: HostPlant) -> tuple[list[str], list[str]]:
    """Plan 13 -> 19 through the service at ``endpoint`` with the project's client and check
    each reply; the same request again must be a cache hit with the same path. With ``every``
    also ``waypoint``, ``hybrid_astar`` and ``roadmap`` with an obstacle. Returns (problems,
    summary lines)."""
    from corridor.clients import PlannerClient

    problems: list[str] = []
    lines: list[str] = []
    with PlannerClient(plant, connect=[endpoint], multicast_scouting=False, timeout=60.0) as client:
        stations = {str(s.id): s for s in client.stations().stations}
        for role, sid in (("start", START_STATION), ("goal", GOAL_STATION)):
            if str(sid) not in stations:
                return [f"{role} station {sid} is not in the stations reply"], lines
        cases: list[tuple[str, list[dict]]] = [("roadmap", [])]
        if every:
            cases += [("waypoint", []), ("hybrid_astar", []), ("roadmap", [SMOKE_OBSTACLE])]
        for algorithm, obstacles in cases:
            label = f"{algorithm}{' + obstacle' if obstacles else ''}"
            began = time.perf_counter()
            reply = client.plan(START_STATION, GOAL_STATION, algorithm=algorithm, timeout=30.0, obstacles=obstacles)
            ms = (time.perf_counter() - began) * 1000
            expected = ReplyExpectation(
                plant,
                instance,
                stations[str(START_STATION)],
                stations[str(GOAL_STATION)],
                host.checker(reply.vehicle, obstacles),
                host.max_step(reply.vehicle),
            )
            found = reply_problems(reply, expected)
            problems += [f"{label}: {line}" for line in found]
            if reply.status == "ok":
                lines.append(f"{label}: {reply_summary(reply, ms)}")
            if not obstacles and algorithm == "roadmap" and reply.status == "ok":
                began = time.perf_counter()
                again = client.plan(START_STATION, GOAL_STATION, timeout=30.0)
                hit_ms = (time.perf_counter() - began) * 1000
                if again.status != "ok" or not again.cache_hit or len(again.path) != len(reply.path):
                    problems.append(
                        "the repeated request was not a cache hit with the same path "
                        f"({again.status}, cache_hit {again.cache_hit})"
                    )
                lines.append(f"again: cache hit in {hit_ms:.1f} ms")
    return problems, lines


# -- a misconfigured container's output ------------------------------------------------------------


def error_verdict(lines: Iterable[str], needle: str) -> tuple[bool, str]:
    """(ok, text) for the output of a container that must fail with exactly one error line (a log
    record at ERROR/CRITICAL or an ``error: ...`` line) naming ``needle``, every other line a log
    record. ok: text is the error line; else text says what is wrong."""
    lines = [line.rstrip() for line in lines if line.strip()]
    errors, stray = [], []
    for line in lines:
        record = LOG_RECORD.match(line)
        if line.startswith("error:") or (record and record.group(1) in ("ERROR", "CRITICAL")):
            errors.append(line)
        elif not record:
            stray.append(line)
    if len(errors) == 1 and not stray and needle in errors[0]:
        return True, errors[0]
    if not errors:
        return False, "no error line"
    if needle not in errors[0]:
        return False, f"the error line does not name {needle!r}: {errors[0]}"
    return False, f"{len(errors)} error lines and {len(stray)} other lines: {(errors + stray)[:4]}"


# -- command line ----------------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _inspect(path: str) -> dict:
    return json.loads(Path(path).read_text())


def _run(args: argparse.Namespace) -> int:
    if args.command == "free-port":
        print(free_port())
    elif args.command == "check-wheel":
        with zipfile.ZipFile(args.wheel) as wheel:
            missing = wheel_problems(Path(args.src), wheel.namelist())
        for line in missing:
            _say(f"wheel lacks {line}")
        return 1 if missing else 0
    elif args.command == "image-config":
        print(json.dumps(image_config(_inspect(args.inspect), args.field)))
    elif args.command == "image-command":
        sys.stdout.write("\0".join(image_argv(_inspect(args.inspect))))
    elif args.command == "health-command":
        try:
            sys.stdout.write("\0".join(health_argv(_inspect(args.inspect))))
        except ValueError as exc:
            _say(str(exc))
            return 1
    elif args.command == "error-verdict":
        ok, text = error_verdict(sys.stdin, args.needle)
        print(f"{'ok' if ok else 'warn'} {text}")
    elif args.command == "plan":
        host = HostPlant.load(args.plant_file)
        problems, lines = check_plans(args.plant, args.endpoint, args.instance, args.all, host)
        for line in problems:
            _say(f"invalid reply: {line}")
        if problems:
            return 1
        answered = f"plan {START_STATION} -> {GOAL_STATION} on {args.plant} ok, answered by {args.instance}"
        _say(f"{answered}: " + "; ".join(lines))
    return 0


def parser() -> argparse.ArgumentParser:
    """The command line of ``python -m corridor.tools.container_smoke``."""
    p = argparse.ArgumentParser(prog="python -m corridor.tools.container_smoke", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("free-port", help="print a free TCP port on 127.0.0.1")
    wheel = sub.add_parser("check-wheel", help="the wheel holds every subpackage and the default plant's files")
    wheel.add_argument("src", help="the source tree (with pyproject.toml)")
    wheel.add_argument("wheel", help="the corridor wheel")
    config = sub.add_parser("image-config", help="one field of the image's Docker config, as JSON")
    config.add_argument("inspect", help="`buildah inspect --type image` output (JSON file)")
    config.add_argument("field")
    for name, what in (("image-command", "ENTRYPOINT + CMD"), ("health-command", "the HEALTHCHECK test")):
        cmd = sub.add_parser(name, help=f"{what} as a NUL-separated argv")
        cmd.add_argument("inspect", help="`buildah inspect --type image` output (JSON file)")
    verdict = sub.add_parser("error-verdict", help="'ok LINE' when stdin has exactly one error line naming NEEDLE")
    verdict.add_argument("needle")
    plan = sub.add_parser("plan", help="plan 13 -> 19 through the service and check every reply")
    plan.add_argument("plant", help="plant id")
    plan.add_argument("endpoint", help="Zenoh endpoint of the service, e.g. tcp/127.0.0.1:7447")
    plan.add_argument("instance", help="the instance id that must answer")
    plan.add_argument("--all", action="store_true", help="also waypoint, hybrid_astar and an obstacle")
    plan.add_argument("--plant-file", default=None, help="the plant file the service serves (default: embedded)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; the exit status is the check's."""
    return _run(parser().parse_args(argv))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
