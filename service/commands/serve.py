"""``corridor serve``: run the planning service on Zenoh until SIGINT/SIGTERM (SIGHUP reloads)."""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from typing import Any

from .argtypes import cfg_option, key_chunk
from .files import require_text_file
from .request import require_zenoh_config


def _overrides(args: argparse.Namespace) -> dict:
    values = {
        "plants": args.plant or None,
        "mode": args.mode,
        "connect": args.connect or None,
        "listen": args.listen or None,
        "zenoh_config": args.zenoh_config,
        "workers": args.workers,
        "queue_size": args.queue_size,
        "instance_id": args.instance_id,
        "warm_up": True if args.warm_up else None,
        "progress": False if args.no_progress else None,
        "multicast_scouting": False if args.no_multicast else None,
        "log_level": args.log_level,
        "log_format": args.log_format,
        "metrics_port": args.metrics_port,
        "metrics_host": args.metrics_host,
        "reservations": args.reservations,
        "state_dir": args.state_dir,
    }
    return values


def _checked_options(settings: object, options: list[tuple[str, Any]]) -> dict[str, Any]:
    """The ``--cfg`` options, each tried on the Zenoh configuration the settings build (file, flags):
    a path Zenoh does not know or a value it does not take is a CliError naming that option. A
    configuration that does not build is left to the start, which reports it."""
    import json
    import re

    import zenoh

    from corridor.service.cli import CliError
    from corridor.service.settings import zenoh_config, zenoh_error_text

    try:
        config = zenoh_config(settings)
    except zenoh.ZError:
        return dict(options)
    for path, value in options:
        try:
            config.insert_json5(path, json.dumps(value))
        except zenoh.ZError as exc:
            text = zenoh_error_text(exc)
            reason = re.search(r'(?:msg: |Str\()"((?:[^"\\]|\\.)*)"', text)
            shown = value if isinstance(value, str) else json.dumps(value)
            raise CliError(
                f"bad_request: --cfg {path}:{shown}: Zenoh does not take it: {reason.group(1) if reason else text}"
            ) from None
    return dict(options)


def run_serve(args: argparse.Namespace) -> int:
    """Load settings, start the service, log the ready line, serve until a stop signal."""
    began = time.perf_counter()
    from corridor.service.log_format import setup_logging
    from corridor.service.settings import load_settings

    if args.settings:
        require_text_file("settings", args.settings, must_exist=True)
    require_zenoh_config(args)
    settings = load_settings(args.settings, overrides=_overrides(args))
    for plant in settings.plants:
        require_text_file("plant", plant, must_exist=True)
    if args.cfg:
        settings.zenoh_options = {**settings.zenoh_options, **_checked_options(settings, args.cfg)}
    setup_logging(settings.log_level, settings.log_format)
    log = logging.getLogger("corridor.service")
    from corridor.service.cli import package_version

    log.info("corridor %s starting: importing zenoh, numba and the planning core", package_version())
    from corridor.service import precompile

    # an empty numba cache: a helper compiles the search kernel on the other core meanwhile
    if settings.warm_kernels:
        from corridor.service import first_answer

        answers_first = first_answer.snapshots_for(settings.plants)  # prepared legs: no search for station pairs
        if precompile.start(log, first_answer=answers_first):
            (first_answer.main_first if answers_first else precompile.main_first)(log)
    import zenoh

    from corridor.service.lifecycle import PlanService
    from corridor.service.settings import zenoh_error_text

    zenoh.init_log_from_env_or("error")
    stop = threading.Event()
    reload_requested = threading.Event()

    def on_stop(signum: int, _frame: object) -> None:
        log.info("signal %s: draining and stopping", signal.Signals(signum).name)
        stop.set()

    def on_hup(_signum: int, _frame: object) -> None:
        reload_requested.set()

    service = PlanService(settings)  # first: if this fails, the process's signal handlers stay as they were
    previous = {sig: signal.signal(sig, on_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    if hasattr(signal, "SIGHUP"):
        previous[signal.SIGHUP] = signal.signal(signal.SIGHUP, on_hup)
    try:
        try:
            service.start()
        except zenoh.ZError as exc:
            log.error("zenoh session failed: %s", zenoh_error_text(exc))
            return 2
        service.startup_s = time.perf_counter() - began
        log.info(service.ready_line())
        for handler in logging.getLogger("corridor").handlers:
            handler.flush()
        while not stop.wait(0.5):
            if reload_requested.is_set():
                reload_requested.clear()
                try:
                    changed = service.reload()
                    log.info("reload: %s", ", ".join(changed) if changed else "no plant changed")
                except Exception as exc:  # noqa: BLE001 - a bad reload keeps the old plant
                    log.error("reload failed, keeping the loaded plants: %s", exc)
    finally:
        precompile.abandon()  # a start that failed before it waited for the helper
        service.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    log.info("stopped")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``serve``."""
    from corridor.service.progress import add_progress_argument

    from .flags import plant_file_argument
    from .parsers import add_command
    from .request import add_zenoh_arguments

    p = add_command(
        sub, "serve", "run the planning service on Zenoh",
        "Serve plan requests on corridor/<plant>/plan (and stations, plant, health, telemetry) until\n"
        "SIGINT/SIGTERM; SIGHUP reloads the plant files. Settings: --settings FILE, CORRIDOR_* environment\n"
        "variables, then these flags (docs/service.md).",
        ["corridor serve --listen tcp/0.0.0.0:7447",
         "corridor serve --plant maps/warehouse_plant.yaml --listen tcp/127.0.0.1:7447 --no-multicast-scouting",
         "corridor serve --zenoh-config router.json5 --instance-id planner-1 --metrics-port 9464"],
    )
    plant_file_argument(p, "plant file to serve (repeat for several; default: embedded)", action="append")
    p.add_argument("--settings", default=None, metavar="FILE", help="service settings file (YAML or JSON)")
    add_zenoh_arguments(p, modes=("peer", "client", "router"))
    p.add_argument(
        "--cfg", action="append", type=cfg_option, metavar="PATH:VALUE", help="any Zenoh option, e.g. transport/..."
    )
    p.add_argument("--workers", type=int, default=None, metavar="N", help="planning threads (default: cores)")
    p.add_argument("--queue-size", type=int, default=None, metavar="N", help="waiting requests before 'overloaded'")
    p.add_argument("--instance-id", type=key_chunk, default=None, metavar="ID", help="id in the liveliness token")
    p.add_argument("--warm-up", action="store_true", help="plan every station pair into the cache first")
    add_progress_argument(p)
    p.add_argument(
        "--log-level", choices=["debug", "info", "warning", "error"], default=None, help="log level (default: info)"
    )
    p.add_argument(
        "--log-format", choices=["text", "json"], default=None, help="log lines as text (default) or JSON objects"
    )
    p.add_argument(
        "--metrics-port", type=int, default=None, metavar="N",
        help="serve Prometheus metrics on http://HOST:N/metrics (HOST: --metrics-host)",
    )
    p.add_argument(
        "--metrics-host", default=None, metavar="HOST",
        help="address the metrics server binds (default 127.0.0.1; it has no authentication, see docs/security.md)",
    )
    p.add_argument(
        "--reservations", default=None, metavar="URL",
        help="traffic reservation store: sqlite:///FILE or postgresql://... (default: embedded, under --state-dir)",
    )
    p.add_argument(
        "--state-dir", default=None, metavar="DIR",
        help="directory of the service's state: the embedded reservations.sqlite (default: in memory only)",
    )
    p.set_defaults(func=run_serve)
