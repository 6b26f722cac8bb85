"""Service settings: pydantic-settings, from defaults < settings file < ``CORRIDOR_*`` env < flags.

The settings file is YAML or JSON (``--settings FILE`` or ``CORRIDOR_SETTINGS``). Every field
below may be set in the environment as ``CORRIDOR_<FIELD>`` (any case); list fields take a
JSON list or a comma-separated string, ``zenoh_options`` a JSON object. Zenoh itself is
configured only through ``zenoh.Config`` (a JSON5 file and/or ``PATH: value`` options), so TLS,
access control and router endpoints are configuration, not code.

``ServiceSettings(...)`` is exactly the given values over the defaults (what Python callers and
tests build); ``load_settings`` adds the settings file and the environment beneath them.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from contextvars import ContextVar
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_settings import (
    BaseSettings,
    InitSettingsSource,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
)

from corridor.core.errors import InputError

if TYPE_CHECKING:
    from corridor.core.plant import CacheLimits

ENV_PREFIX = "CORRIDOR_"

#: The settings file's values while ``load_settings`` builds a ServiceSettings; None otherwise
#: (then only the values given to the constructor count, over the defaults).
_FILE_VALUES: ContextVar[dict[str, Any] | None] = ContextVar("corridor_settings_file", default=None)


class ServiceSettings(BaseSettings):
    """Every tunable of ``corridor serve``; the defaults suit the embedded plant on 2 cores."""

    model_config = SettingsConfigDict(
        env_prefix=ENV_PREFIX,
        case_sensitive=False,
        extra="forbid",
        validate_assignment=True,
        enable_decoding=False,  # list and dict fields from the environment go to the validators below
    )

    plants: list[str] = Field(default_factory=list, description="plant files; empty = the default plant")
    mode: Literal["peer", "client", "router"] | None = Field(
        None, description="Zenoh session mode; unset: the Zenoh config file's mode, else peer"
    )
    connect: list[str] = Field(default_factory=list, description="Zenoh endpoints to connect to")
    listen: list[str] = Field(default_factory=list, description="Zenoh endpoints to listen on")
    zenoh_config: str | None = Field(None, description="a Zenoh JSON5 configuration file")
    zenoh_options: dict[str, Any] = Field(
        default_factory=dict, description="extra Zenoh options as {path: value}, inserted after the file"
    )
    multicast_scouting: bool | None = Field(
        None, description="force scouting/multicast/enabled; None leaves Zenoh's default or the file's value"
    )
    instance_id: str | None = Field(None, description="liveliness-token id; default host-pid-random")
    workers: int = Field(0, ge=0, le=256, description="planning threads; 0 = number of usable cores")
    queue_size: int = Field(64, ge=1, le=100_000, description="waiting plan requests before 'overloaded'")
    queue_per_client: int = Field(
        0,
        ge=0,
        le=100_000,
        description="waiting plan requests one client may hold; 0 = an equal share of queue_size per active client",
    )
    default_timeout: float = Field(5.0, gt=0, description="deadline (s) when a request gives none")
    max_timeout: float = Field(30.0, gt=0, description="largest timeout a request may ask for (seconds)")
    max_payload_bytes: int = Field(1_048_576, ge=64, description="largest accepted request payload")
    max_obstacles: int = Field(64, ge=0, description="obstacles per request")
    max_polygon_points: int = Field(64, ge=3, description="points per polygon obstacle")
    max_poses_per_reply: int = Field(20_000, ge=2, description="poses in one reply path")
    state_max_bytes: int = Field(1_048_576, ge=64, description="largest fleet-state payload (bytes, before decoding)")
    state_max_note_bytes: int = Field(4096, ge=0, description="largest fleet-state note (UTF-8 bytes)")
    state_future_s: float = Field(
        300.0, gt=0, description="how far (s) a fleet state's seq (wall-clock ns) may be ahead of this clock"
    )
    max_shared_bytes: int = Field(
        262_144, ge=1024, description="largest SharedPlan taken in from another instance (bytes)"
    )
    cache_max_entries: int = Field(4096, ge=0, description="plan cache entries (0 disables the plan cache)")
    cache_max_bytes: int = Field(256 * 1024 * 1024, ge=0, description="plan cache size (encoded bytes)")
    leg_cache_max_entries: int = Field(16_384, ge=0, description="leg cache entries (0 disables it)")
    leg_cache_max_bytes: int = Field(256 * 1024 * 1024, ge=0, description="leg cache size (pose array bytes)")
    field_cache_max_entries: int = Field(4096, ge=0, description="heuristic fields of request goals kept per vehicle")
    field_cache_max_bytes: int = Field(
        256 * 1024 * 1024, ge=0, description="bytes of heuristic fields of request goals kept per vehicle"
    )
    fixed_field_cache_max_bytes: int = Field(
        512 * 1024 * 1024, ge=0, description="bytes of heuristic fields of the plant's fixed goals kept per vehicle"
    )
    obstacle_sets_max_entries: int = Field(
        4, ge=0, description="collision checkers for request obstacle sets kept per vehicle"
    )
    obstacle_sets_max_bytes: int = Field(
        512 * 1024 * 1024, ge=0, description="bytes of collision checkers for request obstacle sets kept per vehicle"
    )
    obstacle_field_cache_max_entries: int = Field(
        32, ge=0, description="heuristic fields on obstacle lattices kept per vehicle"
    )
    vda_deviation_xy: float = Field(0.1, ge=0, description="allowedDeviationXY (m) of the nodes of VDA 5050 orders")
    vda_deviation_theta: float = Field(
        0.1, ge=0, le=3.141592654, description="allowedDeviationTheta (rad) of the nodes of VDA 5050 orders"
    )
    vda_manufacturer: str = Field("corridor", description="manufacturer of VDA 5050 orders a request names none for")
    vda_serial_number: str = Field("", description="serialNumber of VDA 5050 orders a request names none for")
    vda_node_to_node: float | None = Field(
        None, ge=0.005, description="chord deviation (m) of all VDA 5050 orders, node-to-node vehicles"
    )
    obstacle_field_cache_max_bytes: int = Field(
        128 * 1024 * 1024, ge=0, description="bytes of heuristic fields on obstacle lattices kept per vehicle"
    )
    memo_max_entries: int = Field(4096, ge=0, description="request payloads remembered per plant (0 = off)")
    memo_max_bytes: int = Field(
        64 * 1024 * 1024, ge=0, description="bytes of remembered request payloads per plant (with templates)"
    )
    memo_max_payload_bytes: int = Field(
        4096, ge=0, description="largest request payload the memo remembers (bigger ones are decoded each time)"
    )
    max_request_id_chars: int = Field(
        1_048_576, ge=1, description="longest request_id a request may carry (echoed in replies and records)"
    )
    plant_memo_max_entries: int = Field(
        16_384, ge=0, description="zone routes, corridor runs and joined lane pieces each plant keeps (each memo)"
    )
    plant_memo_max_bytes: int = Field(64 * 1024 * 1024, ge=0, description="bytes of each of those plant memos")
    prepared_leg_max_bytes: int = Field(
        256 * 1024 * 1024, ge=0, description="bytes of prepared roadmap legs kept per vehicle"
    )
    prepare: Literal["before_ready", "background", "lazy"] = Field(
        "background",
        description="heuristic fields of every fixed goal: before 'ready' (on all workers), on one "
        "background thread after 'ready', or only on demand",
    )
    warm_kernels: bool = Field(True, description="plan one station pair before 'ready' (numba JIT / cache load)")
    warm_up: bool = Field(False, description="plan every ordered station pair into the cache before 'ready'")
    progress: bool = Field(
        True, description="draw the warm-up's progress bar when stderr is a terminal and the log format is text"
    )
    publish_records: bool = Field(True, description="publish one RequestRecord per plan request")
    drain_timeout: float = Field(10.0, ge=0, description="seconds to finish in-flight requests on shutdown")
    share_grace_s: float = Field(
        1.0, ge=0, le=60, description="seconds a newly seen instance and the one that owned its share of "
        "plain gets on corridor/<p>/plan both answer them (duplicates rather than losses)",
    )
    log_level: Literal["debug", "info", "warning", "error"] = Field("info", description="service log level")
    log_format: Literal["text", "json"] = Field("text", description="log lines as text or as one JSON object each")
    metrics_port: int | None = Field(
        None, ge=0, le=65535, description="serve Prometheus text on this port (/metrics); unset: no metrics server"
    )
    metrics_host: str = Field(
        "127.0.0.1", description="address the metrics server binds (loopback: the endpoint has no authentication)"
    )

    traffic_cell: float = Field(0.5, gt=0, description="traffic: side (m) of the grid cells reservations hold")
    traffic_margin_m: float = Field(0.10, ge=0, description="traffic: footprint inflation (m) of reserved cells")
    traffic_margin_s: float = Field(1.0, ge=0, description="traffic: safety margin (s) around every reserved window")
    traffic_horizon_s: float = Field(
        600.0, gt=0, description="traffic: longest wait (s) a reserved plan may be scheduled with before 'blocked'"
    )
    reservations: str | None = Field(
        None, description="reservation store: sqlite:///FILE or postgresql://...; unset: embedded, under state_dir"
    )
    state_dir: str | None = Field(
        None, description="directory of the service's state (the embedded reservations.sqlite); unset: in memory"
    )

    @field_validator("plants", "connect", "listen", mode="before")
    @classmethod
    def _split_list(cls, value: Any) -> Any:
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                return json.loads(text)
            return [part.strip() for part in text.split(",") if part.strip()]
        return value

    @field_validator("zenoh_options", mode="before")
    @classmethod
    def _parse_options(cls, value: Any) -> Any:
        if isinstance(value, str):
            return json.loads(value) if value.strip() else {}
        return value

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """Sources, the first winning: flags (the constructor's values), environment, settings file."""
        file_values = _FILE_VALUES.get()
        if file_values is None:
            return (init_settings,)
        return (init_settings, env_settings, InitSettingsSource(settings_cls, init_kwargs=file_values))

    @model_validator(mode="after")
    def _check_timeouts(self) -> ServiceSettings:
        if self.default_timeout > self.max_timeout:
            raise ValueError(
                f"default_timeout ({self.default_timeout}) must be <= max_timeout ({self.max_timeout})"
            )
        return self

    def cache_limits(self) -> CacheLimits:
        """The per-vehicle cache limits of every plant this service loads."""
        from corridor.core.plant import CacheLimits  # lazily: the planning core loads numba
        return CacheLimits(
            field_entries=self.field_cache_max_entries,
            field_bytes=self.field_cache_max_bytes,
            fixed_field_bytes=self.fixed_field_cache_max_bytes,
            obstacle_sets=self.obstacle_sets_max_entries,
            obstacle_set_bytes=self.obstacle_sets_max_bytes,
            obstacle_fields=self.obstacle_field_cache_max_entries,
            obstacle_field_bytes=self.obstacle_field_cache_max_bytes,
            prepared_leg_bytes=self.prepared_leg_max_bytes,
            zone_route_entries=self.plant_memo_max_entries,
            zone_route_bytes=self.plant_memo_max_bytes,
        )

    def worker_count(self) -> int:
        """Planning threads: ``workers`` or the number of cores this process may use."""
        if self.workers:
            return self.workers
        try:
            return max(1, len(os.sched_getaffinity(0)))
        except AttributeError:  # pragma: no cover - not Linux
            return max(1, os.cpu_count() or 1)

    def progress_bars(self) -> bool:
        """Whether long work (``warm_up``) may draw a progress bar: ``progress`` and text logs (JSON
        logs are read by a machine). The bar itself appears only when stderr is a terminal."""
        return self.progress and self.log_format == "text"


def read_settings_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The mapping in a YAML or JSON settings file; InputError (field ``settings``) if it cannot be read."""
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("settings", where, "settings file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("settings", where, f"cannot read settings file: {exc}") from None
    try:
        if where.endswith(".json"):
            data = json.loads(text)
        else:
            import yaml

            data = yaml.safe_load(text)
    except ValueError as exc:
        raise InputError("settings", where, f"not valid JSON: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - yaml.YAMLError and its kin: one line naming the file
        raise InputError("settings", where, f"not valid YAML: {' '.join(str(exc).split())}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError("settings", where, f"a settings file holds a mapping, got {type(data).__name__}")
    return data


def load_settings(
    file: str | os.PathLike[str] | None = None, *, overrides: Mapping[str, Any] | None = None
) -> ServiceSettings:
    """Validated ServiceSettings from defaults < the settings file (``file``, else
    ``$CORRIDOR_SETTINGS``) < the ``CORRIDOR_*`` environment < ``overrides`` (CLI flags; ``None``
    values are ignored). Errors name the field and the value (pydantic ValidationError, InputError)."""
    file = file or os.environ.get(ENV_PREFIX + "SETTINGS") or None
    token = _FILE_VALUES.set(read_settings_file(file) if file else {})
    try:
        return ServiceSettings(**{k: v for k, v in (overrides or {}).items() if v is not None})
    finally:
        _FILE_VALUES.reset(token)


def zenoh_config(settings: ServiceSettings) -> Any:
    """A ``zenoh.Config`` from the settings: the file (``zenoh_config``, else Zenoh's own
    ``ZENOH_CONFIG`` variable), then mode (only when set, or ``peer`` without a file),
    endpoints, scouting, then every option."""
    import zenoh

    config = zenoh.Config()
    config_file = settings.zenoh_config or os.environ.get("ZENOH_CONFIG") or None
    if config_file:
        try:
            config = zenoh.Config.from_file(config_file)
        except zenoh.ZError as exc:
            raise zenoh.ZError(f"zenoh_config {config_file!s}: {zenoh_error_text(exc)}") from None
    if settings.mode is not None or not config_file:  # a config file's own mode wins over our default
        config.insert_json5("mode", json.dumps(settings.mode or "peer"))
    if settings.connect:
        config.insert_json5("connect/endpoints", json.dumps(settings.connect))
    if settings.listen:
        config.insert_json5("listen/endpoints", json.dumps(settings.listen))
    if settings.multicast_scouting is not None:
        config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
    for path, value in settings.zenoh_options.items():
        config.insert_json5(path, json.dumps(value))
    return config


def zenoh_error_text(exc: Exception) -> str:
    """zenoh's error text in one line: position and reason, without Rust source locations."""
    import re

    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(exc).strip())
    lines = [line.strip(" |^-=") for line in text.splitlines()]
    where = next((line.strip("> ").strip() for line in lines if line.startswith(">")), "")
    reason = [line for line in lines if line and not line.startswith(">") and not line[0].isdigit()]
    summary = reason[-1] if reason else (lines[0] if lines else "unreadable")
    return f"{summary} (at {where})" if where else summary


def parse_cfg_option(option: str) -> tuple[str, Any]:
    """``PATH:VALUE`` (as zenoh-cli's ``--cfg``) -> (path, JSON value or the raw string)."""
    path, sep, value = option.partition(":")
    if not sep or not path:
        raise ValueError(f"--cfg {option!r}: expected PATH:VALUE, e.g. scouting/multicast/enabled:false")
    try:
        return path, json.loads(value)
    except ValueError:
        return path, value
