"""The command line as a user reads it: every command's ``--help`` has a description and examples,
a flag means one thing in every command, the renamed spellings still work with one warning, the
reference docs/cli.md is the parser's, errors are CLI words, and a Zenoh configuration file's
``mode`` is kept by every command unless ``--mode`` is given."""

from __future__ import annotations

import argparse
import collections
import json
from pathlib import Path

import pytest

from corridor.service.cli import build_parser, main
from corridor.service.cli_reference import commands, flag_signature, reference
from corridor.service.commands.flags import DeprecatedAlias

ROOT = Path(__file__).resolve().parents[1]

#: The flags several commands share and what they take there (metavar (type)).
SHARED_MEANINGS = {
    "--plant": "FILE (str)",
    "--plant-id": "ID (key_chunk)",
    "--output": "FILE (str)",
    "--emit": "CHOICE (str)",
    "--obstacle": "X,Y,R|JSON (obstacle)",
    "--obstacles": "JSON-LIST (obstacle_list)",
    "--from": "TARGET (str)",
    "--to": "TARGET (str)",
    "--timeout": "TIMEOUT (seconds)",
    "--zenoh-config": "FILE (str)",
    "--mode": "CHOICE (str)",
    "--format": "CHOICE (str)",
}
#: Known, documented variations of one meaning: (flag, command) -> signature there.
VARIATIONS = {
    ("--plant-id", "health"): "ID (plant_or_any)",  # health also asks any plant ('*')
    ("--vehicles", "bench traffic"): "LIST (counts)",  # several fleet sizes, one run each
}


def _walk() -> list[tuple[str, argparse.ArgumentParser]]:
    return [(" ".join(path), sub) for path, sub in commands(build_parser())]


def test_every_command_has_a_description_and_examples() -> None:
    walked = _walk()
    assert len(walked) >= 25  # 12 commands and their subcommands
    for name, parser in walked:
        assert parser.description and len(parser.description) > 20, name
        assert parser.epilog and parser.epilog.startswith("examples:\n  corridor "), name
        text = parser.format_help()
        assert "``" not in text, (name, "reStructuredText markup in --help")
        for action in parser._actions:
            if action.option_strings or not isinstance(action, argparse._SubParsersAction):
                assert action.help, (name, action.option_strings or action.dest, "no help text")


def test_a_flag_means_one_thing_in_every_command() -> None:
    seen: dict[str, dict[str, list[str]]] = collections.defaultdict(lambda: collections.defaultdict(list))
    for name, parser in _walk():
        for action in parser._actions:
            if not action.option_strings or isinstance(action, DeprecatedAlias | argparse._HelpAction):
                continue
            signature = flag_signature(action)
            for option in action.option_strings:
                if VARIATIONS.get((option, name)) == signature:
                    continue
                seen[option][signature].append(name)
    differing = {flag: dict(sigs) for flag, sigs in seen.items() if len(sigs) > 1}
    assert differing == {}
    for flag, meaning in SHARED_MEANINGS.items():
        assert list(seen[flag]) == [meaning], flag
    assert len(seen["--plant"][SHARED_MEANINGS["--plant"]]) >= 6  # plan, request, warm, compare, serve, plant ...
    assert "request" in seen["--obstacle"]["X,Y,R|JSON (obstacle)"]


def test_docs_cli_md_is_the_parsers_reference() -> None:
    assert (ROOT / "docs" / "cli.md").read_text(encoding="utf-8") == reference(), (
        "docs/cli.md is stale: python -m corridor.service.cli_reference > docs/cli.md"
    )


@pytest.mark.parametrize(
    ("argv", "dest", "value"),
    [
        (["health", "--plant", "warehouse"], "plant_id", "warehouse"),
        (["state", "show", "--plant", "warehouse"], "plant_id", "warehouse"),
        (["request", "--from", "1", "--to", "2", "--plant", "warehouse"], "plant_id", "warehouse"),
        (["request", "--from", "1", "--to", "2", "--plant-file", "p.yaml"], "plant_file", "p.yaml"),
        (["request", "--from", "1", "--to", "2", "--format", "json"], "wire_format", "json"),
        (["request", "--from", "1", "--to", "2", "--output", "vda5050"], "emit", "vda5050"),
        (["plan", "--from", "1", "--to", "2", "--output", "nav_msgs"], "emit", "nav_msgs"),
    ],
)
def test_an_old_spelling_works_with_one_warning(argv: list[str], dest: str, value: str, capsys) -> None:
    from corridor.service.commands import flags

    flags._warned.clear()
    args = build_parser().parse_args([*argv, *argv[-2:]])  # given twice: still one warning
    assert getattr(args, dest) == value
    warnings = [line for line in capsys.readouterr().err.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and argv[-2] in warnings[0] and "deprecated" in warnings[0], warnings


def test_request_plant_is_a_file_now() -> None:
    args = build_parser().parse_args(["request", "--from", "1", "--to", "2", "--plant", "maps/plant.yaml"])
    assert args.plant_file == "maps/plant.yaml" and args.plant_id == "default"
    assert build_parser().parse_args(["health", "--plant-id", "*"]).plant_id == "*"  # the container's health check


def test_obstacles_take_one_syntax_everywhere() -> None:
    circle = {"type": "circle", "x": 1.0, "y": 2.0, "radius": 0.5}
    square = {"type": "polygon", "points": [[0, 0], [1, 0], [1, 1], [0, 1]]}
    given = ["--obstacle", "1,2,0.5", "--obstacle", json.dumps(square), "--obstacles", json.dumps([circle])]
    for argv in (["plan", "--from", "1", "--to", "2"], ["request", "--from", "1", "--to", "2"], ["warm"],
                 ["state", "set"], ["state", "reset"]):
        assert build_parser().parse_args([*argv, *given]).obstacles == [circle, square, circle], argv


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["plan", "--plant", "no/such.yaml", "--from", "1", "--to", "2"], "error: --plant: no such file: no/such.yaml"),
        (["validate", "no-such.yaml"], "error: PLANT: no such file: no-such.yaml"),
        (["warm", "--plant", "no-such.yaml"], "error: --plant: no such file: no-such.yaml"),
        (["plant", "export", "--plant", "no-such.yaml", "--format", "lif"], "error: PLANT: no such file: no-such.yaml"),
        (["health", "--zenoh-config", "no-such.json5"], "error: --zenoh-config: no such file: no-such.json5"),
        (["stations", "--zenoh-config", "no-such.json5"], "error: --zenoh-config: no such file: no-such.json5"),
        (["serve", "--settings", "no-such.yaml"], "error: --settings: no such file: no-such.yaml"),
        (["plan", "--from", "1,a", "--to", "2"], "error: --from '1,a': is neither a station id nor x,y,theta"),
        (["plan", "--from", "13", "--to", "99"], "error: --to '99': unknown station"),
        (["request", "--from", "1", "--to", "2", "--obstacle", '{"type": "circle", "x": 1}'], "error: --obstacle #1"),
    ],
)
def test_errors_are_cli_words(argv: list[str], needle: str, capsys, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(argv) != 0
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err and "bad_request" not in err, err


def _mode_file(tmp_path: Path, mode: str) -> Path:
    path = tmp_path / f"{mode}.json5"
    path.write_text(json.dumps({"mode": mode, "scouting": {"multicast": {"enabled": False}}}), encoding="utf-8")
    return path


#: Every command that opens a Zenoh session, with the arguments it needs besides the Zenoh flags.
SESSION_COMMANDS = [
    ["request", "--from", "13", "--to", "19"],
    ["health"],
    ["stations"],
    ["telemetry"],
    ["state", "set"],
    ["state", "clear"],
    ["state", "reset"],
    ["state", "show"],
    ["serve"],
]


def _mode(argv: list[str]) -> str:
    """The mode of the Zenoh configuration the command ``argv`` opens its session with."""
    from corridor.service.commands.request import session_config
    from corridor.service.commands.serve import _overrides
    from corridor.service.settings import load_settings, zenoh_config

    args = build_parser().parse_args(argv)
    if args.command == "serve":
        config = zenoh_config(load_settings(None, overrides=_overrides(args)))
    else:
        config = session_config(args)
    return json.loads(config.get_json("mode"))


@pytest.mark.parametrize("argv", SESSION_COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_a_zenoh_config_files_mode_is_kept_unless_mode_is_given(argv: list[str], tmp_path, monkeypatch) -> None:
    monkeypatch.delenv("ZENOH_CONFIG", raising=False)
    endpoint = ["--connect", "tcp/127.0.0.1:7"]
    for mode in ("client", "peer"):
        file = str(_mode_file(tmp_path, mode))
        assert _mode([*argv, "--zenoh-config", file]) == mode
        assert _mode([*argv, "--zenoh-config", file, *endpoint]) == mode  # --connect does not change it
        other = "peer" if mode == "client" else "client"
        assert _mode([*argv, "--zenoh-config", file, "--mode", other]) == other
    monkeypatch.setenv("ZENOH_CONFIG", str(_mode_file(tmp_path, "client")))
    assert _mode(argv) == "client"  # Zenoh's own variable names the file too


@pytest.mark.service
def test_a_client_mode_file_opens_a_client_session(tmp_path) -> None:
    """A real session from a client-mode file: it connects to the router it names and reports
    itself as a client (session.info lists the router among its routers, no peers)."""
    import time

    import zenoh

    from corridor.service.commands.request import session_config
    from corridor.tools.processes import free_port

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router_config = zenoh.Config()
    router_config.insert_json5("mode", '"router"')
    router_config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    router_config.insert_json5("scouting/multicast/enabled", "false")
    file = tmp_path / "client.json5"
    file.write_text(
        json.dumps(
            {"mode": "client", "connect": {"endpoints": [endpoint]}, "scouting": {"multicast": {"enabled": False}}}
        ),
        encoding="utf-8",
    )
    args = build_parser().parse_args(["stations", "--zenoh-config", str(file)])
    with zenoh.open(router_config) as router, zenoh.open(session_config(args)) as session:
        router_id = str(router.info.zid())
        deadline = time.monotonic() + 5
        while router_id not in [str(z) for z in session.info.routers_zid()] and time.monotonic() < deadline:
            time.sleep(0.05)
        assert router_id in [str(z) for z in session.info.routers_zid()]
        assert list(session.info.peers_zid()) == []
