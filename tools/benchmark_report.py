"""Write benchmark results into a markdown report as named sections.

Each benchmark owns one section delimited by ``<!-- name:begin -->`` / ``<!-- name:end -->``;
re-running a benchmark replaces its section and leaves the others alone. The report is the file
the user names (``--output FILE``, else ``$CORRIDOR_BENCH_REPORT``); without one the benchmarks
only print. Nothing is written inside the installed package: the repository's
``docs/benchmarks.md`` is refreshed with ``--output docs/benchmarks.md`` from the checkout.
"""

from __future__ import annotations

import os
import platform
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any


def progress_of(args: object) -> Callable[..., Any]:
    """The progress-bar factory the CLI hands a benchmark as ``args.progress``
    (``corridor.service.progress``: tqdm on stderr when it is a terminal, ``--no-progress``), else
    one that draws nothing (a benchmark run from Python)."""
    factory = getattr(args, "progress", None)
    if factory is not None:
        return factory

    def silent(iterable: Any = None, **options: Any) -> Any:
        from tqdm import tqdm

        return tqdm(iterable, disable=True, **options)

    return silent


def report_path(output: str | os.PathLike[str] | None = None) -> Path | None:
    """Where a benchmark writes its section: ``output`` (``--output``), else
    ``$CORRIDOR_BENCH_REPORT``, else None (print only)."""
    chosen = output or os.environ.get("CORRIDOR_BENCH_REPORT") or None
    return Path(chosen) if chosen else None


def add_output_arguments(parser: object) -> None:
    """``--output FILE`` and ``--no-write`` for a benchmark command (an argparse parser)."""
    parser.add_argument(  # type: ignore[attr-defined]
        "--output",
        default=None,
        metavar="FILE",
        help="markdown report to update (its section only); default $CORRIDOR_BENCH_REPORT, else print only",
    )
    parser.add_argument(  # type: ignore[attr-defined]
        "--no-write", action="store_true", help="print only, even with --output or $CORRIDOR_BENCH_REPORT"
    )


def write_report(name: str, markdown: str, args: object) -> Path | None:
    """Write section ``name`` to the report the command's ``--output`` / ``--no-write`` (or the
    environment) names; returns the file written, None when there is none."""
    if getattr(args, "no_write", False):
        return None
    path = report_path(getattr(args, "output", None))
    return write_section(name, markdown, path) if path is not None else None


def machine_description() -> str:
    """One line describing this machine: CPU model, cores, memory, Python and numba versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = f", {int(line.split()[1]) / 1024 / 1024:.0f} GiB RAM"
                break
    except OSError:
        pass
    try:
        import numba

        nb = f", numba {numba.__version__}"
    except ImportError:  # pragma: no cover
        nb = ""
    return f"{cpu}, {os.cpu_count()} cores{mem}, Python {platform.python_version()}{nb}"


def write_section(name: str, markdown: str, path: str | os.PathLike[str]) -> Path:
    """Replace (or append) section ``name`` of the markdown report ``path`` with ``markdown``."""
    report = Path(path)
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{markdown.rstrip()}\n{end}"
    header = "# Benchmarks\n\nWritten by `corridor bench` and `corridor compare`.\n"
    text = report.read_text() if report.exists() else header
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
    text = pattern.sub(lambda _m: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text)
    return report
