"""Start-up visibility: ``corridor warm`` fills the numba cache, a compiled kernel is logged as it
starts compiling, and ``corridor serve`` logs before each slow phase with the elapsed seconds."""

from __future__ import annotations

import json
import logging
import os
import subprocess
import sys
from pathlib import Path

import pytest

CORRIDOR = Path(sys.executable).with_name("corridor")


def test_compile_log_names_a_kernel_as_it_compiles(caplog) -> None:
    from numba import njit

    from corridor.service.startup_log import compile_log, summary

    @njit
    def add_one(x):
        return x + 1

    log = logging.getLogger("corridor.test.startup")
    with caplog.at_level(logging.INFO, logger="corridor.test.startup"), compile_log(log) as stats:
        assert add_one(41) == 42
        assert add_one(1) == 2  # already compiled: no second line
    lines = [r.getMessage() for r in caplog.records if "compiling numba kernel" in r.getMessage()]
    assert len(lines) == 1 and "add_one" in lines[0]
    assert len(stats.kernels) == 1 and stats.seconds > 0
    assert "compiled 1 numba kernels" in summary(stats, 1.0, "warm")


@pytest.mark.service
def test_warm_fills_the_numba_cache_and_logs_each_plan() -> None:
    cache = os.environ.get("NUMBA_CACHE_DIR")
    result = subprocess.run(
        [str(CORRIDOR), "warm", "--from", "13", "--to", "19"], capture_output=True, text=True, timeout=900
    )
    assert result.returncode == 0, result.stderr
    steps = ("[1/5] plan 13 -> 19 with roadmap", "with waypoint", "with hybrid_astar", "roadmap + obstacle")
    for step in (*steps, "[5/5] plan 13 -> 19 with roadmap + polygon obstacle"):
        assert step in result.stderr
    if cache:  # the polygon kernels a fleet state runs are cached too (the container smoke's failure)
        assert any(Path(cache).rglob("*grid_map._raster_polygons-*.nbi"))
    assert "corridor.warm: warm in " in result.stderr and "Traceback" not in result.stderr
    if cache:  # the kernels are in this cache now (compiled here or by an earlier run)
        assert any(Path(cache).rglob("*search_kernel-*.nbi"))


@pytest.mark.service
def test_serve_logs_each_slow_phase_with_elapsed_seconds() -> None:
    from support.logged_process import start_logged
    from support.service import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    served = start_logged([str(CORRIDOR), "serve", "-l", endpoint, "--no-multicast-scouting"], dict(os.environ))
    try:
        served.ready.wait(600)
    finally:
        served.stop(30)
    lines = list(served.lines)
    text = "".join(lines)
    assert " ready in " in text, text[-2000:]
    phases = ["starting: importing zenoh", "loading plant default_plant.yaml", "numba kernels: one plan", "warm in"]
    positions = [text.find(phase) for phase in phases]
    assert all(p >= 0 for p in positions) and positions == sorted(positions), text
    assert all("[+" in line and " s] corridor." in line for line in lines if " INFO " in line)


def _njit_functions(path: Path) -> list:
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [
        node for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef)
        and any("njit" in ast.unparse(d) for d in node.decorator_list)
    ]


def test_kernels_copy_arrays_without_slice_assignment() -> None:
    """``a[:n] = b`` (an array into a slice) in a kernel makes numba compile its shape-mismatch
    message (string formatting): 5-7 s of a cold start. Kernels copy with loops
    (``corridor.core.arrays.copy_rows``) or assign scalars."""
    import ast

    core = Path(__file__).resolve().parents[1] / "core"
    found = []
    for path in sorted(core.rglob("*.py")):
        for func in _njit_functions(path):
            for node in ast.walk(func):
                if not isinstance(node, ast.Assign):
                    continue
                for target in node.targets:
                    sliced = isinstance(target, ast.Subscript) and any(
                        isinstance(n, ast.Slice) for n in ast.walk(target.slice)
                    )
                    if sliced and not isinstance(node.value, ast.Constant):
                        found.append(f"{path.relative_to(core)}:{node.lineno} {func.name}: {ast.unparse(node)}")
    assert not found, "slice assignments in numba kernels:\n" + "\n".join(found)


def test_kernel_clock_is_perf_counter() -> None:
    """The search deadline clock (a cached intrinsic, not an objmode block compiled per process)
    reads time.perf_counter()'s clock."""
    import time

    from corridor.core.clock import check_clock, monotonic

    assert check_clock()
    before = time.perf_counter()
    time.sleep(0.05)
    assert monotonic() - before >= 0.05


def test_precompile_helper_only_for_an_empty_numba_cache(tmp_path, monkeypatch) -> None:
    """serve spawns the search-kernel helper only when the numba cache has no search kernel."""
    from corridor.service import precompile

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert not precompile.search_kernel_cached()
    index = tmp_path / "work" / "core" / "search" / "kernel.search_kernel-70.py311.nbi"
    index.parent.mkdir(parents=True)
    index.write_bytes(b"")
    assert precompile.search_kernel_cached()
    log = logging.getLogger("corridor.test.precompile")
    assert precompile.start(log) is False  # a warm cache: nothing spawned, join() returns at once
    precompile.join(log)


_RECORD_COMPILES = """
import json, sys
from numba.core import event

class Compiles(event.Listener):
    def __init__(self):
        self.stack, self.rows = [], []
    def on_start(self, ev):
        func = ev.data["dispatcher"].py_func
        self.stack.append(func.__module__ + "." + func.__qualname__)
    def on_end(self, ev):
        name = self.stack.pop()
        self.rows.append([name, self.stack[-1] if self.stack else None])

compiles = Compiles()
event.register("numba:compile", compiles)
from corridor.service import precompile
getattr(precompile, sys.argv[1])(wait=0.0)
print(json.dumps(compiles.rows))
"""


def _compiled_in_a_fresh_process(step: str, env: dict[str, str]) -> list[tuple[str, str | None]]:
    """(kernel, the kernel whose compile compiled it) for each numba compile of ``step``."""
    result = subprocess.run([sys.executable, "-c", _RECORD_COMPILES, step], capture_output=True, text=True, env=env,
                            timeout=900)
    assert result.returncode == 0, result.stderr
    return [tuple(row) for row in json.loads(result.stdout.strip().splitlines()[-1])]


@pytest.mark.service
def test_precompile_splits_the_kernels_between_two_processes(tmp_path) -> None:
    """The main process's share (map kernels, motion test, analytic expansion, the other kernels of
    a plan) and the helper's (Reeds-Shepp candidates, heuristic cost, the search kernel's small
    callees, then the search kernel) compile each kernel once between them: the helper loads the
    main share from the numba cache, and the search kernel, compiled last, compiles none of our
    kernels it calls (they are all cached or compiled ahead), so nothing waits on a second compile."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    main_share = _compiled_in_a_fresh_process("compile_main_share", env)
    main_names = {name for name, _by in main_share if name.startswith("corridor.")}
    assert {"corridor.core.search.analytic.analytic_completion", "corridor.core.collision.motion_free",
            "corridor.core.search.trace.trace_path"} <= main_names
    assert "corridor.core.search.kernel.search_kernel" not in main_names
    assert "corridor.core.field_search.expand_all" not in main_names  # no first plan needs it: the helper's, later
    assert not any(name.startswith("corridor.core.traffic.") for name in main_names)
    stamps = {p: p.stat().st_mtime_ns for p in tmp_path.rglob("*.nbi")}

    helper = _compiled_in_a_fresh_process("compile_search_kernel", env)
    ours = [(name, by) for name, by in helper if name.startswith("corridor.")]
    kernel = "corridor.core.search.kernel.search_kernel"
    assert kernel in {name for name, _by in ours}
    names_in_order = [name for name, by in ours if by is None]
    assert names_in_order.index("corridor.core.field_search.expand_all") > names_in_order.index(kernel)
    # the traffic scheduler's cell kernels: no first plan needs them, the helper's after the search kernel
    assert names_in_order.index("corridor.core.traffic.cells._touched") > names_in_order.index(kernel)
    assert not main_names & {name for name, _by in ours}, sorted(main_names & {name for name, _by in ours})
    assert [name for name, by in ours if by == kernel] == [], "the search kernel compiled kernels it calls"
    assert all(p.stat().st_mtime_ns == stamp for p, stamp in stamps.items())  # loaded, not compiled again
    names = {p.name.split("-")[0] for p in tmp_path.rglob("*.nbi")}
    assert {"kernel.search_kernel", "field_search.field_value", "trace.trace_path"} <= names


@pytest.mark.service
def test_a_first_plan_compiles_outside_the_search_time_limit(tmp_path) -> None:
    """On an empty numba cache (no helper, CORRIDOR_PRECOMPILE=0) ``corridor plan`` compiles the
    search kernel inside its first search; the compiling does not count against the leg's
    ``max_planning_time`` (it used to time out after 64 expansions), and the run says it compiles."""
    import yaml

    from corridor.core.plant.load import default_plant_path

    source = default_plant_path()
    doc = yaml.safe_load(source.read_text())
    doc["map"] = str(source.parent / doc["map"])
    doc["vehicles"][0]["search"] = {"max_planning_time": 1.0}  # less than compiling the kernel takes
    plant = tmp_path / "plant.yaml"
    plant.write_text(yaml.safe_dump(doc))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), CORRIDOR_PRECOMPILE="0")
    argv = [str(Path(sys.executable).with_name("corridor")), "plan", "--plant", str(plant), "--from", "13",
            "--to", "19", "--algorithm", "hybrid_astar"]
    first = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=900)
    assert first.returncode == 0, first.stderr
    assert "note: compiling the planner's numba kernels" in first.stderr
    again = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert again.returncode == 0 and "compiling" not in again.stderr, again.stderr


_WHERE_NUMBA_WRITES = """
import json
from corridor.core import collision, distance, heuristic, reeds_shepp
from corridor.core.search import analytic, kernel
from corridor.service import precompile

kernels = [distance.obstacle_distance, collision._row_prefix, heuristic.lattice_weights, reeds_shepp.rs_candidates,
           collision.motion_free, analytic.analytic_completion, kernel.search_kernel]
print(json.dumps({"written": [k._cache._cache_path for k in kernels],
                  "searched": [str(d) for d in precompile._cache_dirs()]}))
"""


@pytest.mark.parametrize("numba_cache_dir", [False, True])
@pytest.mark.service
def test_precompile_looks_for_kernels_where_numba_writes_them(tmp_path, numba_cache_dir: bool) -> None:
    """Each side of the split waits for kernels the other puts into the numba cache: it must look
    where numba writes their index files, with NUMBA_CACHE_DIR and without it (next to each
    source: a README first start waited its full timeout for kernels it never found)."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    if numba_cache_dir:
        env["NUMBA_CACHE_DIR"] = str(tmp_path)
    result = subprocess.run([sys.executable, "-c", _WHERE_NUMBA_WRITES], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout.strip().splitlines()[-1])
    searched = [Path(d).resolve() for d in found["searched"]]
    for written in found["written"]:
        assert any(Path(written).resolve().is_relative_to(d) for d in searched), (written, searched)


@pytest.mark.service
def test_waiting_for_the_helper_stops_when_it_is_gone(tmp_path, monkeypatch) -> None:
    """A helper that died leaves nothing to wait for: the main process stops waiting at once
    (then compiles the kernel itself) instead of sitting out the 60 s timeout."""
    import time

    from corridor.service import precompile

    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    log = logging.getLogger("corridor.test.precompile")
    assert precompile.start(log)
    try:
        precompile._helper.kill()  # noqa: SLF001
        precompile._helper.wait(30)  # noqa: SLF001
        began = time.perf_counter()
        assert precompile._wait_cached(("never.compiled",), 30.0) is False  # noqa: SLF001
        assert time.perf_counter() - began < 1.0
    finally:
        precompile.abandon()


def test_plans_give_kernels_no_read_only_arrays(default_plant) -> None:
    """A plan hands numba no read-only array (the plant's shared lane pieces are read-only): numba
    compiles a separate specialisation for one, which the precompile split does not cover, so a
    cold service would compile it inside its first request (1-3 s after 'ready')."""
    import math

    import numpy as np
    from numba.core import types
    from numba.core.registry import CPUDispatcher

    import corridor.core.collision
    import corridor.core.grid_map
    import corridor.core.path
    import corridor.core.search.trace
    from corridor.core.planners import plan_route, route_request

    plant = default_plant
    prof = plant.profile()
    ids = sorted(plant.stations)
    rng = np.random.default_rng(30)
    poses = []
    while len(poses) < 6:
        x, y = rng.uniform(0, plant.grid.width_m), rng.uniform(0, plant.grid.height_m)
        pose = (float(x), float(y), float(rng.uniform(-math.pi, math.pi)))
        if prof.checker.pose_free(*pose) and plant.area_of(x, y) is not None:
            poses.append(pose)
    pairs = [("13", "19"), (ids[0], ids[-1]), (ids[2], ids[-3]), *zip(poses[::2], poses[1::2], strict=True)]
    for a, b in pairs:
        for algorithm in ("roadmap", "waypoint", "hybrid_astar"):
            plan_route(plant, route_request(a, b, algorithm))
    kernels = [obj for module in (corridor.core.path, corridor.core.collision, corridor.core.grid_map,
                                  corridor.core.search.trace)
               for obj in vars(module).values() if isinstance(obj, CPUDispatcher)]
    assert len(kernels) > 10
    at_load = {"_row_prefix", "obstacle_distance"}  # take the plant's read-only grid while it loads, before 'ready'
    read_only = [(k.py_func.__name__, sig) for k in kernels if k.py_func.__name__ not in at_load
                 for sig in k.signatures if any(isinstance(t, types.Array) and not t.mutable for t in sig)]
    assert not read_only
