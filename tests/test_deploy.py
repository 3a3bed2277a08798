"""docker-compose.yml and Dockerfile (no Docker engine here): the compose file validates against
the compose specification's JSON schema, and every command and entry point they name exists."""

import importlib
import json
import os
import re
import tomllib
from pathlib import Path

import jsonschema
import pytest
import yaml

from cli.main import build_parser

ROOT = Path(__file__).resolve().parent.parent
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def compose_schema():
    path = os.environ.get("COMPOSE_SCHEMA", str(ROOT / ".venv" / "share" / "compose_spec.json"))
    assert Path(path).exists(), f"compose schema missing at {path}: run the tests with `make test`"
    return json.loads(Path(path).read_text())


def test_compose_file_follows_the_specification():
    jsonschema.Draft201909Validator(compose_schema()).validate(COMPOSE)


def test_services_are_wired_as_designed():
    services = COMPOSE["services"]
    assert set(services) == {"redis", "api", "worker"}
    redis = services["redis"]
    assert "--appendonly" in redis["command"] and "noeviction" in redis["command"]
    assert "healthcheck" in redis and "healthcheck" in services["api"]
    assert services["api"]["depends_on"]["redis"]["condition"] == "service_healthy"
    worker = services["worker"]
    # scalable: no fixed name or host port; a grace period long enough for a warm shutdown
    assert "container_name" not in worker and "ports" not in worker
    grace = re.fullmatch(r"(\d+)([sm])", worker["stop_grace_period"])
    assert grace and int(grace.group(1)) * (60 if grace.group(2) == "m" else 1) >= 60
    assert "models" in COMPOSE["volumes"]
    for name in ("api", "worker"):
        assert any(v.startswith("models:") for v in services[name]["volumes"])
        assert services[name]["env_file"] == ".env"
    example = (ROOT / ".env.example").read_text()
    assert "API_KEYS=" in example
    assert not (ROOT / ".env").exists() or ".env" in (ROOT / ".gitignore").read_text().split()


def _check_command(argv):
    program, args = argv[0], argv[1:]
    if program == "uvicorn":
        module, _, attribute = args[0].partition(":")
        assert hasattr(importlib.import_module(module), attribute), args[0]
    elif program == "rodpump":
        assert PYPROJECT["project"]["scripts"]["rodpump"] == "cli.main:main"
        build_parser().parse_args(args)  # exits (SystemExit) on an unknown subcommand or option
    elif program == "redis-server":
        pass
    else:
        pytest.fail(f"unknown program {program}")


@pytest.mark.parametrize("service", ["redis", "api", "worker"])
def test_compose_commands_exist(service):
    _check_command(COMPOSE["services"][service]["command"])


def test_dockerfile_installs_the_packages_its_command_needs():
    text = (ROOT / "Dockerfile").read_text()
    cmd = json.loads(re.search(r"^CMD (\[.*\])$", text, re.M).group(1))
    _check_command(cmd)
    for package in PYPROJECT["tool"]["setuptools"]["packages"]["find"]["include"]:
        assert f"COPY {package.rstrip('*')} " in text
    assert "pip install" in text and "USER " in text
