"""deploy/remote-memory/: the credentials script, the Zenoh configs, and a memory on another "machine".

The fast tests run make-certs.sh into a temporary folder and check the TLS gateway's rules on loopback
with the very files it wrote: the memory host gets in with the test CA and its password, and nobody
else does. The slow test puts the memory in a network namespace of its own, joined to the robot's
namespace by a veth pair only, and runs whole searches through the gateway, also with 20 ms of
added latency each way.
"""

from __future__ import annotations

import json
import os
import re
import signal
import stat
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh
from deploy_support import (
    PYTHON,
    REPO,
    ROBOT_ADDRESS,
    STACK_SERVICES,
    Host,
    Processes,
    exported_names,
    require_tool,
    run,
    wait_until,
)
from prometheus_client.parser import text_string_to_metric_families

from sage.access_control import (
    LINK_PLACEHOLDERS,
    access_control,
    gateway_config,
    router_config,
    write_credentials,
)
from sage.access_control import Credentials as StackCredentials
from sage.common.config import ZenohConfig
from sage.common.transport import free_tcp_port, zenoh_config

REMOTE = REPO / "deploy" / "remote-memory"
MAKE_CERTS = REMOTE / "make-certs.sh"
ZENOH_FILES = sorted(REMOTE.glob("*.json5"))
LINK = set(LINK_PLACEHOLDERS)


@dataclass(frozen=True)
class Credentials:
    root: Path
    gateway_port: int

    @property
    def gateway_config(self) -> Path:
        return self.root / "robot" / "zenoh-gateway.json5"

    @property
    def memory_config(self) -> Path:
        return self.root / "memory-host" / "zenoh-memory.json5"

    @property
    def memory_password(self) -> Path:
        return self.root / "memory-host" / "memory.password"


def make_certs(
    out: Path, port: int, *names: str, extra: tuple[str, ...] = ()
) -> subprocess.CompletedProcess[str]:
    require_tool("openssl")
    return subprocess.run(
        ["bash", str(MAKE_CERTS), "-o", str(out), "-H", "-p", str(port), *extra, *names],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


@pytest.fixture(scope="module")
def loopback_credentials(tmp_path_factory: pytest.TempPathFactory) -> Credentials:
    """Credentials for a gateway reached as tls/127.0.0.1:PORT (the certificate names that address only)."""
    port = free_tcp_port()
    root = tmp_path_factory.mktemp("secrets")
    result = make_certs(root, port, "127.0.0.1")
    assert result.returncode == 0, result.stderr
    return Credentials(root, port)


# -- make-certs.sh -------------------------------------------------------------------------------------


def test_make_certs_writes_a_ca_a_gateway_certificate_and_secrets(tmp_path: Path) -> None:
    result = make_certs(tmp_path, 7448, "robot.example", "198.18.0.1")
    assert result.returncode == 0, result.stderr
    files = {p.relative_to(tmp_path).as_posix(): p for p in tmp_path.rglob("*") if p.is_file()}
    assert set(files) == {
        "ca/ca.pem",
        "robot/gateway.pem",
        "robot/gateway.key",
        "robot/users.txt",
        "robot/zenoh-gateway.json5",
        "memory-host/ca.pem",
        "memory-host/zenoh-memory.json5",
        "memory-host/memory.password",
    }  # the CA key is not kept beside the secrets (-k DIR keeps it elsewhere)
    for secret in ("robot/gateway.key", "robot/users.txt", "memory-host/memory.password"):
        assert stat.S_IMODE(files[secret].stat().st_mode) == 0o600, secret
    verify = run(["openssl", "verify", "-CAfile", str(files["ca/ca.pem"]), str(files["robot/gateway.pem"])])
    assert verify.stdout.strip().endswith(": OK")
    san = run(["openssl", "x509", "-in", str(files["robot/gateway.pem"]), "-noout", "-ext", "subjectAltName"])
    assert "DNS:robot.example" in san.stdout and "IP Address:198.18.0.1" in san.stdout
    user, _, password = files["robot/users.txt"].read_text().strip().partition(":")
    memory = files["memory-host/zenoh-memory.json5"].read_text()
    assert files["memory-host/memory.password"].read_text().strip() == password and len(password) == 48
    assert password not in memory and "usrpwd" not in memory  # no secret in a config file
    gateway_acl = zenoh.Config.from_file(str(files["robot/zenoh-gateway.json5"])).get_json("access_control")
    assert _without_nulls(json.loads(gateway_acl)) == access_control({"memory": user})
    shipped = json.loads((REMOTE / "gateway-acl.json").read_text())
    assert shipped == access_control({"memory": "@USER@"}), "regenerate gateway-acl.json (docs/operations.md)"
    assert '"tls/robot.example:7448"' in memory
    for rendered, left in (("memory-host/zenoh-memory.json5", set()), ("robot/zenoh-gateway.json5", LINK)):
        # the gateway's link credentials are the stack's, which `sage secrets` fills in (gateway_config)
        assert set(re.findall(r"@[A-Z_]+@", files[rendered].read_text())) == left, (
            f"{rendered}: a field was not filled in"
        )
    kept = make_certs(tmp_path / "other", 7448, "robot.example", extra=("-k", str(tmp_path / "ca-key")))
    assert kept.returncode == 0, kept.stderr
    assert stat.S_IMODE((tmp_path / "ca-key" / "ca.key").stat().st_mode) == 0o600
    inside = make_certs(
        tmp_path / "third", 7448, "robot.example", extra=("-k", str(tmp_path / "third" / "k"))
    )
    assert inside.returncode == 2 and "outside" in inside.stderr
    again = make_certs(tmp_path, 7448, "robot.example")
    assert again.returncode == 1 and "-f replaces them" in again.stderr, (
        "credentials are never overwritten silently"
    )


def _without_nulls(value: Any) -> Any:
    """Zenoh's parsed config, without the fields it fills in as null."""
    if isinstance(value, dict):
        return {k: _without_nulls(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_nulls(v) for v in value]
    return value


def test_make_certs_writes_container_paths_by_default(tmp_path: Path) -> None:
    """Without -H the configs name the mount point of the compose files, /etc/sage/tls."""
    result = subprocess.run(
        ["bash", str(MAKE_CERTS), "-o", str(tmp_path), "gateway.example"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert '"/etc/sage/tls/gateway.pem"' in (tmp_path / "robot" / "zenoh-gateway.json5").read_text()
    assert '"/etc/sage/tls/ca.pem"' in (tmp_path / "memory-host" / "zenoh-memory.json5").read_text()


def test_secrets_folder_is_never_committed() -> None:
    assert (REMOTE / "secrets" / ".gitignore").read_text().splitlines()[-2:] == ["*", "!.gitignore"]


# -- Zenoh configs ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", ZENOH_FILES, ids=lambda p: p.name)
def test_zenoh_files_are_zenoh_configs(path: Path) -> None:
    """Zenoh 1.x rejects unknown keys, so loading a file checks every key against this version."""
    zenoh.Config.from_file(str(path))


def test_rendered_configs_load_and_keep_links_off_shared_memory(loopback_credentials: Credentials) -> None:
    for path in (loopback_credentials.gateway_config, loopback_credentials.memory_config):
        config = zenoh.Config.from_file(str(path))
        assert json.loads(config.get_json("transport/shared_memory/enabled")) is False
        assert json.loads(config.get_json("scouting/multicast/enabled")) is False
    gateway = zenoh.Config.from_file(str(loopback_credentials.gateway_config))
    assert json.loads(gateway.get_json("transport/auth/usrpwd/dictionary_file")).endswith("robot/users.txt")


# -- the gateway's rules, on loopback ------------------------------------------------------------------


@dataclass
class Gateway:
    internal: str
    stack: StackCredentials
    sessions: list[zenoh.Session]

    def robot_session(self, identity: str) -> zenoh.Session:
        """A session on the stack's router logged in as one of the stack's identities."""
        session = zenoh.open(
            zenoh_config(
                ZenohConfig(
                    mode="client",
                    connect=[self.internal],
                    user=identity,
                    password_file=str(self.stack.password_file(identity)),
                )
            )
        )
        self.sessions.append(session)
        return session


@pytest.fixture
def gateway(loopback_credentials: Credentials, tmp_path: Path) -> Iterator[Gateway]:
    """The stack's router (its passwords and ACL) and the TLS gateway in front of it, as Zenoh sessions.

    The gateway's config is make-certs.sh's with the link credentials `sage secrets` fills in: it logs
    in to the stack's router as the memory.
    """
    internal = f"tcp/127.0.0.1:{free_tcp_port()}"
    stack = write_credentials(tmp_path / "stack-secrets")
    internal_cfg = ZenohConfig(
        mode="router", config_file=str(router_config([internal], stack)), listen=[internal]
    )
    sessions = [zenoh.open(zenoh_config(internal_cfg))]
    gateway_cfg = ZenohConfig(
        mode="router",
        config_file=str(gateway_config(loopback_credentials.gateway_config, stack)),
        listen=[f"tls/127.0.0.1:{loopback_credentials.gateway_port}"],
        connect=[internal],
        shared_memory=False,
    )
    sessions.append(zenoh.open(zenoh_config(gateway_cfg)))
    yield Gateway(internal, stack, sessions)
    for session in reversed(sessions):
        session.close()


def memory_host_config(credentials: Credentials, tmp_path: Path, **replace: str) -> zenoh.Config:
    """The memory host's config as `sage run memory` builds it, with text of the file replaced."""
    text = credentials.memory_config.read_text()
    for old, new in replace.items():
        if old == "password":  # the password file's content, not the config's
            continue
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "memory.json5"
    path.write_text(text)
    password = replace.get("password", credentials.memory_password.read_text())
    password_file = tmp_path / "memory.password"
    password_file.write_text(password)
    user = credentials.root.joinpath("robot", "users.txt").read_text().partition(":")[0]
    config = zenoh_config(
        ZenohConfig(
            mode="client",
            config_file=str(path),
            shared_memory=False,
            user=user,
            password_file=str(password_file),
        )
    )
    config.insert_json5("connect/timeout_ms", "0")  # a refused link fails at once instead of retrying
    return config


def test_memory_host_reaches_the_stack_through_the_gateway(
    gateway: Gateway, loopback_credentials: Credentials, tmp_path: Path
) -> None:
    robot = gateway.robot_session("coordinator")
    remote = zenoh.open(memory_host_config(loopback_credentials, tmp_path))
    gateway.sessions.append(remote)
    remote.declare_queryable("sage/robot0/memory/stats", lambda q: q.reply(q.key_expr, b"remote"))
    replies = wait_until(
        lambda: [r.ok.payload.to_bytes() for r in robot.get("sage/robot0/memory/stats", timeout=2.0) if r.ok],
        20,
        "the stack to reach the remote queryable",
    )
    assert replies == [b"remote"]


def test_the_memory_hosts_identity_opens_only_what_the_memory_owns(
    gateway: Gateway, loopback_credentials: Credentials, tmp_path: Path
) -> None:
    robot = gateway.robot_session("sim")  # the owner of nav/goto
    served: list[str] = []
    robot.declare_queryable(
        "sage/robot0/nav/goto", lambda q: (served.append("nav"), q.reply(q.key_expr, b""))
    )
    prompts: list[bytes] = []
    robot.declare_subscriber("sage/robot0/task/prompt", lambda s: prompts.append(s.payload.to_bytes()))
    tokens: list[str] = []
    robot.liveliness().declare_subscriber("sage/robot0/alive/**", lambda s: tokens.append(str(s.key_expr)))
    remote = zenoh.open(memory_host_config(loopback_credentials, tmp_path))
    gateway.sessions.append(remote)
    remote.liveliness().declare_token("sage/robot0/alive/memory/remote")  # its own: allowed
    remote.liveliness().declare_token("sage/robot0/alive/detector/forged")
    remote.put("sage/robot0/task/prompt", b"forged")
    wait_until(lambda: "sage/robot0/alive/memory/remote" in tokens, 20, "the memory's own token")
    assert [r.ok for r in remote.get("sage/robot0/nav/goto", timeout=3.0) if r.ok] == []
    time.sleep(1.0)
    assert served == [] and prompts == [] and "sage/robot0/alive/detector/forged" not in tokens


def test_the_gateway_must_log_in_to_the_stacks_router(
    gateway: Gateway, loopback_credentials: Credentials, tmp_path: Path
) -> None:
    """make-certs.sh's file alone (no link credentials filled in) cannot join the stack's router."""
    unrendered = ZenohConfig(
        mode="router",
        config_file=str(loopback_credentials.gateway_config),
        listen=[f"tls/127.0.0.1:{free_tcp_port()}"],
        connect=[gateway.internal],
        shared_memory=False,
    )
    stranger = zenoh.open(zenoh_config(unrendered))
    gateway.sessions.append(stranger)
    time.sleep(2.0)
    assert str(stranger.info.zid()) not in {str(z) for z in gateway.sessions[0].info.routers_zid()}
    assert len(list(gateway.sessions[0].info.routers_zid())) == 1  # the rendered gateway only


def test_gateway_config_needs_the_link_placeholders(tmp_path: Path) -> None:
    template = tmp_path / "old.json5"
    template.write_text('{ mode: "router" }')
    with pytest.raises(ValueError, match=r"make-certs\.sh -f"):
        gateway_config(template, write_credentials(tmp_path / "s"))


def refusal(credentials: Credentials, case: str) -> tuple[str, str]:
    """What to change in the memory host's file so that the gateway must refuse it."""
    if case == "password":
        return "password", "0" * 48
    if case == "untrusted":  # no root CA of ours: the gateway's certificate is checked against none
        return "root_ca_certificate", "listen_certificate"
    return "tls/127.0.0.1:", "tls/localhost:"  # a host name the certificate does not carry


@pytest.mark.parametrize("case", ["password", "untrusted", "wrong-name"])
def test_gateway_refuses_everyone_else(
    gateway: Gateway, loopback_credentials: Credentials, tmp_path: Path, case: str
) -> None:
    old, new = refusal(loopback_credentials, case)
    config = memory_host_config(loopback_credentials, tmp_path, **{old: new})
    with pytest.raises(zenoh.ZError):
        zenoh.open(config).close()


# -- two machines ------------------------------------------------------------------------------------

GATEWAY_PORT = 7448
RELAY_PORT = 7449
DELAY_MS = 20
SEARCH_PROMPT = "bed"
SEARCH_TIME_LIMIT_S = 240.0


def netem_works(host: Host) -> bool:
    """Whether this kernel has sch_netem (many container and VM kernels are built without it)."""
    added = run(
        ["ip", "netns", "exec", host.netns, "tc", "qdisc", "add", "dev", host.device, "root", "netem"],
        check=False,
    )
    if added.returncode != 0:
        return False
    run(["ip", "netns", "exec", host.netns, "tc", "qdisc", "del", "dev", host.device, "root"])
    return True


def robot_cli(
    robot: Host, router: str, *args: str, timeout_s: float = 60.0
) -> subprocess.CompletedProcess[str]:
    return robot.exec([PYTHON, "-m", "sage", *args, "--connect", router], timeout_s=timeout_s, check=False)


def probe(robot: Host, router: str, *args: str) -> dict:
    result = robot.exec([PYTHON, str(REPO / "tests/deploy/memory_probe.py"), "--connect", router, *args])
    return dict(json.loads(result.stdout))


def memory_frames_received(memory_host: Host, metrics_port: int) -> tuple[float, dict[str, float]]:
    """RGB-D frames the remote memory accepted so far, and its sage_memory_* samples."""
    script = "import sys, urllib.request; sys.stdout.write(urllib.request.urlopen(sys.argv[1], timeout=5).read().decode())"
    text = memory_host.exec([PYTHON, "-c", script, f"http://127.0.0.1:{metrics_port}/metrics"]).stdout
    frames = 0.0
    memory: dict[str, float] = {}
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name == "sage_messages_received_total" and sample.labels["key"].endswith(
                ("/sensors/rgbd", "/sensors/rgbd_compressed")
            ):
                frames += sample.value
            if sample.name.startswith("sage_memory_"):
                memory[sample.name] = memory.get(sample.name, 0.0) + sample.value
    assert exported_names(text), "the memory's metrics page is empty"
    assert "sage_memory_frame_bytes" in memory, "a memory taking compressed frames reports their size"
    return frames, memory


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_memory_on_another_host_over_tls(
    two_hosts: tuple[Host, Host],
    processes: Processes,
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The memory alone in its namespace, the rest in the robot's; only Zenoh over TLS (+ password) between.

    Two searches for the same object: the first explores, the second (with 20 ms added each way) can
    use what the remote memory kept. Both must succeed. The bytes the memory host receives per frame are
    measured on its interface and reported.
    """
    robot, memory_host = two_hosts
    secrets = tmp_path / "secrets"
    made = make_certs(secrets, GATEWAY_PORT, ROBOT_ADDRESS)
    assert made.returncode == 0, made.stderr
    credentials = Credentials(secrets, GATEWAY_PORT)
    use_netem = netem_works(robot)
    router = "tcp/127.0.0.1:7447"  # the robot's own loopback: the memory host cannot reach it
    env = dict(os.environ)
    for name in ("router", *STACK_SERVICES):
        env[f"SAGE_{name.upper()}__METRICS_HOST"] = "127.0.0.1"
    env["SAGE_SIM__COMPRESSED_RATE_HZ"] = "2"  # what docker-compose.robot.yml sets for a remote memory
    robot_services = [s for s in STACK_SERVICES if s != "memory"]
    run_dir = tmp_path / "robot-run"
    processes.start(
        "robot-stack",
        [
            PYTHON,
            "-m",
            "sage",
            "up",
            *robot_services,
            "--router",
            router,
            "--access-control",  # as the compose stack: passwords and the ACL on the robot's router
            "--run-dir",
            str(run_dir),
            "--log-dir",
            str(tmp_path / "robot-logs"),
        ],
        env,
        stop_signal=signal.SIGINT,
        netns=robot.netns,
    )
    stack = StackCredentials(run_dir / "secrets")
    wait_until(lambda: stack.dictionary.is_file(), 60, "sage up to write its credentials", processes.logs)
    # what `sage secrets RUN_DIR/secrets --gateway-template ...` does: the gateway logs in as the memory
    gateway_file = gateway_config(credentials.gateway_config, stack)
    monkeypatch.setenv("SAGE_ZENOH_USER", "operator")  # the CLI and the probe below are operators
    monkeypatch.setenv("SAGE_ZENOH_PASSWORD_FILE", str(stack.password_file("operator")))
    gateway_env = dict(
        os.environ,
        SAGE_ROUTER__INSTANCE="gateway",
        SAGE_ROUTER__METRICS_HOST="127.0.0.1",
        SAGE_ROUTER__ZENOH__CONFIG_FILE=str(gateway_file),
        SAGE_ROUTER__ZENOH__LISTEN=json.dumps([f"tls/{ROBOT_ADDRESS}:{GATEWAY_PORT}"]),
        SAGE_ROUTER__ZENOH__CONNECT=json.dumps([router]),
        SAGE_ROUTER__ZENOH__SHARED_MEMORY="false",
    )
    processes.start("gateway", [PYTHON, "-m", "sage", "router"], gateway_env, netns=robot.netns)
    memory_env = dict(
        os.environ,
        SAGE_MEMORY__ZENOH__CONFIG_FILE=str(credentials.memory_config),
        SAGE_MEMORY__ZENOH__USER="sage-memory",
        SAGE_MEMORY__ZENOH__PASSWORD_FILE=str(credentials.memory_password),
        SAGE_MEMORY__ZENOH__MODE="client",
        SAGE_MEMORY__INPUT="compressed",
        SAGE_MEMORY__ZENOH__SHARED_MEMORY="false",
        SAGE_MEMORY__METRICS_PORT="9100",
        SAGE_MEMORY__METRICS_HOST="127.0.0.1",
    )
    relay = None
    if not use_netem:  # the memory's link goes through the delaying relay, at no delay until asked
        relay = processes.start(
            "delay-relay",
            [
                PYTHON,
                str(REPO / "tests/deploy/delay_relay.py"),
                f"{ROBOT_ADDRESS}:{RELAY_PORT}",
                f"{ROBOT_ADDRESS}:{GATEWAY_PORT}",
                "--delay-ms",
                str(DELAY_MS),
            ],
            netns=robot.netns,
        )
        memory_env["SAGE_MEMORY__ZENOH__CONNECT"] = json.dumps([f"tls/{ROBOT_ADDRESS}:{RELAY_PORT}"])
    processes.start("memory", [PYTHON, "-m", "sage", "run", "memory"], memory_env, netns=memory_host.netns)

    def logs() -> str:
        tails = [processes.logs()]
        tails += [
            f"  {p.stem}| " + "\n  ".join(p.read_text(errors="replace").splitlines()[-20:])
            for p in sorted((tmp_path / "robot-logs").glob("*.log"))
        ]
        return "\n".join(tails)

    def all_up() -> bool:
        if processes.exited():
            pytest.fail(f"a process exited:\n{logs()}")
        pinged = robot_cli(robot, router, "ping", "--json", "--timeout-s", "3")
        live = {e["service"] for e in json.loads(pinged.stdout or "[]") if e["health"]}
        return set(STACK_SERVICES) <= live

    wait_until(all_up, 300, "all five services, the memory through the gateway", logs)
    plain = memory_host.exec(
        [PYTHON, "-c", f"import socket; socket.create_connection(('{ROBOT_ADDRESS}', 7447), timeout=3)"],
        check=False,
    )
    assert plain.returncode != 0, "the memory host must reach the robot only through the TLS gateway"

    frames_before, _ = memory_frames_received(memory_host, 9100)
    rx_before = memory_host.rx_bytes()
    first = robot_cli(
        robot, router, "search", SEARCH_PROMPT, "--time-limit-s", str(SEARCH_TIME_LIMIT_S), timeout_s=900
    )
    assert first.returncode == 0, f"first search: {first.stdout}{first.stderr}\n{logs()}"
    rx_after = memory_host.rx_bytes()
    frames_after, memory_metrics = memory_frames_received(memory_host, 9100)
    stats = probe(robot, router, "stats")
    assert stats["keyframes_integrated"] > 0 and stats["regions"] > 0, stats
    remembered = probe(robot, router, "query", SEARCH_PROMPT)
    assert remembered["nodes"], "the remote memory remembers nothing of the search"
    rtt_plain = probe(robot, router, "rtt")["median_s"]

    if use_netem:
        for host in (robot, memory_host):
            host.exec(["tc", "qdisc", "add", "dev", host.device, "root", "netem", "delay", f"{DELAY_MS}ms"])
    else:
        assert relay is not None
        relay.popen.send_signal(signal.SIGUSR1)
    rtt_delayed = wait_until(
        lambda: (r := probe(robot, router, "rtt")["median_s"]) >= 2 * DELAY_MS / 1000 and r,
        30,
        f"{DELAY_MS} ms each way to show in the round trip",
    )
    second = robot_cli(
        robot, router, "search", SEARCH_PROMPT, "--time-limit-s", str(SEARCH_TIME_LIMIT_S), timeout_s=900
    )
    assert second.returncode == 0, (
        f"search with {DELAY_MS} ms added: {second.stdout}{second.stderr}\n{logs()}"
    )

    frames = frames_after - frames_before
    assert frames > 0, "no frame reached the remote memory"
    report = {
        "delay": f"{DELAY_MS} ms each way by "
        + ("netem" if use_netem else "tests/deploy/delay_relay.py (no sch_netem)"),
        "wire_bytes_per_frame": round((rx_after - rx_before) / frames),
        "frames": int(frames),
        "memory_rtt_ms": {"plain": round(rtt_plain * 1000, 1), "delayed": round(rtt_delayed * 1000, 1)},
        "searches": [first.stdout.strip().splitlines()[-1], second.stdout.strip().splitlines()[-1]],
        "memory": {k: v for k, v in memory_metrics.items() if "frame_bytes" in k},
    }
    (tmp_path / "remote-memory-report.json").write_text(json.dumps(report, indent=2))
    with capsys.disabled():
        print(f"\nremote memory over TLS: {json.dumps(report)}")
