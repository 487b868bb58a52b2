"""Sweeps on a multi-node Ray cluster (``ray.cluster_utils.Cluster``: a head and a worker node,
one CPU each), driven from another folder than the sweep's.

The tasks are self-contained: the sweep file and its (edited) base scenario are gone after
loading, yet the rows equal a local run's; a driver killed mid-sweep resumes into the same rows;
a worker that runs other code than the driver, or none, stops the sweep with a message naming
it; ``--ray-ship-package`` sends the driver's package. About 60 s; deselect with
``-k "not ray_cluster"``. One pytest-xdist group ("ray", with tests/test_sweep.py's local Ray):
one cluster for the module, and never two Ray instances at once.
"""

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import apf_mj
from apf_mj.errors import ApfMjError
from apf_mj.scenario import SCENARIO_DIR
from apf_mj.sweep import TIMING_COLUMNS, backends, read_rows, run_sweep
from apf_mj.sweep import run as sweep_run
from apf_mj.sweep.results import CSV_NAME, scan
from apf_mj.sweep.rows import FEASIBILITY_COLUMNS

# system tests: a local Ray cluster, in one pytest-xdist group (the slow tier runs on workers)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

ray = pytest.importorskip("ray")

#: The folder that holds this apf_mj: the nodes and the drivers import it from there.
ROOT = Path(apf_mj.__file__).resolve().parent.parent
EPISODES = 8  # x 6 variants: 48 tasks of one row each
ROW = ("episode", "variant", "start_index")


def _stable(rows):
    return {
        tuple(int(r[k]) for k in ROW): {k: v for k, v in r.items() if k not in TIMING_COLUMNS}
        for r in rows
    }


def _env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


@pytest.fixture(scope="module")
def cluster():
    """A head and one worker node, one CPU each; their workers import this apf_mj."""
    from ray.cluster_utils import Cluster

    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PYTHONPATH", _env()["PYTHONPATH"])  # the nodes' processes inherit it
        c = Cluster(
            initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False}
        )
        try:
            c.add_node(num_cpus=1)
            c.wait_for_nodes()
        except BaseException:
            c.shutdown()
            raise
    yield c
    if ray.is_initialized():
        ray.shutdown()
    c.shutdown()


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    """The shipped sweep_sphere in kinematic mode beside an edited copy of its base scenario
    (another start), so rows drawn from the shipped base would differ."""
    d = tmp_path_factory.mktemp("sweep")
    text = (SCENARIO_DIR / "sweep_sphere.toml").read_text()
    assert 'mode = "physics"' in text
    (d / "sweep_sphere.toml").write_text(text.replace('mode = "physics"', 'mode = "kinematic"'))
    base = (SCENARIO_DIR / "paper_sphere.toml").read_text()
    start = 'q = ["-pi/1.7", "-pi/3", "pi/4", "pi/6", "pi/4", "pi/20"]'
    assert start in base
    (d / "paper_sphere.toml").write_text(base.replace(start, start.replace("pi/20", "pi/18")))
    return d


#: The sweep's last four variants: two plan with OMPL, two compile other kernels than apf's.
OTHER_VARIANTS = (
    '[[variant]]\nalgorithm = "apf-khatib"\n\n[[variant]]\nalgorithm = "mink"\n\n'
    '[[variant]]\nalgorithm = "apf-guided"\n\n[[variant]]\nalgorithm = "ompl"\n'
)


@pytest.fixture(scope="module")
def ship_sweep(sweep_dir):
    """The same sweep with its two apf variants only (escape on and off) and ``oracle = false``
    beside it, for --ray-ship-package. A node that imports a fresh copy of the package compiles
    its kernels during its first tasks: an OMPL query's wall-clock budget (a label's rungs, an
    ompl or apf-guided episode) that runs out meanwhile would change the row (see
    apf_mj/global_planning/oracle.py), and every other planner's kernels would add their
    compile time (about 20 s a planner and node); apf's rows do not depend on time."""
    text = (sweep_dir / "sweep_sphere.toml").read_text()
    assert text.endswith(OTHER_VARIANTS) and 'mode = "kinematic"\n' in text
    text = text[: -len(OTHER_VARIANTS)].rstrip() + "\n"
    path = sweep_dir / "sweep_sphere_apf.toml"
    path.write_text(text.replace('mode = "kinematic"\n', 'mode = "kinematic"\noracle = false\n'))
    return path


@pytest.fixture(scope="module")
def reference(sweep_dir, tmp_path_factory):
    """An uninterrupted local run (process pool) of the same sweep."""
    out = tmp_path_factory.mktemp("local") / "out"
    run_sweep(sweep_dir / "sweep_sphere.toml", out, workers=2, episodes=EPISODES, progress=False)
    rows = _stable(read_rows(out / CSV_NAME))
    assert len(rows) == 6 * EPISODES
    assert {r["start_q6"] for r in rows.values()} == {repr(3.141592653589793 / 18)}
    return rows


def _vanishing_copy(
    sweep_dir: Path, tmp_path: Path, monkeypatch, name: str = "sweep_sphere.toml"
) -> Path:
    """A copy of the sweep folder that is renamed as soon as the driver has loaded the sweep, and
    a driver in another folder: a worker that read a path of the driver's would fail."""
    moving = tmp_path / "moving"
    shutil.copytree(sweep_dir, moving)
    loaded = sweep_run.load_sweep

    def load_then_move(path):
        sweep = loaded(path)
        if moving.exists():
            moving.rename(tmp_path / "gone")
        return sweep

    monkeypatch.setattr(sweep_run, "load_sweep", load_then_move)
    (tmp_path / "elsewhere").mkdir()
    monkeypatch.chdir(tmp_path / "elsewhere")
    return moving / name


def test_rows_on_the_cluster_equal_a_local_run(
    cluster, sweep_dir, reference, tmp_path, monkeypatch
):
    path = _vanishing_copy(sweep_dir, tmp_path, monkeypatch)
    info = run_sweep(
        path, tmp_path / "out", episodes=4, backend="ray", address=cluster.address, progress=False
    )
    assert not path.exists()  # gone before the first task ran
    rows = _stable(read_rows(tmp_path / "out" / CSV_NAME))
    assert rows == {k: v for k, v in reference.items() if k[0] < 4}
    ray_info = info["ray"]
    assert ray_info["nodes"] == 2 and ray_info["cpus"] == 2 and info["workers"] == 2
    assert len(ray_info["imports"]) == 2  # both nodes ran tasks, on this apf_mj
    assert set(ray_info["imports"].values()) == {str(ROOT / "apf_mj")}


def test_a_driver_killed_on_the_cluster_resumes(cluster, sweep_dir, reference, tmp_path):
    """A SIGKILL to the driver (``python -m apf_mj.cli sweep ... --backend ray --address``, run
    from another folder with a relative sweep path) mid-sweep, then the same command again."""
    cwd = tmp_path / "driver"
    cwd.mkdir()
    sweep = os.path.relpath(sweep_dir / "sweep_sphere.toml", cwd)
    cmd = [sys.executable, "-m", "apf_mj.cli", "sweep", sweep, "--out", "out"]
    cmd += ["--episodes", str(EPISODES), "--backend", "ray", "--address", cluster.address]
    cmd += ["--quiet"]
    csv_path = cwd / "out" / CSV_NAME
    log = open(tmp_path / "killed.log", "w")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(cmd, cwd=cwd, env=_env(), stdout=log, stderr=log)
    deadline = time.time() + 60
    while time.time() < deadline and proc.poll() is None and len(scan(csv_path).rows) < 4:
        time.sleep(0.01)
    assert proc.poll() is None, (tmp_path / "killed.log").read_text()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    log.close()
    kept = len(read_rows(csv_path))
    assert 4 <= kept < 6 * EPISODES  # killed mid-sweep
    done = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    s = scan(csv_path)
    assert s.bad == [] and s.torn == b""
    assert _stable(s.rows) == reference  # complete, no duplicate, the uninterrupted run's rows
    assert len(s.rows) == 6 * EPISODES
    assert f"{6 * EPISODES - kept} tasks" in done.stdout and f"{kept} already done" in done.stdout
    assert "Ray (" in done.stderr and "2 node(s)" in done.stderr


def test_a_worker_with_other_code_stops_the_sweep(cluster, sweep_dir, tmp_path, monkeypatch):
    """The driver's identity differs from the workers' (as a node with another apf-mj would):
    the sweep stops naming what differs, and no row of such a worker is written."""
    mine = backends.code_identity()
    monkeypatch.setattr(backends, "code_identity", lambda: {**mine, "digest": "0" * 16})
    with pytest.raises(ApfMjError, match="runs other code than this driver: digest") as exc:
        run_sweep(
            sweep_dir / "sweep_sphere.toml",
            tmp_path / "out",
            episodes=2,
            backend="ray",
            address=cluster.address,
            progress=False,
        )
    assert str(ROOT / "apf_mj") in str(exc.value) and "--ray-ship-package" in str(exc.value)
    assert scan(tmp_path / "out" / CSV_NAME).rows == []  # nothing written


def test_a_worker_without_apf_mj_stops_the_sweep(cluster, sweep_dir, tmp_path, monkeypatch):
    """Workers whose ``apf_mj`` does not import (a package that raises, shipped as the job's
    runtime_env ahead of the real one): the task function still starts and says so. (The
    driver runs from another folder: Ray puts the driver's current folder first on the
    workers' sys.path, where a checkout's apf_mj would shadow any other.)"""
    monkeypatch.chdir(tmp_path)
    fake = tmp_path / "fake" / "apf_mj"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text('raise ImportError("no apf-mj on this node")\n')
    ray.init(address=cluster.address, runtime_env={"py_modules": [str(fake)]}, log_to_driver=False)
    try:
        with pytest.raises(
            ApfMjError, match=r"cannot import apf_mj and cannot run .* \(ImportError: no apf-mj"
        ):
            run_sweep(
                sweep_dir / "sweep_sphere.toml",
                tmp_path / "out",
                episodes=1,
                backend="ray",
                progress=False,
            )
    finally:
        ray.shutdown()
    assert scan(tmp_path / "out" / CSV_NAME).rows == []  # nothing written


def test_ray_ship_package(cluster, sweep_dir, ship_sweep, reference, tmp_path, monkeypatch):
    """--ray-ship-package: the workers import the driver's apf_mj from Ray's runtime resources
    (a fresh copy: its kernels compile once per node), not from their own path. The sweep's apf
    variants (``ship_sweep``), two problems: the rows equal a local run's, and the
    uninterrupted run's rows of the same tasks but for the feasibility labels and the sweep's
    fingerprint."""
    local = tmp_path / "local"
    run_sweep(ship_sweep, local, workers=1, episodes=2, progress=False)
    expected = _stable(read_rows(local / CSV_NAME))
    assert sorted(expected) == [(0, 0, 0), (0, 1, 0), (1, 0, 0), (1, 1, 0)]
    unlabelled = {c for c in FEASIBILITY_COLUMNS if c not in TIMING_COLUMNS}
    other = unlabelled | {"sweep_fingerprint"}  # (another sweep: its variants differ)
    for k, row in expected.items():
        assert all(row[c] == "" for c in unlabelled)
        assert {c: v for c, v in row.items() if c not in other} == {
            c: v for c, v in reference[k].items() if c not in other
        }
    path = _vanishing_copy(sweep_dir, tmp_path, monkeypatch, ship_sweep.name)
    info = run_sweep(
        path,
        tmp_path / "out",
        episodes=2,
        backend="ray",
        address=cluster.address,
        ray_ship_package=True,
        progress=False,
    )
    assert _stable(read_rows(tmp_path / "out" / CSV_NAME)) == expected
    paths = set(info["ray"]["imports"].values())
    assert paths and all("runtime_resources" in p and p.endswith("apf_mj") for p in paths)
    assert str(ROOT / "apf_mj") not in paths


def test_ray_ship_package_needs_the_ray_backend(tmp_path, sweep_dir):
    from apf_mj.cli import main

    with pytest.raises(ApfMjError, match="--ray-ship-package: only with --backend ray"):
        run_sweep(sweep_dir / "sweep_sphere.toml", tmp_path / "o", ray_ship_package=True)
    assert (
        main(
            [
                "sweep",
                str(sweep_dir / "sweep_sphere.toml"),
                "--out",
                str(tmp_path / "o"),
                "--ray-ship-package",
            ]
        )
        == 2
    )


def test_the_cluster_yaml_is_a_valid_ray_cluster_config():
    """cluster/ray-cluster.yaml as Ray's launcher reads it (defaults filled in, then checked
    against its schema), and its on-premise variant (the comment's provider)."""
    yaml = pytest.importorskip("yaml")
    from ray.autoscaler._private.util import prepare_config, validate_config

    cfg = yaml.safe_load((ROOT / "cluster" / "ray-cluster.yaml").read_text())
    validate_config(prepare_config(cfg))
    assert set(cfg["available_node_types"]) == {"ray.head.default", "ray.worker.default"}
    setup = "\n".join(cfg["setup_commands"])
    assert "apf_mj-*.whl" in setup and "ray[default]==" in setup
    local = {k: v for k, v in cfg.items() if k not in ("available_node_types", "head_node_type")}
    local["provider"] = {"type": "local", "head_ip": "10.0.0.1", "worker_ips": ["10.0.0.2"]}
    local["max_workers"] = 1
    validate_config(prepare_config(local))
