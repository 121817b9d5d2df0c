"""`vlcpose serve`'s command line: what it refuses before it serves, its settings from flags or
the environment (uvicorn --factory), and that nothing else imports the service's packages."""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys

import pytest

from vlcpose.cli import main
from vlcpose.cli.serve import add_parser, settings_of
from vlcpose.service.settings import Settings, default_workers, settings_from_environment


def parse(*argv):
    parser = argparse.ArgumentParser()
    add_parser(parser.add_subparsers())
    return parser.parse_args(["serve", *argv])


def test_the_library_and_the_other_commands_import_no_part_of_the_service_stack():
    code = "import vlcpose, vlcpose.cli; vlcpose.cli.main(['firmware-config', '--help'])"
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import atexit, sys; atexit.register(lambda: print(sorted("
            "m for m in ('fastapi', 'uvicorn', 'starlette', 'pydantic', 'multipart')"
            f" if m in sys.modules), file=sys.stderr)); {code}",
        ],
        capture_output=True,
        text=True,
    )
    assert probe.stderr.strip().splitlines()[-1] == "[]", probe.stderr


def test_serve_without_its_packages_says_how_to_get_them(lab, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "uvicorn", None)
    assert main(["serve", "--site", lab["site"], "--camera", lab["camera"]]) == 2
    assert capsys.readouterr().err == (
        "vlcpose: error: vlcpose serve needs the service's packages (uvicorn is"
        " missing): pip install 'vlcpose[serve]'\n"
    )


@pytest.mark.parametrize(
    "flags, message",
    [
        (
            ["--bounds", "0", "0", "0", "5", "-1", "3"],
            "--bounds: each minimum must be below its maximum, finite, got 0 0 0 5 -1 3",
        ),
        (["--site", "/nonexistent/site.yaml"], "/nonexistent/site.yaml"),
    ],
)
def test_serve_refuses_bad_flags_naming_them(lab, flags, message, capsys):
    argv = ["serve", "--site", lab["site"], "--camera", lab["camera"], *flags]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("vlcpose: error: ") and message in err and err.count("\n") == 1


def test_serve_refuses_a_port_in_use(lab, capsys):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["serve", "--site", lab["site"], "--camera", lab["camera"], "--port", str(port)]) == 2
    assert capsys.readouterr().err == (
        f"vlcpose: error: --host 127.0.0.1 --port {port}: cannot listen there: Address already in use\n"
    )


@pytest.mark.parametrize("flag", ["--workers", "--queue", "--timeout", "--max-body-mb"])
def test_counts_and_limits_must_be_positive(flag, capsys):
    with pytest.raises(SystemExit):
        parse("--site", "s", "--camera", "c", flag, "0")
    assert f"argument {flag}: must be above 0, got '0'" in capsys.readouterr().err


def test_the_flags_and_the_environment_give_the_same_settings(monkeypatch):
    monkeypatch.setenv("VLCPOSE_TOKEN", "from-the-environment")
    args = parse(
        "--site",
        "s.yaml",
        "--camera",
        "c.json",
        "--db",
        "d.db",
        "--workers",
        "3",
        "--queue",
        "5",
        "--timeout",
        "7.5",
        "--max-body-mb",
        "2",
        "--bounds",
        "0",
        "0",
        "0",
        "4",
        "5",
        "3",
        "--position-sigma",
        "0.004",
        "--calibration-px",
        "1.5",
    )
    expected = Settings(
        "s.yaml", "c.json", "from-the-environment", "d.db", 3, 5, 7.5, 2.0, ((0, 0, 0), (4, 5, 3)), 0.004, 1.5
    )
    assert settings_of(args) == expected and expected.max_body == 2_000_000
    assert settings_of(parse("--site", "s.yaml", "--camera", "c.json", "--token", "given")).token == "given"
    environment = {
        "VLCPOSE_SITE": "s.yaml",
        "VLCPOSE_CAMERA": "c.json",
        "VLCPOSE_TOKEN": "from-the-environment",
        "VLCPOSE_DB": "d.db",
        "VLCPOSE_WORKERS": "3",
        "VLCPOSE_QUEUE": "5",
        "VLCPOSE_TIMEOUT": "7.5",
        "VLCPOSE_MAX_BODY_MB": "2",
        "VLCPOSE_BOUNDS": "0 0 0 4 5 3",
        "VLCPOSE_POSITION_SIGMA": "0.004",
        "VLCPOSE_CALIBRATION_PX": "1.5",
    }
    assert settings_from_environment(environment) == expected
    monkeypatch.delenv("VLCPOSE_TOKEN")
    defaults = settings_from_environment({"VLCPOSE_SITE": "s.yaml", "VLCPOSE_CAMERA": "c.json"})
    assert defaults == settings_of(parse("--site", "s.yaml", "--camera", "c.json"))
    assert defaults.token is None and defaults.workers == default_workers()
    assert defaults.queue == 16 and defaults.max_body == 50_000_000


@pytest.mark.parametrize(
    "environment, message",
    [
        ({"VLCPOSE_CAMERA": "c.json"}, "set VLCPOSE_SITE (the site file and the camera file the service serves)"),
        (
            {"VLCPOSE_SITE": "s", "VLCPOSE_CAMERA": "c", "VLCPOSE_QUEUE": "many"},
            "VLCPOSE_QUEUE='many': invalid literal for int() with base 10: 'many'",
        ),
        (
            {"VLCPOSE_SITE": "s", "VLCPOSE_CAMERA": "c", "VLCPOSE_BOUNDS": "0 0 0 1 1"},
            "VLCPOSE_BOUNDS='0 0 0 1 1': 6 numbers (xmin ymin zmin xmax ymax zmax), got 5",
        ),
    ],
)
def test_the_environment_is_refused_naming_its_variable(environment, message):
    with pytest.raises(ValueError) as error:
        settings_from_environment(environment)
    assert str(error.value) == message
