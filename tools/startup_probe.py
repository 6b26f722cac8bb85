"""Measure ``corridor serve`` start-up as a user sees it: seconds from spawn to the first log line,
to the ready line and to the first answered plan (13 -> 19, roadmap), and the CPU seconds (user +
sys of the service's process tree: its helper processes, waited for or still running) spent until
that answer, with an empty numba cache (cold) and then with the cache that start left (warm; the
cold service is stopped once its compile helper has also cached the kernels no first plan needs).

``--clone`` measures a fresh ``git clone`` of the checkout (no ``__pycache__``) installed with
``pip install -e . --no-deps`` into a new venv that takes its dependencies from this one;
``--before REV`` also measures a fresh clone checked out at REV before each run (A/B in one run).
``corridor bench startup`` runs it; ``python -m corridor.tools.startup_probe [--runs N]`` too."""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from .processes import free_port, stop_process

KEYS = ("first_line_s", "ready_s", "first_plan_s", "cpu_s")


def _stat_fields(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _cpu_seconds(pid: int) -> float:
    """user + sys of the process tree of ``pid``: itself with its waited-for children and every
    live descendant (a compile helper still running in the background), from /proc (nan where
    unavailable)."""
    if _stat_fields(pid) is None:
        return float("nan")
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        fields = _stat_fields(int(entry.name)) if entry.name.isdigit() else None
        if fields is not None:
            children.setdefault(int(fields[1]), []).append(int(entry.name))  # ppid
    ticks, todo = 0, [pid]
    while todo:
        current = todo.pop()
        fields = _stat_fields(current)
        if fields is not None:
            ticks += sum(int(v) for v in fields[11:15])  # utime stime cutime cstime
            todo.extend(children.get(current, []))
    return ticks / os.sysconf("SC_CLK_TCK")


_HELPER_STARTED = "compiling the search kernel in helper process"
_HELPER_ENDED = ("helper compiled its kernels", "kernel compile helper failed")


def measure(
    cache_dir: str, *, corridor: str | None = None, timeout: float = 600.0, echo: bool = False,
    settle: bool = False,
) -> dict[str, float]:
    """One start of ``corridor serve`` (``corridor``: the executable, default this venv's) with
    NUMBA_CACHE_DIR=cache_dir: seconds from spawn to the first log line, the ready line and the
    first ok plan reply (13 -> 19, roadmap), and ``cpu_s``, the service's CPU seconds until then.
    With ``settle``, the service is stopped only once its compile helper (if one started) has
    finished the kernels it compiles after ready, so the next start finds a full numba cache."""
    from corridor.clients.client import PlannerClient

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    exe = corridor or str(Path(sys.executable).with_name("corridor"))
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    began = time.perf_counter()
    proc = subprocess.Popen(
        [exe, "serve", "-l", endpoint, "--no-multicast-scouting"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    marks: dict[str, float] = {}
    helper_started, helper_ended = threading.Event(), threading.Event()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            now = time.perf_counter() - began
            marks.setdefault("first_line_s", now)
            if " ready in " in line:
                marks.setdefault("ready_s", now)
            if _HELPER_STARTED in line:
                helper_started.set()
            if any(text in line for text in _HELPER_ENDED):
                helper_ended.set()
            if echo:
                sys.stderr.write(f"[{now:6.2f}] {line}")

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    client = None
    try:
        while time.perf_counter() - began < timeout and proc.poll() is None:
            try:
                if client is None:  # opening fails until the service listens
                    client = PlannerClient("default", connect=endpoint, multicast_scouting=False, timeout=timeout)
                sent = time.perf_counter()
                reply = client.plan(13, 19, algorithm="roadmap", timeout=30.0)
            except Exception:  # noqa: BLE001 - nothing answers yet
                time.sleep(0.05)
                continue
            if reply.status == "ok":
                marks["first_plan_s"] = time.perf_counter() - began
                marks["cpu_s"] = _cpu_seconds(proc.pid)
                marks["plan_call_s"] = marks["first_plan_s"] - (sent - began)
                break
            time.sleep(0.05)
        if settle and helper_started.is_set():
            helper_ended.wait(max(0.0, timeout - (time.perf_counter() - began)))
    finally:
        if client is not None:
            client.close()
        stop_process(proc)
        reader.join(5)
    return marks


def fresh_clone(source: str | Path, into: Path, rev: str | None = None) -> str:
    """``git clone source`` into ``into/clone`` (checked out at ``rev``, default HEAD), a venv
    with this venv's packages on its path and ``pip install -e . --no-deps``; returns the clone's
    ``corridor`` executable."""
    clone = into / "clone"
    subprocess.run(["git", "clone", "-q", str(source), str(clone)], check=True)
    if rev:
        subprocess.run(["git", "-C", str(clone), "checkout", "-q", rev], check=True)
    venv = clone / ".venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    purelib = subprocess.run(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        check=True, capture_output=True, text=True,
    ).stdout.strip()
    Path(purelib, "_corridor_deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "-e", str(clone)], check=True)
    return str(venv / "bin" / "corridor")


def _checkout() -> Path:
    return Path(__file__).resolve().parents[1]


def _start_pair(corridor_rev: str | None, clone: bool, echo: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="corridor-startup-") as tmp:
        corridor = fresh_clone(_checkout(), Path(tmp), corridor_rev) if clone or corridor_rev else None
        cache = str(Path(tmp) / "numba-cache")
        load = os.getloadavg()[0]
        cold = measure(cache, corridor=corridor, echo=echo, settle=True)  # the warm start: a full cache
        cold["load"] = load
        load = os.getloadavg()[0]
        warm = measure(cache, corridor=corridor, echo=echo)
        warm["load"] = load
    return {"rev": corridor_rev or _head(), "cold": cold, "warm": warm}


def _head() -> str:
    """The checkout's short commit id (``HEAD`` outside a git checkout)."""
    command = ["git", "-C", str(_checkout()), "rev-parse", "--short", "HEAD"]
    done = subprocess.run(command, capture_output=True, text=True)
    return done.stdout.strip() or "HEAD"


def run_probe(
    runs: int = 3, *, clone: bool = False, echo: bool = False, before: str | None = None, progress: Any = None
) -> list[dict]:
    """``runs`` cold starts, each with a fresh numba cache (and a fresh clone with ``clone``),
    each followed by a warm start on the cache it left; with ``before``, a fresh clone at that
    revision is measured the same way ahead of each run. One dict (rev, cold, warm) per start pair.
    ``progress``: a progress-bar factory (``benchmark_report.progress_of``), one step per pair."""
    from .benchmark_report import progress_of

    pairs = [rev for _ in range(runs) for rev in ([before] if before else []) + [None]]
    bar = (progress or progress_of(None))(total=len(pairs), desc="bench startup", unit="start pair")
    results = []
    with bar:
        for rev in pairs:
            results.append(_start_pair(rev, clone, echo))
            last = results[-1]
            bar.write(f"{last['rev']}: " + "; ".join(_line(k, last[k]) for k in ("cold", "warm")))
            bar.update(1)
    return results


def _line(kind: str, marks: dict[str, float]) -> str:
    return f"{kind} " + ", ".join(f"{k} {marks.get(k, float('nan')):.1f}" for k in (*KEYS, "load"))


def markdown(results: list[dict], clone: bool, command: str) -> str:
    """The ``startup`` section of docs/benchmarks.md."""
    from corridor.tools.benchmark_report import machine_description

    nan = float("nan")
    lines = [
        "## Start-up (cold and warm numba cache)",
        "",
        f"`{command}` on {machine_description()}, {'fresh clones' if clone else 'this checkout'}; "
        "`corridor serve` from spawn to the first log line, the ready line and the first ok reply to "
        "`13 -> 19` roadmap; `cpu` is the service's user+sys seconds (with its compile helper) until "
        "that reply (its process tree: a helper still compiling in the background too); `load` the "
        "1-minute load average when the start began. Targets (issue 12): cold "
        "first plan <= 15 s, warm <= 2 s.",
        "",
        "| rev | cache | first line (s) | ready (s) | first plan (s) | cpu (s) | load |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    revs = list(dict.fromkeys(r["rev"] for r in results))
    for run in results:
        for kind in ("cold", "warm"):
            m = run[kind]
            cells = " | ".join(f"{m.get(k, nan):.2f}" for k in KEYS)
            lines.append(f"| {run['rev']} | {kind} | {cells} | {m['load']:.1f} |")
    for rev in revs:
        for kind in ("cold", "warm"):
            mine = [r for r in results if r["rev"] == rev]
            medians = [statistics.median(r[kind].get(k, nan) for r in mine) for k in KEYS]
            lines.append(f"| {rev} median | {kind} | " + " | ".join(f"{v:.2f}" for v in medians) + " | |")
    return "\n".join(lines) + "\n"


def run_startup_bench(args: argparse.Namespace) -> int:
    """``corridor bench startup``: run the probe, print the markdown, write the section."""
    from corridor.tools.benchmark_report import write_report

    command = (f"corridor bench startup --runs {args.runs}" + (" --clone" if args.clone else "")
               + (f" --before {args.before}" if args.before else ""))
    from .benchmark_report import progress_of

    bars = progress_of(args) if not args.echo else None  # --echo prints the service's log instead
    results = run_probe(args.runs, clone=args.clone, echo=args.echo, before=args.before, progress=bars)
    text = markdown(results, args.clone, command)
    print(text)
    written = write_report("startup", text, args)
    if written:
        print(f"wrote section 'startup' of {written}")
    return 0 if all("first_plan_s" in run["cold"] for run in results if run["rev"] != args.before) else 1


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The probe's options (shared by ``corridor bench startup`` and ``python -m``)."""
    parser.add_argument("--runs", type=int, default=3, help="cold starts, each with an empty numba cache (default 3)")
    parser.add_argument("--clone", action="store_true", help="measure a fresh git clone of this checkout")
    parser.add_argument("--echo", action="store_true", help="print the service's log with timestamps")
    parser.add_argument("--before", default=None, metavar="REV",
                        help="also measure a fresh clone at git revision REV before each run (A/B)")


def main() -> int:
    from corridor.tools.benchmark_report import add_output_arguments

    parser = argparse.ArgumentParser(description=__doc__)
    add_arguments(parser)
    add_output_arguments(parser)
    return run_startup_bench(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
