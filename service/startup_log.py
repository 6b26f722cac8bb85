"""Start-up visibility: a log line when numba starts compiling a kernel (a cold numba cache spends
tens of seconds there) and a summary of what was compiled, so a first start never goes silent.

``with compile_log(log) as stats: ...`` logs ``compiling numba kernel <module>.<function>`` for
every kernel compiled at the outermost level (the kernels it calls compile inside it) and counts
them; kernels loaded from the numba cache fire no event.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TextIO


@dataclass
class CompileStats:
    """Kernels compiled (outermost) while the log was installed and the seconds spent on them."""

    kernels: list[str] = field(default_factory=list)
    seconds: float = 0.0


def _kernel_name(dispatcher: object) -> str:
    func = getattr(dispatcher, "py_func", None)
    module = getattr(func, "__module__", "?").removeprefix("corridor.")
    return f"{module}.{getattr(func, '__qualname__', '?')}"


@contextlib.contextmanager
def compile_log(log: logging.Logger) -> Iterator[CompileStats]:
    """Log each outermost numba compilation while the block runs; yields its CompileStats."""
    from numba.core import event

    stats = CompileStats()
    local = threading.local()

    class _Listener(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            depth = getattr(local, "depth", 0)
            local.depth = depth + 1
            if depth == 0:
                local.began = time.perf_counter()
                name = _kernel_name(ev.data.get("dispatcher"))
                stats.kernels.append(name)
                log.info("compiling numba kernel %s (the numba cache has no entry for it)", name)

        def on_end(self, ev: event.Event) -> None:
            local.depth = getattr(local, "depth", 1) - 1
            if local.depth == 0:
                stats.seconds += time.perf_counter() - local.began

    listener = _Listener()
    event.register("numba:compile", listener)
    try:
        yield stats
    finally:
        event.unregister("numba:compile", listener)


def summary(stats: CompileStats, seconds: float, what: str) -> str:
    """One line: how long ``what`` took and how much of it was numba compilation."""
    if not stats.kernels:
        return f"{what} in {seconds:.2f} s (numba kernels loaded from the cache)"
    return (
        f"{what} in {seconds:.2f} s: compiled {len(stats.kernels)} numba kernels in {stats.seconds:.1f} s "
        "(cached for the next start)"
    )


@contextlib.contextmanager
def first_compile_notice(stream: TextIO | None = None, what: str = "the planner's numba kernels") -> Iterator[None]:
    """While the block runs, write one line to ``stream`` (stderr) when numba starts compiling the
    first kernel, so a first CLI run on an empty numba cache does not sit silent for seconds."""
    import sys

    from numba.core import event

    out = sys.stderr if stream is None else stream
    said = threading.Event()

    class _Notice(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            if not said.is_set():
                said.set()
                with contextlib.suppress(OSError, ValueError):  # a closed stderr: say nothing
                    out.write(f"note: compiling {what} (a first run: seconds; they are cached for later runs)\n")
                    out.flush()

        def on_end(self, ev: event.Event) -> None:
            pass

    listener = _Notice()
    event.register("numba:compile", listener)
    try:
        yield
    finally:
        event.unregister("numba:compile", listener)
