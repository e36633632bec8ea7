"""docker-compose.yml, the remote-memory compose files and the Dockerfile, checked without a Docker engine.

The real Compose implementation (compose-go's binary) validates and normalises every combination of
files and profiles; the normalised model is then checked for what the deployment promises: the router
pinned to the Python package's Zenoh version, replicas that can scale, GPU reservations, environment
that the services' own config models accept, health checks that probe their own service.
"""

from __future__ import annotations

import functools
import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import pytest

from sage.access_control import IDENTITIES
from sage.common.config import env_prefix, load_config
from sage.registry import service_class

REPO = Path(__file__).resolve().parents[2]
ROBOT_OVERRIDE = "deploy/remote-memory/docker-compose.robot.yml"
MEMORY_HOST = "deploy/remote-memory/docker-compose.memory-host.yml"
COMBINATIONS = [
    (["docker-compose.yml"], "cpu"),
    (["docker-compose.yml"], "gpu"),
    (["docker-compose.yml", ROBOT_OVERRIDE], "cpu"),
    (["docker-compose.yml", ROBOT_OVERRIDE], "gpu"),
    ([MEMORY_HOST], "cpu"),
    ([MEMORY_HOST], "gpu"),
]
SAGE_IMAGES = ("sage:cpu", "sage:cuda")


def compose(compose_bin: str, files: list[str], profile: str, *args: str) -> subprocess.CompletedProcess[str]:
    argv = [compose_bin, *(a for f in files for a in ("-f", f)), "--profile", profile, *args]
    return subprocess.run(argv, capture_output=True, text=True, cwd=REPO, timeout=60, check=False)


def model(compose_bin: str, files: list[str], profile: str) -> dict[str, Any]:
    """The normalised model Compose makes of ``files`` with ``profile`` (a fresh copy per call)."""
    return json.loads(_normalised(compose_bin, tuple(files), profile))


@functools.cache
def _normalised(compose_bin: str, files: tuple[str, ...], profile: str) -> str:
    result = compose(compose_bin, list(files), profile, "config", "--format", "json")
    assert result.returncode == 0, result.stderr
    return result.stdout


def sage_services(config: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The containers that run a SAGE service (not the `sage` command-line container, nor one-shot
    checks such as models-check, which run to completion and are never restarted)."""
    return {
        name: svc
        for name, svc in config["services"].items()
        if svc.get("image") in SAGE_IMAGES
        and "cli" not in svc.get("profiles", [])
        and svc.get("restart") != "no"
    }


def sage_name(svc: dict[str, Any]) -> str:
    """The SAGE service a container runs: the NAME of its `run NAME` command."""
    command = svc["command"]
    assert command[0] == "run" and len(command) == 2, f"a SAGE container runs `sage run NAME`, not {command}"
    return str(command[1])


@pytest.mark.parametrize(
    ("files", "profile"), COMBINATIONS, ids=lambda v: v if isinstance(v, str) else "+".join(v)
)
def test_compose_files_validate(compose_bin: str, files: list[str], profile: str) -> None:
    result = compose(compose_bin, files, profile, "config", "-q")
    assert result.returncode == 0, result.stderr


def test_router_image_is_the_python_package_version(compose_bin: str) -> None:
    dependencies = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    (pin,) = [d for d in dependencies if d.startswith("eclipse-zenoh==")]
    image = f"eclipse/zenoh:{pin.partition('==')[2]}"
    services = model(compose_bin, ["docker-compose.yml", ROBOT_OVERRIDE], "cpu")["services"]
    assert services["zenoh"]["image"] == image
    assert services["zenoh-gateway"]["image"] == image


@pytest.mark.parametrize(
    ("files", "profile"), COMBINATIONS, ids=lambda v: v if isinstance(v, str) else "+".join(v)
)
def test_sage_containers_are_configured_by_their_own_environment(
    compose_bin: str, files: list[str], profile: str
) -> None:
    """Every variable names the container's own service and the service's config model accepts it."""
    services = sage_services(model(compose_bin, files, profile))
    assert services
    for compose_name, svc in services.items():
        name = sage_name(svc)
        env = {k: str(v) for k, v in svc["environment"].items()}
        foreign = [k for k in env if not k.startswith(f"SAGE_{name.upper()}__")]
        assert not foreign, f"{compose_name}: variables of another service: {foreign}"
        config = load_config(service_class(name).config_model, name, environ=env)
        assert config.zenoh.mode == "client"
        assert config.metrics_port == 9100, f"{compose_name}: Prometheus scrapes port 9100"
        assert "9100" in [str(p) for p in svc.get("expose", [])] or svc.get("ports"), compose_name


def test_services_reach_the_router_by_name(compose_bin: str) -> None:
    for profile in ("cpu", "gpu"):
        config = model(compose_bin, ["docker-compose.yml"], profile)
        for compose_name, svc in sage_services(config).items():
            name = sage_name(svc)
            connect = json.loads(svc["environment"][f"SAGE_{name.upper()}__ZENOH__CONNECT"])
            assert connect == ["tcp/zenoh:7447"], compose_name
            assert svc["depends_on"]["zenoh"]["condition"] == "service_healthy"
    router = model(compose_bin, ["docker-compose.yml"], "cpu")["services"]["zenoh"]
    assert router["ports"][0]["host_ip"] == "127.0.0.1", "the router is published on the host's loopback only"


# -- access control: the secrets volume --------------------------------------------------------------------

SECRETS_MOUNT = "/etc/sage/secrets"


def secret_folders(svc: dict[str, Any]) -> list[str]:
    """The folders of the secrets volume a container mounts (each must be a subpath: never the whole)."""
    mounts = [
        v for v in svc.get("volumes", []) if v.get("source") == "secrets" and v["target"] == SECRETS_MOUNT
    ]
    for mount in mounts:
        assert mount["read_only"], "a service reads its secrets, never writes them"
    return [m.get("volume", {}).get("subpath", "(the whole volume)") for m in mounts]


ROBOT_PROFILES = [(["docker-compose.yml"], "ros2"), (["docker-compose.yml"], "ros2-double")]


@pytest.mark.parametrize(
    ("files", "profile"),
    COMBINATIONS[:4] + ROBOT_PROFILES,
    ids=lambda v: v if isinstance(v, str) else "+".join(v),
)
def test_every_service_logs_in_as_itself_with_its_own_secret_only(
    compose_bin: str, files: list[str], profile: str
) -> None:
    services = model(compose_bin, files, profile)["services"]
    for compose_name, svc in sage_services({"services": services}).items():
        name = sage_name(svc)
        env, prefix = svc["environment"], env_prefix(name) + "ZENOH__"
        assert env[prefix + "USER"] == name, compose_name
        assert env[prefix + "PASSWORD_FILE"] == f"{SECRETS_MOUNT}/password", compose_name
        assert secret_folders(svc) == [name], f"{compose_name} must mount its own folder of the secrets only"
    assert {sage_name(s) for s in sage_services({"services": services}).values()} <= set(IDENTITIES)
    router = services["zenoh"]
    assert secret_folders(router) == ["router"]
    assert f"{SECRETS_MOUNT}/router.json5" in router["command"]
    assert router["depends_on"]["secrets"]["condition"] == "service_completed_successfully"
    writer = services["secrets"]
    assert writer["restart"] == "no" and writer["image"] == "sage:cpu"
    (volume,) = [v for v in writer["volumes"] if v.get("source") == "secrets"]
    assert "subpath" not in volume.get("volume", {}) and not volume.get("read_only")
    assert writer["command"][:2] == ["secrets", volume["target"]]
    dockerfile = (REPO / "deploy/Dockerfile").read_text()
    assert f"chown sage:sage /var/lib/sage/memory {volume['target']}" in dockerfile, (
        "the sage user must own the folder, so that a new volume mounted there is writable"
    )


def test_the_secrets_container_writes_what_the_router_and_the_services_mount(
    compose_bin: str, tmp_path: Path
) -> None:
    """`sage secrets` run with the compose command's own arguments, into a folder standing for the volume."""
    services = model(compose_bin, ["docker-compose.yml", ROBOT_OVERRIDE], "cpu")["services"]
    command = services["secrets"]["command"]
    assert command[0] == "secrets"
    volume = command[1]
    template = tmp_path / "gateway-template.json5"
    template.write_text((REPO / "deploy/remote-memory/zenoh-gateway.json5").read_text())
    args = [str(tmp_path / "volume") if a == volume else a for a in command[1:]]
    args = [str(template) if a.endswith("gateway-template.json5") else a for a in args]
    result = subprocess.run(
        [sys.executable, "-m", "sage", "secrets", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    volume_root = tmp_path / "volume"
    mounted = {f for svc in services.values() for f in secret_folders(svc)}
    assert mounted <= {p.name for p in volume_root.iterdir()}, "every mounted folder is written"
    router = json.loads((volume_root / "router" / "router.json5").read_text())
    assert router["transport"]["auth"]["usrpwd"]["dictionary_file"] == f"{SECRETS_MOUNT}/users.txt"
    assert router["listen"]["endpoints"] == ["tcp/0.0.0.0:7447"]
    users = {
        line.partition(":")[0] for line in (volume_root / "router" / "users.txt").read_text().splitlines()
    }
    identities = {sage_name(s) for s in sage_services({"services": services}).values()} | {"operator"}
    assert identities <= users
    gateway_text = (volume_root / "gateway" / "zenoh-gateway.json5").read_text()
    memory_password = (volume_root / "memory" / "password").read_text().strip()
    assert f'password: "{memory_password}"' in gateway_text and 'user: "memory"' in gateway_text
    gateway = services["zenoh-gateway"]
    assert secret_folders(gateway) == ["gateway"]
    assert f"{SECRETS_MOUNT}/zenoh-gateway.json5" in gateway["command"]


@pytest.mark.parametrize(("profile", "detector"), [("cpu", "detector"), ("gpu", "detector-gpu")])
def test_compose_accepts_two_detectors(compose_bin: str, profile: str, detector: str, tmp_path: Path) -> None:
    """What `--scale detector=2` asks for, as a file: Compose refuses it for a service with a fixed name."""
    override = tmp_path / "scale.yml"
    override.write_text(f"services:\n  {detector}:\n    scale: 2\n")
    result = compose(
        compose_bin, ["docker-compose.yml", str(override)], profile, "config", "--format", "json"
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["services"][detector]["scale"] == 2


@pytest.mark.parametrize("profile", ["cpu", "gpu"])
def test_replicas_can_scale(compose_bin: str, profile: str) -> None:
    """Replicas need containers without a fixed name or host port: metrics are exposed, not published."""
    for compose_name, svc in sage_services(model(compose_bin, ["docker-compose.yml"], profile)).items():
        assert "container_name" not in svc, compose_name
        assert not svc.get("ports"), f"{compose_name} publishes host ports: replicas would collide"
        assert [str(p) for p in svc["expose"]] == ["9100"], compose_name


def test_profiles_choose_backends(compose_bin: str) -> None:
    """cpu runs the sim backends (the default config); gpu the real models on CUDA."""
    wanted = {
        "cpu": {"scorer": ("sim", "cpu"), "detector": ("sim", "cpu"), "memory": ("sim", "CPU:0")},
        "gpu": {"scorer": ("blip2", "cuda"), "detector": ("yoloe", "cuda"), "memory": ("sim", "CUDA:0")},
    }
    for profile, backends in wanted.items():
        services = sage_services(model(compose_bin, ["docker-compose.yml"], profile))
        found = {}
        for svc in services.values():
            name = sage_name(svc)
            config = load_config(service_class(name).config_model, name, environ=svc["environment"])
            if name in backends:
                found[name] = (config.backend, config.device)
        assert found == backends, profile
        assert {sage_name(s) for s in services.values()} == {
            "sim",
            "scorer",
            "detector",
            "memory",
            "coordinator",
        }


def test_gpu_profile_reserves_an_nvidia_gpu_and_mounts_the_models(compose_bin: str) -> None:
    services = model(compose_bin, ["docker-compose.yml"], "gpu")["services"]
    for compose_name in ("scorer-gpu", "detector-gpu", "memory-gpu"):
        svc = services[compose_name]
        assert svc["image"] == "sage:cuda" and svc["build"]["args"]["VARIANT"] == "cuda"
        (device,) = svc["deploy"]["resources"]["reservations"]["devices"]
        assert device["driver"] == "nvidia" and "gpu" in device["capabilities"], compose_name
        (models,) = [v for v in svc["volumes"] if v["target"] == "/models"]
        assert models["read_only"] and Path(models["source"]) == REPO / "models", compose_name
        plain = compose_name.removesuffix("-gpu")
        assert plain in svc["networks"]["default"]["aliases"], f"{compose_name} must answer as {plain}"
    for compose_name in ("sim", "coordinator"):
        assert "deploy" not in services[compose_name], f"{compose_name} needs no GPU"


def test_health_checks_probe_their_own_service(compose_bin: str) -> None:
    for files, profile in COMBINATIONS:
        for compose_name, svc in sage_services(model(compose_bin, files, profile)).items():
            assert svc["healthcheck"]["test"] == ["CMD", "sage-healthcheck", sage_name(svc)], compose_name
    services = model(compose_bin, ["docker-compose.yml", ROBOT_OVERRIDE], "cpu")["services"]
    for router in ("zenoh", "zenoh-gateway"):
        assert "--rest-http-port" in services[router]["command"], (
            f"{router}: its health check asks the REST plugin"
        )


@pytest.mark.parametrize("profile", ["cpu", "gpu"])
def test_robot_override_swaps_the_memory_for_a_tls_gateway(compose_bin: str, profile: str) -> None:
    services = model(compose_bin, ["docker-compose.yml", ROBOT_OVERRIDE], profile)["services"]
    assert not [n for n, s in sage_services({"services": services}).items() if sage_name(s) == "memory"]
    gateway = services["zenoh-gateway"]
    assert [p["target"] for p in gateway["ports"]] == [7448]
    (tls,) = [v for v in gateway["volumes"] if v["target"] == "/etc/sage/tls"]
    assert Path(tls["source"]) == REPO / "deploy/remote-memory/secrets/robot" and tls["read_only"]
    (template,) = [v for v in services["secrets"]["volumes"] if v["type"] == "bind"]
    assert Path(template["source"]) == REPO / "deploy/remote-memory/secrets/robot/zenoh-gateway.json5"


def test_memory_host_joins_through_its_zenoh_file(compose_bin: str) -> None:
    for profile in ("cpu", "gpu"):
        (svc,) = sage_services(model(compose_bin, [MEMORY_HOST], profile)).values()
        env = svc["environment"]
        assert env["SAGE_MEMORY__ZENOH__CONFIG_FILE"] == "/etc/sage/tls/zenoh-memory.json5"
        assert env["SAGE_MEMORY__ZENOH__SHARED_MEMORY"] == "false"
        (secrets,) = [v for v in svc["volumes"] if v["target"] == "/etc/sage/tls"]
        assert Path(secrets["source"]) == REPO / "deploy/remote-memory/secrets/memory-host"
        assert Path(svc["build"]["context"]) == REPO


# -- what a plain `docker compose up` starts (.env) --------------------------------------------------------

CPU_STACK = {
    "secrets",
    "zenoh",
    "sim",
    "scorer",
    "detector",
    "memory",
    "coordinator",
    "prometheus",
    "grafana",
}
GPU_STACK = {"secrets", "zenoh", "sim", "scorer-gpu", "detector-gpu", "memory-gpu", "coordinator"}
GPU_STACK |= {"prometheus", "grafana", "dcgm-exporter", "models-check"}


def plain_up(compose_bin: str, **variables: str) -> dict[str, Any]:
    """The model `docker compose up` would run, without any --profile: profiles come from .env."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("COMPOSE_", "SAGE_"))}
    result = subprocess.run(
        [compose_bin, "config", "--format", "json"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
        check=False,
        env={**env, **variables},
    )
    assert result.returncode == 0, result.stderr
    return dict(json.loads(result.stdout))


def test_the_compose_binary_fails_where_it_should(compose_bin: str) -> None:
    """The tests call compose-go's binary: its Python wrapper exits 0 even for a file that is not there."""
    result = compose(compose_bin, ["no-such-file.yml"], "cpu", "config", "-q")
    assert result.returncode != 0 and "no-such-file.yml" in result.stderr


def test_a_plain_up_starts_the_whole_cpu_stack(compose_bin: str) -> None:
    services = plain_up(compose_bin)["services"]
    assert set(services) == CPU_STACK
    for compose_name, svc in sage_services({"services": services}).items():
        name = sage_name(svc)
        config = load_config(service_class(name).config_model, name, environ=svc["environment"])
        if name in ("scorer", "detector", "memory"):
            assert config.backend == "sim", f"{compose_name} runs {config.backend}, not the sim backend"
    assert "SAGE_SIM__SCENE_DIR" not in services["sim"]["environment"], "the built-in simulator's home"


def test_the_gpu_stack_is_one_variable_away(compose_bin: str) -> None:
    services = plain_up(compose_bin, COMPOSE_PROFILES="gpu")["services"]
    assert set(services) == GPU_STACK
    (device,) = services["dcgm-exporter"]["deploy"]["resources"]["reservations"]["devices"]
    assert device["driver"] == "nvidia" and "gpu" in device["capabilities"]
    assert [str(p) for p in services["dcgm-exporter"]["expose"]] == ["9400"]


def test_the_gpu_models_are_checked_before_the_services_that_load_them(compose_bin: str) -> None:
    """models-check runs `sage models check` on the very model config of the gpu services, once."""
    services = plain_up(compose_bin, COMPOSE_PROFILES="gpu")["services"]
    check = services["models-check"]
    assert check["command"] == ["models", "check", "--configured"] and check["restart"] == "no"
    for name in ("scorer-gpu", "detector-gpu"):
        condition = services[name]["depends_on"]["models-check"]["condition"]
        assert condition == "service_completed_successfully", name
        models = {k: v for k, v in services[name]["environment"].items() if "MODEL" in k or "PATH" in k}
        assert models and models.items() <= check["environment"].items(), name


def test_images_are_labelled_with_the_code_version(compose_bin: str) -> None:
    version = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["version"]
    for profile in ("cpu", "gpu"):
        for compose_name, svc in plain_up(compose_bin, COMPOSE_PROFILES=profile)["services"].items():
            if svc.get("image") in SAGE_IMAGES:
                assert svc["build"]["args"]["SAGE_VERSION"] == version, compose_name
                assert "SAGE_REVISION" in svc["build"]["args"], compose_name
    app = (REPO / "deploy/Dockerfile").read_text().partition("AS app")[2]
    assert 'org.opencontainers.image.version="${SAGE_VERSION}"' in app
    assert 'org.opencontainers.image.revision="${SAGE_REVISION}"' in app
    assert re.search(r"^ARG SAGE_VERSION", app, flags=re.MULTILINE), "the ARG must be declared in the stage"


def test_the_command_line_container_reaches_the_stack(compose_bin: str) -> None:
    """`docker compose run --rm sage search bed`: not started by `up`, pointed at the router by name."""
    for profile in ("cpu", "gpu"):
        assert "sage" not in plain_up(compose_bin, COMPOSE_PROFILES=profile)["services"]
    cli = plain_up(compose_bin, COMPOSE_PROFILES="cli")["services"]["sage"]
    assert cli["image"] == "sage:cpu" and cli.get("entrypoint") is None, "the image's entrypoint is `sage`"
    assert cli["environment"]["SAGE_CONNECT"] == "tcp/zenoh:7447"
    assert cli["environment"]["SAGE_ZENOH_USER"] == "operator"
    assert cli["environment"]["SAGE_ZENOH_PASSWORD_FILE"] == f"{SECRETS_MOUNT}/password"
    assert secret_folders(cli) == ["operator"]
    assert cli["depends_on"]["zenoh"]["condition"] == "service_healthy"
    assert 'ENTRYPOINT ["sage"]' in (REPO / "deploy/Dockerfile").read_text()


# -- Dockerfile ------------------------------------------------------------------------------------------


def test_torch_alone_comes_from_its_index_without_dependencies() -> None:
    """torch and torchvision from PyTorch's index with --no-deps; everything else from the normal index."""
    stage = (REPO / "deploy/Dockerfile").read_text().partition("AS deps-cpu")[2].partition("FROM ")[0]
    commands = [c.strip() for c in re.sub(r"\\\n", " ", stage).split("&&")]
    installs = [c.removeprefix("RUN ").strip() for c in commands if "pip install" in c]
    torch_install, rest = installs
    assert "--no-deps" in torch_install and '--index-url "${TORCH_INDEX_URL}"' in torch_install
    assert "grep -E '^(torch|torchvision)==' constraints.txt" in torch_install
    assert "index-url" not in rest and "-r requirements.txt" in rest and "-c constraints.txt" in rest
    pins = [
        line
        for line in (REPO / "constraints.txt").read_text().splitlines()
        if re.match(r"^(torch|torchvision)==", line)
    ]
    dependencies = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    assert sorted(pins) == sorted(d for d in dependencies if d.startswith(("torch==", "torchvision==")))


def dockerignore_includes(path: str, patterns: list[str]) -> bool:
    """Whether Docker's context keeps ``path``: the last pattern matching it or a parent folder wins."""

    def regex(pattern: str) -> re.Pattern[str]:
        parts = re.split(r"(\*\*|\*|\?)", pattern.strip("/"))
        table = {"**": ".*", "*": "[^/]*", "?": "[^/]"}
        return re.compile("".join(table.get(p, re.escape(p)) for p in parts) + r"(/.*)?")

    included = True
    for line in patterns:
        negated = line.startswith("!")
        if regex(line.removeprefix("!")).fullmatch(path):
            included = negated
    return included


def test_dockerfile_copies_only_files_its_context_keeps() -> None:
    dockerfile = (REPO / "deploy/Dockerfile").read_text()
    ignore = [
        line.strip()
        for line in (REPO / "deploy/Dockerfile.dockerignore").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    copies = re.findall(r"^COPY\s+(?:--\S+\s+)*(.+)$", dockerfile, flags=re.MULTILINE)
    sources = [src for line in copies for src in line.split()[:-1]]
    assert "deploy/healthcheck.py" in sources
    for source in sources:
        assert (REPO / source).exists(), f"COPY {source}: no such file"
        assert dockerignore_includes(source, ignore), f"COPY {source}: excluded by Dockerfile.dockerignore"
    for kept_out in (".venv/bin/python", "runs/x", "deploy/remote-memory/secrets/robot/gateway.key"):
        assert not dockerignore_includes(kept_out, ignore), kept_out
    assert "COPY --chmod=755 deploy/healthcheck.py /usr/local/bin/sage-healthcheck" in dockerfile
    assert re.search(r"^FROM deps-\$\{VARIANT\}", dockerfile, flags=re.MULTILINE)
