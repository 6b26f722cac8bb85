"""Write benchmark results into ``docs/benchmarks.md`` as named sections.

Each benchmark owns one section delimited by ``<!-- name:begin -->`` / ``<!-- name:end -->``;
re-running a benchmark replaces its section and leaves the others alone.
"""

from __future__ import annotations

import os
import platform
import re
from pathlib import Path


def default_report_path() -> Path:
    """``docs/benchmarks.md`` of the source checkout (or ``$CORRIDOR_BENCH_REPORT``)."""
    env = os.environ.get("CORRIDOR_BENCH_REPORT")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[1] / "docs" / "benchmarks.md"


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


def write_section(name: str, markdown: str, path: Path | None = None) -> Path:
    """Replace (or append) section ``name`` of the benchmark report with ``markdown``."""
    report = path or default_report_path()
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    block = f"{begin}\n{markdown.rstrip()}\n{end}"
    header = "# Benchmarks\n\nWritten by `corridor bench` and `corridor compare`.\n"
    text = report.read_text() if report.exists() else header
    pattern = re.compile(re.escape(begin) + r".*?" + re.escape(end), re.DOTALL)
    text = pattern.sub(lambda _m: block, text) if pattern.search(text) else text.rstrip() + "\n\n" + block + "\n"
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(text)
    return report
