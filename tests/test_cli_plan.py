"""``corridor plan / plant show / validate / compare``: outputs, exit codes, messages."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import msgspec
import pytest
import yaml
from support.small_plant import small_plant_file

from corridor.schemas.wire import PlanReply
from corridor.service.cli import main


@pytest.fixture(scope="module")
def small(small_plant_path) -> Path:
    return small_plant_path


def test_plan_13_to_19_plots_a_png(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out.png"
    assert main(["plan", "--from", "13", "--to", "19", "--plot", str(out)]) == 0
    text = capsys.readouterr().out
    assert "roadmap on plant default" in text and "corridor" in text and "entry" in text
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000


def test_plan_json_is_a_plan_reply(small: Path, capsys) -> None:
    argv = ["--from", "1", "--to", "2", "--algorithm", "waypoint", "--json", "--poses", "sampled"]
    assert main(["plan", "--plant", str(small), *argv]) == 0
    reply = msgspec.json.decode(capsys.readouterr().out, type=PlanReply)
    assert reply.status == "ok" and reply.algorithm == "waypoint" and reply.plant == "small"
    assert reply.plant_version and reply.vehicle == "forklift" and reply.error is None
    assert [p.kind for p in reply.parts][0] == "exit" and reply.parts[-1].kind == "entry"
    assert reply.parts[-1].end == len(reply.path)
    assert {p.direction for p in reply.path} == {1, -1}
    assert reply.metrics.length > 10 and reply.metrics.max_curvature <= 1 / 1.6 * 1.05
    assert reply.timing.legs and "hybrid_astar" in reply.timing.phases


@pytest.mark.parametrize(
    ("args", "code", "said"),
    [
        (["--from", "1", "--to", "42"], "unknown_station", "--to '42'"),
        (["--from", "1", "--to", "2", "--profile", "truck"], "unknown_vehicle", "--profile 'truck'"),
        (["--from", "13.0,7.0,0", "--to", "2"], "in_collision", "--from '13.0,7.0,0'"),
        (["--from=-3,1,0", "--to", "2"], "out_of_map", "--from '-3,1,0'"),
        (["--from", "1,2,x", "--to", "2"], "bad_request", "--from '1,2,x'"),
    ],
)
def test_plan_bad_input_exits_2_with_one_line(small: Path, capsys, args, code, said) -> None:
    """One ``error:`` line in CLI words: the flag and its value, the wire code when it tells more."""
    rc = main(["plan", "--plant", str(small), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith(f"error: {said}: ") and (code == "bad_request" or f"({code})" in err), err
    assert "bad_request" not in err and "Traceback" not in err and err.count("\n") == 1


def test_plan_depart_at_times_the_poses_and_a_profile_named_by_vehicle_still_works(small: Path, capsys) -> None:
    argv = ["--from", "1", "--to", "2", "--json", "--poses", "sampled", "--depart-at", "1000", "--vehicle", "forklift"]
    assert main(["plan", "--plant", str(small), *argv]) == 0
    reply = msgspec.json.decode(capsys.readouterr().out, type=PlanReply)
    assert reply.status == "ok" and reply.vehicle == "forklift"
    assert len(reply.path.t) == len(reply.path.x) and reply.path.t[0] == reply.depart_at == 1000.0
    assert all(b >= a for a, b in zip(reply.path.t, reply.path.t[1:], strict=False))
    assert reply.arrive_at == pytest.approx(1000.0 + reply.duration) == pytest.approx(reply.path.t[-1])


def test_plan_echoes_a_vehicle_id_and_names_the_profile(small: Path, capsys) -> None:
    assert main(["plan", "--plant", str(small), "--from", "1", "--to", "2", "--json", "--vehicle", "agv1"]) == 0
    reply = msgspec.json.decode(capsys.readouterr().out, type=PlanReply)
    assert reply.status == "ok" and (reply.vehicle, reply.profile) == ("agv1", "forklift")


@pytest.mark.parametrize("args", [["--reserve", "--vehicle", "agv1"], ["--depart-at", "nan"], ["--depart-at", "-5"],
                                  ["--depart-at", "now-3"]])
def test_plan_refuses_a_reservation_and_bad_departures(small: Path, capsys, args) -> None:
    try:
        rc = main(["plan", "--plant", str(small), "--from", "1", "--to", "2", *args])
    except SystemExit as exc:  # argparse's usage error
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and ("--reserve" in err or "--depart-at" in err) and "Traceback" not in err


def test_unknown_station_lists_the_known_ones(small: Path, capsys) -> None:
    assert main(["plan", "--plant", str(small), "--from", "1", "--to", "42"]) == 2
    assert "known: 1, 2, 3" in capsys.readouterr().err


def test_bare_map_plans_with_hybrid_astar_only(small: Path, capsys) -> None:
    bare = small.parent / "small_map.yaml"
    fp = "[[-0.4,-0.5],[1.4,-0.5],[1.4,0.5],[-0.4,0.5]]"
    args = [
        "plan",
        "--plant",
        str(bare),
        "--footprint",
        fp,
        "--turning-radius",
        "1.6",
        "--from",
        "5,5,0",
        "--to",
        "22,7,3.14159",
    ]
    assert main([*args, "--algorithm", "hybrid_astar", "--json"]) == 0
    reply = msgspec.json.decode(capsys.readouterr().out, type=PlanReply)
    assert reply.status == "ok" and reply.parts[0].kind == "hybrid_astar"
    assert main([*args, "--algorithm", "roadmap"]) == 2
    assert "needs a plant with zones" in capsys.readouterr().err
    assert main(["plan", "--plant", str(bare), "--from", "5,5,0", "--to", "22,7,0"]) == 2
    assert "--footprint" in capsys.readouterr().err


def test_no_path_exits_1_naming_the_leg(small: Path, capsys) -> None:
    obstacles = json.dumps(
        [
            {"type": "circle", "x": 13.0, "y": 4.0, "radius": 0.3},
            {"type": "circle", "x": 13.0, "y": 10.0, "radius": 0.3},
        ]
    )
    rc = main(["plan", "--plant", str(small), "--from", "1", "--to", "2", "--obstacles", obstacles, "--json"])
    captured = capsys.readouterr()
    assert rc == 1
    reply = msgspec.json.decode(captured.out, type=PlanReply)
    assert reply.status == "error" and reply.error.code in ("no_path", "timeout") and reply.path == []
    assert captured.err.startswith("error: ")


@pytest.mark.service
def test_malformed_plant_file_names_the_element(tmp_path: Path) -> None:
    path = small_plant_file(tmp_path)
    doc = yaml.safe_load(path.read_text())
    doc["zones"][0]["rect"] = [1, 2, "three", 4]
    path.write_text(yaml.safe_dump(doc))
    proc = subprocess.run(
        [sys.executable, "-m", "corridor.service.cli", "plan", "--plant", str(path), "--from", "1", "--to", "2"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert "zones[0](id=A).rect" in proc.stderr and "Traceback" not in proc.stderr


def test_validate_reports_every_problem(tmp_path: Path, capsys) -> None:
    good = small_plant_file(tmp_path / "good")
    assert main(["validate", str(good)]) == 0
    assert "valid (4 zones" in capsys.readouterr().out

    def mutate(p: dict) -> None:
        p["stations"][0]["node"] = 555
        p["connections"].append({"zones": ["A", "nowhere"]})

    bad = small_plant_file(tmp_path / "bad", mutate)
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "station 1: unknown node 555" in err and "unknown zone 'nowhere'" in err


def test_plant_show_json_resolves_everything(small: Path, capsys) -> None:
    assert main(["plant", "show", str(small), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert Path(doc["map"]["yaml"]).is_absolute() and Path(doc["map"]["yaml"]).exists()
    assert doc["map"]["resolution"] == 0.05 and doc["map"]["origin"] == [0.0, 0.0, 0.0]
    v = doc["vehicles"][0]
    assert v["min_turning_radius"] == 1.6 and len(v["footprint"]) == 4
    assert {s["id"] for s in doc["stations"]} == {"1", "2", "3"}
    st = next(s for s in doc["stations"] if s["id"] == "2")
    assert st["pose"][:2] == [23.0, 10.8] and st["zone"] == "B" and st["entry"] == ["entry2"]
    assert {s["direction"] for s in doc["segments"]} == {"forward", "reverse"}
    assert len(doc["zones"]) == 4 and doc["corridor_chains"]


@pytest.mark.service
def test_compare_quick_prints_table_and_csv(small: Path, tmp_path: Path, capsys) -> None:
    csv_path = tmp_path / "rows.csv"
    rc = main(["compare", "--plant", str(small), "--limit", "3", "--no-write", "--csv", str(csv_path)])
    captured = capsys.readouterr()
    assert rc == 0
    assert "| roadmap | 3/3 (100%)" in captured.out and "| waypoint |" in captured.out
    assert "| hybrid_astar |" in captured.out
    assert "algorithm,queries,success" in captured.out
    assert "9/9" not in captured.err  # no progress bar: stderr is not a terminal (tests/test_progress.py)
    rows = csv_path.read_text().splitlines()
    assert rows[0].startswith("start,goal,algorithm,status") and len(rows) == 1 + 3 * 3


NO_MATPLOTLIB = """
import sys

class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name == "matplotlib" or name.startswith("matplotlib."):
            raise ImportError(f"{name} is blocked in this test")
        return None

sys.meta_path.insert(0, Refuse())
from corridor.service.cli import main
code = main(sys.argv[1:])
assert not any(m == "matplotlib" or m.startswith("matplotlib.") for m in sys.modules), "matplotlib imported"
sys.exit(code)
"""


@pytest.mark.service
def test_plot_extra_is_optional(tmp_path: Path) -> None:
    """Without matplotlib (the ``plot`` extra) ``plan`` works; ``--plot`` says what to install."""
    run = [sys.executable, "-c", NO_MATPLOTLIB, "plan", "--from", "13", "--to", "19"]
    plain = subprocess.run([*run, "--json"], capture_output=True, text=True, timeout=300)
    assert plain.returncode == 0, plain.stderr
    assert msgspec.json.decode(plain.stdout, type=PlanReply).status == "ok"
    plot = subprocess.run([*run, "--plot", str(tmp_path / "out.png")], capture_output=True, text=True, timeout=300)
    assert plot.returncode == 2 and "Traceback" not in plot.stderr
    assert "pip install 'corridor[plot]'" in plot.stderr
    assert not (tmp_path / "out.png").exists()


@pytest.mark.service
def test_plan_prints_a_vda5050_order():
    import subprocess
    import sys
    from pathlib import Path

    corridor = Path(sys.executable).with_name("corridor")
    for version in ("2.0.0", "2.1.0", "3.0.0"):
        args = [str(corridor), "plan", "--from", "13", "--to", "19", "--emit", "vda5050", "--vda-version", version]
        done = subprocess.run(args, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr
        order = json.loads(done.stdout)
        assert order["version"] == version and re.fullmatch(r"13-19-[0-9a-f]{8}", order["orderId"])  # unique
        assert order["nodes"][0]["nodeId"] == "13" and order["nodes"][-1]["nodeId"] == "19"
        assert all("trajectory" in e for e in order["edges"])


@pytest.mark.service
def test_plan_writes_a_cdr_nav_msgs_path():
    import math
    import subprocess
    import sys
    from pathlib import Path

    pytest.importorskip("rosbags")
    from corridor.schemas.ros2_path import decode_nav_path

    corridor = Path(sys.executable).with_name("corridor")
    args = [str(corridor), "plan", "--from", "13", "--to", "19", "--emit", "nav_msgs", "--frame-id", "plant"]
    done = subprocess.run(args, capture_output=True, timeout=120)
    assert done.returncode == 0, done.stderr
    path = decode_nav_path(done.stdout)
    sampled = [str(corridor), "plan", "--from", "13", "--to", "19", "--json", "--poses", "sampled"]
    planned = json.loads(subprocess.run(sampled, capture_output=True, timeout=120, check=True).stdout)
    assert path.header.frame_id == "plant" and len(path.poses) == len(planned["path"]["x"]) > 100
    stamps = [p.header.stamp.sec + p.header.stamp.nanosec * 1e-9 for p in path.poses]
    assert all(b >= a for a, b in zip(stamps, stamps[1:], strict=False))
    assert 90 < stamps[-1] - stamps[0] < 130  # the duration corridor plan prints for 13 -> 19 (105.8 s)
    first = path.poses[0].pose
    assert math.isclose(first.position.x, 17.0) and math.isclose(first.orientation.z**2 + first.orientation.w**2, 1.0)
