"""The package is built from three folders without links, and a wheel of it works away from the checkout.

``setup.py`` maps ``sage.common`` to ``common/`` and ``sage.services`` to ``services/``; a wheel must hold
them as ``sage/common`` and ``sage/services`` together with the package data (manifests, the evaluation
configs), and run from an environment that does not see the checkout. The bare names ``common`` and
``services`` would load every module a second time (two ``Pose`` classes), so the lint bans them.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

import sage.common

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = {"sage": "src/sage", "sage/common": "common", "sage/services": "services"}
"""Where each part of the installed tree comes from (setup.py's ``package_dir``, as paths)."""
BUILD_FILES = ("pyproject.toml", "setup.py", "README.md")
"""What a build reads besides the package folders (the Dockerfile copies the same)."""


def shipped_files() -> set[str]:
    """The installed path of every module and data file (YAML, JSON) in the package folders."""
    return {
        f"{installed}/{source.relative_to(ROOT / folder).as_posix()}"
        for installed, folder in PACKAGE_DIRS.items()
        for pattern in ("*.py", "*.yaml", "*.json")
        for source in (ROOT / folder).rglob(pattern)
        if "__pycache__" not in source.parts
    }


def test_the_package_folders_hold_no_links() -> None:
    links = [p for folder in PACKAGE_DIRS.values() for p in (ROOT / folder).rglob("*") if p.is_symlink()]
    assert links == []


def test_the_checkout_root_does_not_shadow_the_package() -> None:
    """Python and lint-imports put the working folder first on sys.path: run in the checkout root, they
    must still import the installed ``sage`` (with sage.common and sage.services), so the package's own
    folder is src/sage, not a top-level sage/."""
    argv = [sys.executable, "-c", "import sage.common, sage.services, sage; print(sage.__file__)"]
    result = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert not Path(result.stdout.strip()).is_relative_to(ROOT / "sage")


def link_tree() -> Path:
    """Where this checkout's strict editable install links the package (scripts/setup.sh), else a skip."""
    installed = Path(sage.common.__file__).parents[2]
    if installed.parent != ROOT / "build":
        pytest.skip(f"not a strict editable install of this checkout (sage.common from {installed})")
    return installed


def test_the_editable_install_links_every_package_file() -> None:
    """A file added since the install is not importable until scripts/setup.sh links it."""
    tree = link_tree()
    unlinked = sorted(name for name in shipped_files() if not (tree / name).is_file())
    assert unlinked == [], f"run scripts/setup.sh to link {unlinked}"


def test_mypy_reads_the_tree_the_editable_install_links() -> None:
    """mypy_path names the link tree (its name carries the version), else mypy misses sage.common."""
    mypy_path = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["mypy_path"]
    assert Path(mypy_path.replace("$MYPY_CONFIG_FILE_DIR", str(ROOT))) == link_tree()


def test_bare_common_and_services_imports_fail_the_lint(tmp_path: Path) -> None:
    imports = [
        "import common",
        "import services.sim",
        "from common import schemas",
        "from services.sim import core",
    ]
    module = tmp_path / "bare.py"
    module.write_text("\n".join(imports) + "\n")
    config = ["--config", str(ROOT / "pyproject.toml"), "--no-cache", "--output-format", "concise"]
    argv = [sys.executable, "-m", "ruff", "check", *config, str(module)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=60, check=False)
    assert result.stdout.count("TID251") == len(imports), result.stdout + result.stderr


@pytest.mark.slow
def test_a_wheel_holds_the_package_and_runs_outside_the_checkout(tmp_path: Path) -> None:
    # Build from a copy, as the image does: an in-tree build/lib could hold files deleted since.
    source = tmp_path / "source"
    source.mkdir()
    for name in BUILD_FILES:
        shutil.copy2(ROOT / name, source / name)
    for folder in PACKAGE_DIRS.values():
        shutil.copytree(ROOT / folder, source / folder, ignore=shutil.ignore_patterns("__pycache__"))
    wheels = tmp_path / "wheels"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "--no-input"]
    # No downloads: the build backend is this environment's setuptools, and nothing comes from an index.
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", str(wheels), str(source)])
    (wheel,) = wheels.glob("sage_distributed-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    missing = sorted(shipped_files() - names)
    assert missing == [], f"not in the wheel: {missing}"
    assert not {n for n in names if n.split("/")[0] in {"common", "services"}}, "bare top-level packages"

    # A fresh environment with the wheel; its dependencies come from this one's site-packages (a .pth
    # line), so nothing is installed twice and the checkout is not on the path.
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"]).strip())
    dependencies = [p for p in sys.path if Path(p).name == "site-packages"]
    (site / "dependencies.pth").write_text("\n".join(dependencies) + "\n")
    _run([*pip, "--python", str(python), "install", "--no-deps", "--no-index", str(wheel)])

    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    where = _run(
        [str(python), "-c", "import sage.common, sage.services; print(sage.common.__file__)"], away, env
    )
    assert Path(where.strip()).is_relative_to(site)
    listed = json.loads(_run([str(venv / "bin" / "sage"), "eval", "list", "--json"], away, env))
    configs = {p.stem for p in (ROOT / "src" / "sage" / "evaluation" / "configs").glob("*.yaml")}
    assert {row["name"] for row in listed} == configs
    bare = subprocess.run(
        [str(python), "-c", "import common"], cwd=away, env=env, capture_output=True, check=False
    )
    assert bare.returncode != 0, "the wheel installs a bare `common` package"


def _run(argv: list[str], cwd: Path | None = None, env: dict[str, str] | None = None) -> str:
    result = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, f"{argv}:\n{result.stdout}\n{result.stderr}"
    return result.stdout
