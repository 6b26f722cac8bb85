"""The one progress bar of long CLI work (compare, bench, warm, ``serve --warm-up``): tqdm on
stderr, shown only when that stream is a terminal and ``--no-progress`` was not given.

``progress(...)`` returns a ``tqdm``: iterate over it, or call ``update(n)`` / ``set_postfix_str``
and ``close()`` (or use it as a context manager). Disabled, it is tqdm's pass-through: it prints
nothing and costs next to nothing, so callers never branch on whether a bar is shown.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import logging
import os
import sys
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING, Any, TextIO

if TYPE_CHECKING:
    from tqdm import tqdm


def is_terminal(stream: TextIO | None = None) -> bool:
    """True when ``stream`` (stderr by default) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def _zero_width(stream: TextIO) -> bool:
    """A terminal that reports 0 columns (a fresh pseudo-terminal): tqdm would draw nothing on it."""
    try:
        return os.get_terminal_size(stream.fileno()).columns == 0
    except (AttributeError, OSError, ValueError, io.UnsupportedOperation):
        return False


def progress(
    iterable: Iterable[Any] | None = None,
    *,
    total: int | None = None,
    desc: str | None = None,
    unit: str = "it",
    enabled: bool = True,
    stream: TextIO | None = None,
) -> tqdm:
    """A progress bar over ``iterable`` (or of ``total`` steps) on ``stream`` (stderr by default),
    drawn only if ``enabled`` and the stream is a terminal."""
    from tqdm import tqdm  # lazily: building the CLI parser (add_progress_argument) must stay cheap

    stream = sys.stderr if stream is None else stream
    shown = enabled and is_terminal(stream)
    unsized = shown and _zero_width(stream)
    return tqdm(
        iterable,
        total=total,
        desc=desc,
        unit=unit,
        file=stream,
        disable=not shown,
        ncols=80 if unsized else None,
        nrows=24 if unsized else None,
        dynamic_ncols=not unsized,
        mininterval=0.2,
    )


def progress_factory(enabled: bool = True, stream: TextIO | None = None) -> Any:
    """``progress`` with ``enabled`` and ``stream`` bound: what a command hands to code that may
    not import the service (``corridor.tools``), as ``args.progress``."""

    def bound(iterable: Iterable[Any] | None = None, **options: Any) -> tqdm:
        return progress(iterable, enabled=enabled, stream=stream, **options)

    return bound


@contextlib.contextmanager
def logging_to_bar(bar: tqdm, *loggers: logging.Logger) -> Iterator[None]:
    """While a bar is drawn, log lines of ``loggers`` that go to stderr/stdout are written above it
    (instead of through it); without a drawn bar, nothing changes."""
    if bar.disable:
        yield
        return
    from tqdm.contrib.logging import logging_redirect_tqdm

    with logging_redirect_tqdm(loggers=list(loggers) or None):
        yield


def progress_steps(
    items: Iterable[Any],
    *,
    desc: str,
    unit: str = "step",
    enabled: bool = True,
    loggers: Iterable[logging.Logger] = (),
    stream: TextIO | None = None,
) -> Iterator[Any]:
    """Iterate ``items`` under a progress bar; meanwhile log lines of ``loggers`` are written above
    the bar. One call in a command's loop: ``for item in progress_steps(items, desc=...)``."""
    total = len(items) if hasattr(items, "__len__") else None  # type: ignore[arg-type]
    bar = progress(items, total=total, desc=desc, unit=unit, enabled=enabled, stream=stream)
    with bar, logging_to_bar(bar, *loggers):
        yield from bar


def add_progress_argument(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: never draw a progress bar (the bar is drawn only on a terminal anyway)."""
    parser.add_argument(
        "--no-progress", action="store_true", help="no progress bar (one is drawn only when stderr is a terminal)"
    )
