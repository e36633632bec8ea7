"""deploy/grafana/provisioning/: the datasource, the dashboard provider and the dashboards, offline.

Whether every metric the dashboards name is really exported is checked against a running stack in
test_stack.py; here the files are checked for shape, for the panels the deployment promises, and every
query is parsed by Prometheus's own PromQL parser (promtool check rules).
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml
from deploy_support import (
    EXPORTED_ON_ONE_PATH,
    GRAFANA,
    INSTALL_HINT,
    NOT_ON_DASHBOARDS,
    cross_check,
    dashboard_families,
    dashboard_files,
    dashboard_queries,
    exported_families,
    promql_metric_names,
    require_tool,
)
from prometheus_client import generate_latest

from sage.common.metrics import ServiceMetrics

REPO = Path(__file__).resolve().parents[2]
DATASOURCE = yaml.safe_load((GRAFANA / "datasources" / "prometheus.yml").read_text())["datasources"][0]


def panels() -> list[dict]:
    return [
        p for path in dashboard_files() for p in json.loads(path.read_text())["panels"] if p["type"] != "row"
    ]


def test_datasource_is_the_stacks_prometheus() -> None:
    compose = yaml.safe_load((REPO / "docker-compose.yml").read_text())
    assert DATASOURCE["type"] == "prometheus"
    assert DATASOURCE["url"] == "http://prometheus:9090" and "prometheus" in compose["services"]
    grafana = compose["services"]["grafana"]
    assert "./deploy/grafana/provisioning:/etc/grafana/provisioning:ro" in grafana["volumes"]
    home = grafana["environment"]["GF_DASHBOARDS_DEFAULT_HOME_DASHBOARD_PATH"]
    assert (GRAFANA / Path(home).relative_to("/etc/grafana/provisioning")).is_file()


def test_provider_reads_the_dashboard_folder() -> None:
    (provider,) = yaml.safe_load((GRAFANA / "dashboards" / "sage.yml").read_text())["providers"]
    assert provider["type"] == "file"
    assert provider["options"]["path"] == "/etc/grafana/provisioning/dashboards"
    assert dashboard_files(), "no dashboard JSON next to the provider"


def test_dashboards_are_well_formed() -> None:
    for path in dashboard_files():
        dashboard = json.loads(path.read_text())
        assert dashboard["uid"] and dashboard["title"]
        ids = [p["id"] for p in dashboard["panels"]]
        assert len(ids) == len(set(ids)), f"{path.name}: panel ids repeat"
        for panel in dashboard["panels"]:
            grid = panel["gridPos"]
            assert grid["x"] >= 0 and grid["x"] + grid["w"] <= 24, f"{panel['title']} is wider than the grid"
            if panel["type"] == "row":
                continue
            assert panel["datasource"]["uid"] == DATASOURCE["uid"], panel["title"]
            assert panel["targets"], f"{panel['title']} has no query"
            for target in panel["targets"]:
                assert target["datasource"]["uid"] == DATASOURCE["uid"], panel["title"]
                assert target["expr"].strip() and target["refId"], panel["title"]
        for variable in dashboard["templating"]["list"]:
            assert variable["datasource"]["uid"] == DATASOURCE["uid"]


def test_dashboards_have_the_promised_panels() -> None:
    """Loop rate per instance, latency p50/p95, GPU memory, drops, rejections, memory budget, search."""
    exprs = [expr for _, expr in dashboard_queries()]

    def has(*fragments: str) -> bool:
        return any(all(f in e for f in fragments) for e in exprs)

    assert has("rate(sage_loop_iterations_total", "[1m]")
    assert has("histogram_quantile(0.5", "sage_stage_latency_seconds_bucket")
    assert has("histogram_quantile(0.95", "sage_stage_latency_seconds_bucket")
    assert has("sage_gpu_memory_bytes", "service")
    assert has("sage_frames_dropped_total")
    assert has("sage_messages_rejected_total", "reason")
    assert has("sage_memory_blocks_used") and has("sage_memory_block_budget")
    assert has("sage_search_active") and has("sage_search_phase_info") and has("sage_search_outcomes_total")
    legends = [
        t["legendFormat"] for p in panels() for t in p["targets"] if "sage_loop_iterations" in t["expr"]
    ]
    assert all("{{instance}}" in legend and "{{service}}" in legend for legend in legends), "replicas apart"


@pytest.mark.parametrize(
    ("expr", "names"),
    [
        ('rate(sage_loop_iterations_total{service=~".*"}[1m])', {"sage_loop_iterations_total"}),
        (
            "histogram_quantile(0.95, sum by (service, stage, le) (rate(sage_stage_latency_seconds_bucket[1m])))",
            {"sage_stage_latency_seconds_bucket"},
        ),
        ("max by (phase) (sage_search_phase_info) == 1", {"sage_search_phase_info"}),
        ("a_total / on (instance) group_left (kind) b > bool 1e3", {"a_total", "b"}),
        ('up{job="sage", instance=~"x:.*"} offset 5m', {"up"}),
    ],
)
def test_metric_names_are_read_from_promql(expr: str, names: set[str]) -> None:
    assert promql_metric_names(expr) == names


def test_every_query_parses(tmp_path: Path) -> None:
    """Each dashboard query as a recording rule: promtool parses it with Prometheus's own PromQL parser."""
    promtool = require_tool("promtool")
    rules = [
        {"record": f"sage:dashboard:q{i}", "expr": expr} for i, (_, expr) in enumerate(dashboard_queries())
    ]
    rule_file = tmp_path / "dashboard-rules.yml"
    rule_file.write_text(yaml.safe_dump({"groups": [{"name": "dashboard", "rules": rules}]}))
    result = subprocess.run(
        [promtool, "check", "rules", str(rule_file)], capture_output=True, text=True, timeout=60, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert f"SUCCESS: {len(rules)} rules found" in result.stdout


SERVICE_METRIC = re.compile(r"\.(set_gauge|count)\(\s*\"(sage_\w+)\"")
"""A service-specific gauge or counter: ``metrics.set_gauge("sage_...", ...)`` / ``metrics.count(...)``."""


def code_families() -> set[str]:
    """Every family a service can export: the runtime's own (ServiceMetrics) and each service's extras.

    The extras are created on first use, so they are read from the code here; test_stack.py checks the
    same against the pages a running stack serves.
    """
    families = exported_families(generate_latest(ServiceMetrics("any", "any").registry).decode())
    for folder in ("services", "common", "src/sage"):
        for path in (REPO / folder).rglob("*.py"):
            for kind, name in SERVICE_METRIC.findall(path.read_text()):
                families.add(name.removesuffix("_total") if kind == "count" else name)
    return families


def test_every_metric_is_on_a_dashboard_or_deliberately_absent() -> None:
    families = code_families()
    assert {"sage_memory_frame_bytes", "sage_search_active", "sage_message_bytes"} <= families
    not_exported, not_shown = cross_check(families)
    assert not not_exported, f"named in a dashboard but exported by no service: {not_exported}"
    assert not not_shown, (
        f"exported but on no dashboard (add a panel or a NOT_ON_DASHBOARDS reason): {not_shown}"
    )
    stale = {
        name for name in NOT_ON_DASHBOARDS if name not in families or name in dashboard_families(families)
    }
    assert not stale, f"NOT_ON_DASHBOARDS names what is not exported, or is on a dashboard: {stale}"
    one_path = {name for name in EXPORTED_ON_ONE_PATH if name not in dashboard_families(families)}
    assert not one_path, f"EXPORTED_ON_ONE_PATH names what no dashboard shows: {one_path}"


# -- Grafana's own schema ----------------------------------------------------------------------------------
# No Grafana server can be installed here from a package registry (Debian has no grafana package; PyPI's
# and npm's "grafana" packages are clients and libraries), so the dashboards are checked against the
# schema Grafana publishes with its frontend: @grafana/schema's TypeScript types, generated from
# Grafana's CUE schema. tsc checks each dashboard as an object literal of type Dashboard (so a key the
# schema does not know is an error, as is a wrong type or enum value), and each panel's options against
# its plugin's Options type (timeseries, stat, bargauge; options the plugin defaults may be left out).

SCHEMA_TOOLS = REPO / ".venv" / "dashboard-schema" / "node_modules"
SCHEMA_TYPES = SCHEMA_TOOLS / "@grafana" / "schema" / "dist" / "types" / "raw"
PANEL_OPTION_TYPES = {"timeseries": "timeseries", "stat": "stat", "bargauge": "bargauge"}
TYPESCRIPT_PRELUDE = """\
import type * as raw from "{raw}/dashboard/x/types.gen";
{plugins}
// JSON spells an enum member by its value ("table"), TypeScript by its name: compare values.
type Json<T> = T extends string ? `${{T}}` : T extends readonly (infer E)[] ? Json<E>[]
  : T extends object ? {{ [K in keyof T]: Json<T[K]> }} : T;
// Panel options may leave out what the plugin's defaults fill in when Grafana loads the dashboard.
type Options<T> = T extends string ? `${{T}}` : T extends readonly (infer E)[] ? Options<E>[]
  : T extends object ? {{ [K in keyof T]?: Options<T[K]> }} : T;
"""


def typescript_check(dashboards: dict[str, dict], workdir: Path) -> subprocess.CompletedProcess[str]:
    """``tsc --noEmit --strict`` over the dashboards, each as typed constants; the compiler's verdict."""
    tsc = SCHEMA_TOOLS / ".bin" / "tsc"
    if not tsc.is_file() or not SCHEMA_TYPES.is_dir():
        pytest.skip(f"TypeScript and @grafana/schema are not installed ({INSTALL_HINT})")
    plugins = "\n".join(
        f'import type * as {name} from "{SCHEMA_TYPES}/composable/{folder}/panelcfg/x/types.gen";'
        for name, folder in PANEL_OPTION_TYPES.items()
    )
    lines = [TYPESCRIPT_PRELUDE.format(raw=SCHEMA_TYPES, plugins=plugins)]
    for n, (name, dashboard) in enumerate(sorted(dashboards.items())):
        lines.append(f"// {name}\nexport const dashboard{n}: Json<raw.Dashboard> = {json.dumps(dashboard)};")
        for panel in dashboard["panels"]:
            if panel["type"] in PANEL_OPTION_TYPES and "options" in panel:
                plugin = PANEL_OPTION_TYPES[panel["type"]]
                lines.append(
                    f"// {name}: {panel['title']}\n"
                    f"export const options{n}_{panel['id']}: Options<{plugin}.Options> = "
                    f"{json.dumps(panel['options'])};"
                )
    source = workdir / "dashboards.ts"
    source.write_text("\n".join(lines) + "\n")
    argv = [str(tsc), "--noEmit", "--strict", "--target", "es2022", "--module", "es2022"]
    argv += ["--moduleResolution", "bundler", "--skipLibCheck", "false", str(source)]
    return subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)


@pytest.mark.slow  # tsc takes about ten seconds on two cores
def test_dashboards_match_grafanas_own_schema(tmp_path: Path) -> None:
    dashboards = {path.name: json.loads(path.read_text()) for path in dashboard_files()}
    result = typescript_check(dashboards, tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.slow
def test_the_schema_check_catches_a_broken_dashboard(tmp_path: Path) -> None:
    """An unknown key, a wrong type and an unknown enum value, each in its own copy: tsc names all three."""
    damages = {
        "unknown-key.json": (
            lambda d: d["panels"][1].update(gridPoss=d["panels"][1].pop("gridPos")),
            "gridPoss",
        ),
        "wrong-type.json": (lambda d: d.update(graphTooltip="shared"), "DashboardCursorSync"),
        "enum-value.json": (lambda d: d["panels"][1]["options"].update(colorMode="rainbow"), '"rainbow"'),
    }
    broken = {}
    for name, (damage, _) in damages.items():
        dashboard = json.loads(dashboard_files()[0].read_text())
        assert dashboard["panels"][1]["type"] == "stat"
        damage(dashboard)
        broken[name] = dashboard
    result = typescript_check(broken, tmp_path)
    errors = [line for line in result.stdout.splitlines() if "error TS" in line]
    assert result.returncode != 0
    for _, complaint in damages.values():
        assert [e for e in errors if complaint in e], f"no error names {complaint}:\n{result.stdout}"
