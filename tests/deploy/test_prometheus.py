"""deploy/prometheus/: the scrape config, checked by promtool and against docker-compose.yml."""

from __future__ import annotations

import subprocess
from pathlib import Path

import yaml
from deploy_support import local_prometheus_config, require_tool

REPO = Path(__file__).resolve().parents[2]
PROMETHEUS = REPO / "deploy" / "prometheus"
STACK_SERVICES = ["sim", "scorer", "detector", "memory", "coordinator"]


def promtool_check(config_file: Path) -> subprocess.CompletedProcess[str]:
    promtool = require_tool("promtool")
    return subprocess.run(
        [promtool, "check", "config", str(config_file)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_config_passes_promtool() -> None:
    result = promtool_check(PROMETHEUS / "prometheus.yml")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "SUCCESS" in result.stdout


def test_the_tests_loopback_config_passes_promtool(tmp_path: Path) -> None:
    """The variant the stack tests run (static loopback targets instead of DNS) is valid too."""
    config_file = tmp_path / "prometheus.yml"
    config_file.write_text(yaml.safe_dump(local_prometheus_config({"sim": [9101], "detector": [9102, 9103]})))
    result = promtool_check(config_file)
    assert result.returncode == 0, result.stdout + result.stderr


def test_replicas_are_found_by_service_name_and_keep_their_labels() -> None:
    config = yaml.safe_load((PROMETHEUS / "prometheus.yml").read_text())
    jobs = {job["job_name"]: job for job in config["scrape_configs"]}
    sage = jobs["sage"]
    assert sage["honor_labels"] is True, "the services' own instance label (one per replica) must win"
    (dns,) = sage["dns_sd_configs"]
    assert dns["type"] == "A" and dns["port"] == 9100
    assert dns["names"] == STACK_SERVICES
    assert {"source_labels": ["__meta_dns_name"], "target_label": "service"} in sage["relabel_configs"]
    assert jobs["sage-remote"]["honor_labels"] is True


def test_remote_targets_example_is_a_file_sd_list() -> None:
    """targets/*.yml feed the sage-remote job; the example has the shape file_sd wants."""
    config = yaml.safe_load((PROMETHEUS / "prometheus.yml").read_text())
    (remote,) = [job for job in config["scrape_configs"] if job["job_name"] == "sage-remote"]
    (files,) = remote["file_sd_configs"]
    assert files["files"] == ["targets/*.yml"]
    example = yaml.safe_load((PROMETHEUS / "targets" / "remote-memory.yml.example").read_text())
    assert isinstance(example, list) and all(set(group) <= {"targets", "labels"} for group in example)
    assert example[0]["labels"] == {"service": "memory"}
