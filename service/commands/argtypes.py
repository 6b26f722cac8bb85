"""Value types of the command-line flags (argparse ``type=``): each refuses a bad value before the
command runs, with argparse's usage error (exit status 2, ``argument --flag: ... got 'value'``)."""

from __future__ import annotations

import argparse
import math
from typing import Any

#: Characters a plant or instance id may not hold: Zenoh's chunk separator, wildcards (``*``,
#: ``**``, ``$*``), the characters key expressions forbid (``?``, ``#``) and the separators of
#: selector parameters (``;``, ``=``), where an instance id also travels.
_NOT_IN_A_KEY_CHUNK = frozenset("/*$?#;=")


def _refuse(value: str, must: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(f"{must}, got {value!r}")


def seconds(text: str) -> float:
    """A time limit: a finite number of seconds > 0 (not nan, inf, 0 or negative)."""
    try:
        value = float(text)
    except ValueError:
        raise _refuse(text, "must be a number of seconds") from None
    if not (math.isfinite(value) and value > 0):
        raise _refuse(text, "must be a finite number of seconds > 0")
    return value


def _whole_number(text: str, least: int) -> int:
    must = f"must be a whole number >= {least}"
    try:
        value = int(text)
    except ValueError:
        raise _refuse(text, must) from None
    if value < least:
        raise _refuse(text, must)
    return value


def positive_int(text: str) -> int:
    """A count: a whole number >= 1."""
    return _whole_number(text, 1)


def seed(text: str) -> int:
    """A random seed: a whole number >= 0 (numpy refuses negative seeds)."""
    return _whole_number(text, 0)


def counts(text: str) -> str:
    """Comma-separated whole numbers >= 1 (``1,8,32``), handed on as that text."""
    try:
        values = [int(part) for part in text.split(",")]
    except ValueError:
        raise _refuse(text, "must be comma-separated whole numbers >= 1, e.g. 1,8,32") from None
    if min(values) < 1:
        raise _refuse(text, "must be comma-separated whole numbers >= 1, e.g. 1,8,32")
    return ",".join(str(v) for v in values)


def key_chunk(text: str) -> str:
    """A plant or instance id: one literal Zenoh key chunk, so not empty and without ``/``,
    wildcards (``*``, ``**``, ``$*``) or ``?``, ``#``, ``;``, ``=``."""
    if not text:
        raise _refuse(text, "must not be empty")
    bad = sorted(set(text) & _NOT_IN_A_KEY_CHUNK)
    if bad:
        shown = " ".join(repr(c) for c in bad)
        raise _refuse(text, f"must be one Zenoh key chunk without wildcards or separators (it holds {shown})")
    return text


def cfg_option(text: str) -> tuple[str, Any]:
    """``--cfg PATH:VALUE`` -> (path, JSON value or the raw string); whether Zenoh knows the path
    and takes the value is checked against the whole configuration when the command runs."""
    from corridor.service.settings import parse_cfg_option

    try:
        return parse_cfg_option(text)
    except ValueError:
        raise _refuse(text, "must be PATH:VALUE with a non-empty PATH, e.g. scouting/multicast/enabled:false") from None
