"""A non-editable install works from anywhere: the shipped scenarios and models come inside the
package (apf_mj/_data, mapped onto the top-level folders), and nothing writes into it.

The package is built from a copy of the checkout (pip builds in the source tree: build/,
*.egg-info) and installed with ``pip install --no-deps --no-build-isolation --target TMP``
(offline: the build uses this environment's setuptools); every command then runs as
``python -m apf_mj.cli`` with ``PYTHONPATH=TMP`` from another folder.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from apf_mj.scenario import tomllib

pytestmark = pytest.mark.slow  # system tests: a non-editable install run from another folder

ROOT = Path(__file__).resolve().parents[1]
DATA_PACKAGES = {"apf_mj._data.scenarios": "scenarios", "apf_mj._data.models": "models"}


def _tree(folder: Path) -> dict[str, tuple[int, int]]:
    """Every file under ``folder`` but caches (``__pycache__``: bytecode, and the kernels' stamp
    of their numba cache, apf_mj/kernels/__pycache__/registry.txt) -> (size, mtime)."""
    return {
        str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in folder.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    }


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(site folder, a working folder elsewhere, run(*args) -> CompletedProcess)."""
    pytest.importorskip("setuptools", minversion="77")
    base = tmp_path_factory.mktemp("install")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    skip = shutil.ignore_patterns("__pycache__", "*.pyc", "_data")
    for name in ("apf_mj", "scenarios", "models"):
        shutil.copytree(ROOT / name, src / name, ignore=skip)
    site = base / "site"
    done = subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-build-isolation", "-q"]
        + ["--disable-pip-version-check", "--target", str(site), str(src)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    work = base / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "APF_MJ_"))}
    env["PYTHONPATH"] = str(site)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["NUMBA_CACHE_DIR"] = str(base / "numba-cache")  # numba's cache, not in the package

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, *args], cwd=work, env=env, capture_output=True, text=True, timeout=300
        )

    before = _tree(site)
    yield site, work, run
    assert _tree(site) == before, "a command wrote into the installed package"


def test_the_installed_package_is_the_one_imported(installed):
    site, work, run = installed
    r = run(
        "-c",
        "import apf_mj, apf_mj.resources as r; print(apf_mj.__file__); "
        "print(r.scenario_dir()); print(r.models_dir()); print(r.checkout_root()); "
        "print(r.model_output_dir())",
    )
    assert r.returncode == 0, r.stderr
    init, scenarios, models, checkout, out = r.stdout.split("\n")[:5]
    assert Path(init) == site / "apf_mj" / "__init__.py"
    assert Path(scenarios) == site / "apf_mj" / "_data" / "scenarios"
    assert Path(models) == site / "apf_mj" / "_data" / "models"
    assert checkout == "None" and out == "models"  # apf-mj model writes ./models
    assert (site / "apf_mj" / "py.typed").is_file()


def test_the_shipped_files_are_the_checkouts(installed):
    site, _, _ = installed
    for package, folder in DATA_PACKAGES.items():
        shipped = site / Path(*package.split("."))
        want = sorted(p.name for p in (ROOT / folder).iterdir() if p.suffix in (".toml", ".xml"))
        assert sorted(p.name for p in shipped.iterdir()) == want
        for name in want:
            assert (shipped / name).read_bytes() == (ROOT / folder / name).read_bytes()


def test_list_version_check_run(installed):
    site, work, run = installed
    r = run("-m", "apf_mj.cli", "--version")
    assert r.returncode == 0 and r.stdout.strip() == "apf-mj 0.1.0"
    r = run("-m", "apf_mj.cli", "list")
    assert r.returncode == 0, r.stderr
    assert "paper_gantry" in r.stdout and "sweep_gantry" in r.stdout
    assert f"in {site / 'apf_mj' / '_data' / 'scenarios'}" in r.stdout
    r = run("-m", "apf_mj.cli", "check", "paper_gantry", "sweep_gantry")
    assert r.returncode == 0, r.stderr
    assert "paper_gantry: ok" in r.stdout and "sweep_gantry: ok" in r.stdout
    # a short kinematic run (the numpy planner: little to compile in a fresh numba cache)
    r = run(
        "-m",
        "apf_mj.cli",
        "run",
        "paper_gantry",
        "--kinematic",
        "--set",
        "planner.max_steps=20",
        "--set",
        'planner.implementation="reference"',
        "--trajectory",
        "out.csv",
    )
    assert r.returncode in (0, 1), r.stderr
    assert "paper_gantry [start 0] kinematic" in r.stdout
    assert (work / "out.csv").read_text().startswith("episode,time,q1")


def test_model_writes_into_the_current_folder(installed):
    site, work, run = installed
    r = run("-m", "apf_mj.cli", "model")
    assert r.returncode == 0, r.stderr
    written = sorted((work / "models").iterdir())
    assert [p.name for p in written] == sorted(
        p.name for p in (site / "apf_mj" / "_data" / "models").iterdir()
    )
    for p in written:  # the shipped models are what the robot descriptions give
        assert p.read_text() == (site / "apf_mj" / "_data" / "models" / p.name).read_text()
    assert "wrote models/ur5.xml" in r.stdout
    r = run("-m", "apf_mj.cli", "model", "--robot", "ur3", "--dir", "mine")
    assert r.returncode == 0 and (work / "mine" / "ur3.xml").is_file()
    r = run("-m", "apf_mj.cli", "model", "--out", "one.xml")
    assert r.returncode == 0 and (work / "one.xml").is_file()


def test_the_package_list_is_complete():
    """pyproject.toml lists the packages (package-dir maps the data ones): every subpackage of
    apf_mj must be in it, or an installed apf-mj misses it."""
    from setuptools import find_packages

    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    found = set(find_packages(str(ROOT), include=["apf_mj", "apf_mj.*"]))
    assert set(conf["packages"]) == found | set(DATA_PACKAGES)
    assert conf["package-dir"] == DATA_PACKAGES
