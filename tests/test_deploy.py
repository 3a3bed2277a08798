"""docker-compose.yml and Dockerfile (no Docker engine here): the compose file validates against
the compose specification's JSON schema, and every command and entry point they name exists."""

import importlib
import importlib.metadata
import json
import os
import re
import tomllib
from pathlib import Path

import jsonschema
import pytest
import yaml
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

from cli.main import build_parser
from modelstore import FLEET, FLEET_LOADS

ROOT = Path(__file__).resolve().parent.parent
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
FLEET_MODELS = {FLEET, FLEET_LOADS}  # the shipped models/ holds these only
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())


def compose_schema():
    path = os.environ.get("COMPOSE_SCHEMA", str(ROOT / ".venv" / "share" / "compose_spec.json"))
    assert Path(path).exists(), f"compose schema missing at {path}: run the tests with `make test`"
    return json.loads(Path(path).read_text())


def test_compose_file_follows_the_specification():
    jsonschema.Draft201909Validator(compose_schema()).validate(COMPOSE)


def test_services_are_wired_as_designed():
    services = COMPOSE["services"]
    assert set(services) == {"redis", "minio", "api", "worker"}
    redis = services["redis"]
    assert "--appendonly" in redis["command"] and "noeviction" in redis["command"]
    assert "healthcheck" in redis and "healthcheck" in services["api"]
    assert services["api"]["depends_on"]["redis"]["condition"] == "service_healthy"
    worker = services["worker"]
    # scalable: no fixed name or host port; a grace period long enough for a warm shutdown
    assert "container_name" not in worker and "ports" not in worker
    grace = re.fullmatch(r"(\d+)([sm])", worker["stop_grace_period"])
    assert grace and int(grace.group(1)) * (60 if grace.group(2) == "m" else 1) >= 60
    for name in ("api", "worker"):
        assert services[name]["env_file"] == ".env"
    example = (ROOT / ".env.example").read_text()
    assert "API_KEYS=" in example
    assert not (ROOT / ".env").exists() or ".env" in (ROOT / ".gitignore").read_text().split()


def test_api_and_workers_share_the_model_store_in_minio_not_a_volume():
    """A worker on another machine has no volume of the API's: every API process and worker
    reads and writes the wells' models in MinIO's bucket, with MinIO's credentials."""
    services = COMPOSE["services"]
    minio = services["minio"]
    assert minio["command"][0] == "server" and any(v.endswith(":/data") for v in minio["volumes"])
    assert "healthcheck" in minio and "mc" in minio["healthcheck"]["test"]
    assert "models" not in COMPOSE["volumes"] and "minio-data" in COMPOSE["volumes"]
    for name in ("api", "worker"):
        environment = services[name]["environment"]
        assert environment["MODEL_STORE"] == "s3" and environment["S3_ENDPOINT_URL"] == "http://minio:9000"
        assert not any(str(v).startswith("models:") for v in services[name].get("volumes", []))
        assert services[name]["depends_on"]["minio"]["condition"] == "service_healthy"
    # MinIO's root user is the services' S3 credentials, required from the environment (none in the repo)
    for variable, credential in (("MINIO_ROOT_USER", "AWS_ACCESS_KEY_ID"), ("MINIO_ROOT_PASSWORD", "AWS_SECRET_ACCESS_KEY")):
        match = VARIABLE.fullmatch(minio["environment"][variable])
        assert match and match.group(1) == credential and match.group(2) == "?"
        assert re.search(rf"^{credential}=$", (ROOT / ".env.example").read_text(), re.M)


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
    _check_command(_interpolated(COMPOSE["services"][service]["command"]))  # as compose hands it over


def test_dockerfile_installs_the_packages_its_command_needs():
    text = (ROOT / "Dockerfile").read_text()
    cmd = json.loads(re.search(r"^CMD (\[.*\])$", text, re.M).group(1))
    _check_command(cmd)
    for package in PYPROJECT["tool"]["setuptools"]["packages"]["find"]["include"]:
        assert f"COPY {package.rstrip('*')} " in text
    assert "pip install" in text and "USER " in text


LOCK = ROOT / "requirements.lock"


def _lock_pins() -> dict[str, str]:
    pins = {}
    for line in LOCK.read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, _, version = line.partition("==")
            assert version, f"requirements.lock: {line!r} is not pinned with =="
            pins[canonicalize_name(name)] = version.strip()
    return pins


def test_dockerfile_and_ci_install_from_the_lock_file():
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert re.search(r"^COPY .*\brequirements\.lock\b", dockerfile, re.M)
    assert re.search(r"pip install [^\n]*(-c|-r) requirements\.lock", dockerfile)
    makefile = (ROOT / "Makefile").read_text()
    install = re.search(r"^\$\(VENV\)/\.installed:(.*)\n((?:\t.*\n)+)", makefile, re.M)
    assert "requirements.lock" in install.group(1)  # a changed lock reinstalls
    assert re.search(r"pip install [^\n]*-c requirements\.lock -e '\.\[test\]'", install.group(2))
    assert "make test" in (ROOT / ".ci" / "run").read_text()


def test_the_lock_pins_every_dependency_within_its_range():
    pins = _lock_pins()
    assert "rodpump" not in pins
    project = PYPROJECT["project"]
    for spec in [*project["dependencies"], *project["optional-dependencies"]["test"]]:
        requirement = Requirement(spec)
        if requirement.marker is not None and not requirement.marker.evaluate():
            continue
        name = canonicalize_name(requirement.name)
        assert name in pins, f"{name} is not in requirements.lock"
        assert requirement.specifier.contains(pins[name], prereleases=True), f"{name}=={pins[name]} outside {spec}"


def test_this_environment_is_the_locked_one():
    """The test run's own packages are the lock's (so CI tests what the image ships)."""
    for name, version in _lock_pins().items():
        assert importlib.metadata.version(name) == version, name


def test_compose_redis_needs_the_password_from_the_environment():
    services = COMPOSE["services"]
    command = services["redis"]["command"]
    password = command[command.index("--requirepass") + 1]
    assert re.fullmatch(r"\$\{REDIS_PASSWORD:\?[^}]+\}", password)  # from the environment; none: compose refuses
    assert services["redis"]["environment"]["REDISCLI_AUTH"] == "${REDIS_PASSWORD}"  # the health check's
    for name in ("api", "worker"):
        assert services[name]["environment"]["REDIS_URL"] == "redis://:${REDIS_PASSWORD}@redis:6379/0"
    assert re.search(r"^REDIS_PASSWORD=$", (ROOT / ".env.example").read_text(), re.M)  # no password in the repo


# --- compose hardened for operations ------------------------------------------------------------

VARIABLE = re.compile(r"\$\{(\w+)(?::?([-?])([^}]*))?\}")


def _interpolated(value):
    """The compose file as `docker compose` sees it with nothing set but REDIS_PASSWORD: each
    ``${VAR:-default}`` its default (a required ``${VAR:?message}`` and a bare ``${VAR}`` a placeholder)."""
    if isinstance(value, dict):
        return {key: _interpolated(item) for key, item in value.items()}
    if isinstance(value, list):
        return [_interpolated(item) for item in value]
    if isinstance(value, str):
        return VARIABLE.sub(lambda m: m.group(3) if m.group(2) == "-" else "secret", value)
    return value


def _bytes(size: str) -> int:
    """A size as compose (``1536m``, ``2g``) or Redis (``1gb``, ``512mb``) writes it."""
    match = re.fullmatch(r"(\d+(?:\.\d+)?)\s*([kmg]?)b?", size.strip().lower())
    assert match, f"not a size: {size!r}"
    return int(float(match.group(1)) * 1024 ** " kmg".index(match.group(2) or " "))


def test_compose_file_follows_the_specification_once_interpolated():
    jsonschema.Draft201909Validator(compose_schema()).validate(_interpolated(COMPOSE))


@pytest.mark.parametrize("service", ["redis", "minio", "api", "worker"])
def test_every_service_has_resource_limits_set_by_variables(service):
    """mem_limit and cpus, which `docker compose up` applies without swarm (deploy.resources only
    under swarm or --compatibility with docker-compose 1.x): one place for the limits."""
    spec = COMPOSE["services"][service]
    assert "resources" not in spec.get("deploy", {})
    for key in ("mem_limit", "cpus"):
        match = VARIABLE.fullmatch(str(spec[key]))
        assert match and match.group(2) == "-", f"{service}.{key}: a variable with a default, not {spec[key]!r}"
    limits = _interpolated(spec)
    assert _bytes(limits["mem_limit"]) >= 256 * 1024 ** 2
    assert float(limits["cpus"]) > 0


# a version number, or MinIO's release stamp (its images have no other versions)
IMAGE_PINNED = re.compile(r"[\w.\-/]+:(\d+\.\d+\.\d+(-[\w.\-]+)?|RELEASE\.\d{4}-\d\d-\d\dT\d\d-\d\d-\d\dZ)"
                          r"(@sha256:[0-9a-f]{64})?")


def test_base_images_are_pinned_to_exact_versions():
    for floating in ("python:3.11-slim", "redis:7.2-alpine", "redis:latest", "redis", "minio/minio:latest",
                     "minio/minio", "minio/minio:RELEASE.2025-04-22"):
        assert not IMAGE_PINNED.fullmatch(floating)
    services = COMPOSE["services"]
    built = {spec["image"] for spec in services.values() if "build" in spec}  # this project's own image
    for name, spec in services.items():
        if spec["image"] not in built:
            assert IMAGE_PINNED.fullmatch(spec["image"]), f"{name}: {spec['image']} is not an exact version"
    bases = re.findall(r"^FROM\s+(\S+)", (ROOT / "Dockerfile").read_text(), re.M)
    assert bases
    for image in bases:
        assert IMAGE_PINNED.fullmatch(image), f"Dockerfile: FROM {image} is not an exact version"
        if image.startswith("python:"):
            assert "-slim-" in image  # a Debian release named too (slim-bookworm), not whatever slim is today


def test_depends_on_waits_for_healthy_services_only():
    services = COMPOSE["services"]
    dependencies = 0
    for name, spec in services.items():
        depends_on = spec.get("depends_on", {})
        assert isinstance(depends_on, dict), f"{name}: depends_on as a list only waits for a start"
        for dependency, condition in depends_on.items():
            dependencies += 1
            assert condition == {"condition": "service_healthy"}, f"{name} -> {dependency}: {condition}"
            healthcheck = services[dependency].get("healthcheck", {})
            assert healthcheck.get("test") and not healthcheck.get("disable"), f"{dependency} has no health check"
    assert dependencies >= 3


def test_redis_is_bounded_by_maxmemory_with_noeviction_from_a_variable():
    """A full Redis refuses writes (the API's 503 redis_full) instead of evicting cards or jobs."""
    redis = COMPOSE["services"]["redis"]
    command = redis["command"]
    assert command[command.index("--maxmemory-policy") + 1] == "noeviction"
    match = VARIABLE.fullmatch(command[command.index("--maxmemory") + 1])
    assert match and match.group(1) == "REDIS_MAXMEMORY" and match.group(2) == "-"
    maxmemory = _bytes(match.group(3))
    assert maxmemory >= 64 * 1024 ** 2
    # the container's limit leaves room above maxmemory (the append-only file's rewrite forks)
    assert _bytes(_interpolated(redis)["mem_limit"]) >= 1.25 * maxmemory
    # the health check answers PONG only when authenticated and loaded, not merely when it runs
    assert "redis-cli" in " ".join(redis["healthcheck"]["test"]) and "PONG" in " ".join(redis["healthcheck"]["test"])


def test_api_scales_several_processes_and_no_fixed_host_port():
    """`docker compose up --scale api=3`: no container_name and no published host port to clash."""
    api = COMPOSE["services"]["api"]
    assert "container_name" not in api
    for port in api.get("ports", []):
        if isinstance(port, dict):
            assert "published" not in port, port
        else:
            assert ":" not in str(port), f"api publishes a fixed host port: {port}"
    command = api["command"]
    match = VARIABLE.fullmatch(command[command.index("--workers") + 1])
    assert match and match.group(1) == "API_PROCESSES" and match.group(2) == "-" and int(match.group(3)) >= 2
    from uvicorn.main import main as uvicorn_cli

    from cli.serve import api_command
    from service.settings import Settings
    args = build_parser().parse_args(_interpolated(command)[1:])  # `rodpump api ...`
    assert args.command == "api" and args.workers >= 2
    # and the uvicorn command line it becomes is accepted by uvicorn's own
    uvicorn_cli.make_context("uvicorn", api_command(args.host, args.port, Settings(_env_file=None), args.workers)[3:])


def test_api_health_check_asks_readyz_without_curl():
    test = COMPOSE["services"]["api"]["healthcheck"]["test"]
    assert test[:3] == ["CMD", "python", "-c"]  # the slim image has python, not curl
    assert "/readyz" in test[3] and "urllib.request" in test[3]
    compile(test[3], "healthcheck", "exec")


# --- .dockerignore ------------------------------------------------------------------------------

def _dockerignore_patterns() -> list[tuple[re.Pattern, bool]]:
    """(pattern, excludes) per line of .dockerignore, as Docker reads them: ``#`` comments, a
    leading ``!`` re-includes, ``*`` within one path segment, ``**`` across any number of them."""
    patterns = []
    for line in (ROOT / ".dockerignore").read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        excludes = not line.startswith("!")
        pattern = os.path.normpath(line.lstrip("!").strip().lstrip("/"))
        regex, i = "", 0
        while i < len(pattern):
            if pattern.startswith("**/", i):
                regex, i = regex + "(?:.*/)?", i + 3
            elif pattern.startswith("**", i):
                regex, i = regex + ".*", i + 2
            elif pattern[i] == "*":
                regex, i = regex + "[^/]*", i + 1
            elif pattern[i] == "?":
                regex, i = regex + "[^/]", i + 1
            else:
                regex, i = regex + re.escape(pattern[i]), i + 1
        patterns.append((re.compile(regex), excludes))
    return patterns


def _in_build_context(path: str) -> bool:
    """Whether Docker sends ``path`` (relative to the repository) to the build: the last pattern
    that matches the path or one of its parent directories decides."""
    parts = path.split("/")
    prefixes = ["/".join(parts[: i + 1]) for i in range(len(parts))]
    sent = True
    for regex, excludes in _dockerignore_patterns():
        if any(regex.fullmatch(prefix) for prefix in prefixes):
            sent = not excludes
    return sent


def test_dockerignore_matcher_follows_docker():
    assert _in_build_context("service/app.py")
    assert not _in_build_context(".venv/lib/python3.11/site-packages/numpy/__init__.py")
    assert not _in_build_context("service/routes/__pycache__/cards.cpython-311.pyc")


def test_dockerignore_keeps_local_state_out_of_the_image():
    for path in (".venv/bin/python", "var/models/well-1/ACTIVE", "var/redis/appendonly.aof", "out/gallery.png",
                 ".git/HEAD", ".git/objects/ab/cdef", ".env", "models/well-7/v0001/model.onnx",
                 "models/well-7/ACTIVE", "rodpump.egg-info/PKG-INFO", "service/__pycache__/app.cpython-311.pyc"):
        assert not _in_build_context(path), f"{path} goes into the build context"


def test_dockerignore_keeps_what_the_image_needs():
    """Everything the Dockerfile COPYs: the packages with service/static/ (the documentation pages'
    vendored assets), the shipped fleet models, and the lock file."""
    dockerfile = (ROOT / "Dockerfile").read_text()
    sources = [s for line in re.findall(r"^COPY\s+(.+)$", dockerfile, re.M) for s in line.split()[:-1]]
    assert {"requirements.lock", "service", "models"} <= set(sources)
    needed = ["models/fleet/ACTIVE", "models/fleet-loads/ACTIVE", "service/static/swagger-ui/swagger-ui-bundle.js",
              "service/static/redoc/LICENSE"]
    for source in sources:
        path = ROOT / source
        files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else [path]
        needed += [p.relative_to(ROOT).as_posix() for p in files
                   if "__pycache__" not in p.parts
                   and not (source == "models" and p.parts[len(ROOT.parts) + 1] not in FLEET_MODELS)]
    assert any(p.startswith("models/fleet/v") for p in needed) and any(p.startswith("service/static/") for p in needed)
    for path in needed:
        assert (ROOT / path).exists(), path
        assert _in_build_context(path), f".dockerignore excludes {path}, which the image needs"


def test_compose_variables_are_documented_with_their_defaults():
    """Each ``${VAR:-default}`` of the compose file: in .env.example (commented, its default) and in
    the README's deployment section."""
    defaults = dict(m.group(1, 3) for m in VARIABLE.finditer((ROOT / "docker-compose.yml").read_text())
                    if m.group(2) == "-")
    assert {"REDIS_MAXMEMORY", "API_PROCESSES"} <= set(defaults)
    example = (ROOT / ".env.example").read_text()
    readme = (ROOT / "README.md").read_text()
    deployment = readme[readme.index("## Deployment"):]
    deployment = deployment[:deployment.index("\n## ", 1)]
    for name, default in defaults.items():
        assert re.search(rf"^# {name}={re.escape(default)}$", example, re.M), f".env.example: {name}={default}"
        assert f"`{name}`" in deployment and f"`{default}`" in deployment, f"README: {name} (default {default})"
