"""No command writes outside the folders it was given (a property test).

Every case runs an ``apf-mj`` command in a sandbox (its own working directory and HOME) after
planting something hostile where the command reads or writes: a symbolic link to a victim file
or folder at a name the command writes, a part name that climbs out of ``--out``, a special
file as the output. The whole sandbox (less ``HOME/.cache`` and ``HOME/.config``, where matplotlib
keeps its font cache) is snapshotted (every path's type, size, mode, content
digest and link target) before and after; outside the paths the command was allowed to write
(the folder or file it was named), nothing may change, and the victims never do.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import stat
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apf_mj.cli import main
from apf_mj.sweep import run_sweep

from .test_sweep import SWEEP

SMALL = SWEEP.replace("episodes = 6", "episodes = 2")


def _snapshot(root: Path, skip: tuple[Path, ...] = ()) -> dict[str, tuple]:
    """{relative path: (kind, size, mode, digest or link target)} of everything under root."""
    out: dict[str, tuple] = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            if any(p == s or s in p.parents for s in skip):
                continue
            st_ = os.lstat(p)
            rel = str(p.relative_to(root))
            if stat.S_ISLNK(st_.st_mode):
                out[rel] = ("link", os.readlink(p))
            elif stat.S_ISREG(st_.st_mode):
                out[rel] = ("file", st_.st_size, hashlib.sha256(p.read_bytes()).hexdigest())
            else:
                out[rel] = (stat.S_IFMT(st_.st_mode), st_.st_mode & 0o777)
    return out


@pytest.fixture(scope="module")
def template(tmp_path_factory):
    """A sweep file and its finished results folder, copied into each case's sandbox."""
    d = tmp_path_factory.mktemp("template")
    (d / "t.toml").write_text(SMALL)
    run_sweep(d / "t.toml", d / "res", workers=1, progress=False)
    return d


#: Names a command writes in a results folder, and the victims a planted link points to.
FOLDER_NAMES = (
    ".lock",
    "episodes.csv",
    "sweep.json",
    "rejected.txt",
    "report.md",
    "report.html",
    "summary.json",
    "episodes_sorted.csv",
    "outcomes.png",
    "success_by_variant.png",
    "clearance_histogram.png",
    "success_by_parameter.png",
)


def _case_argv(kind: str, box: Path) -> tuple[list[str], list[Path]]:
    """(argv, the paths the command may write) of a case kind."""
    res = box / "res"
    if kind == "report":
        return ["report", str(res)], [res]
    if kind == "export":
        return ["export", str(res)], [res]
    if kind == "resume":
        argv = ["sweep", str(box / "t.toml"), "--out", str(res), "--workers", "1", "--quiet"]
        return argv, [res]
    if kind == "export_out":
        return ["export", str(res), "--out", str(box / "named.csv")], [box / "named.csv"]
    if kind == "scene_xml":
        return ["scene", "paper_sphere", "--xml", str(box / "named.csv")], [box / "named.csv"]
    if kind == "model_out":
        return ["model", "--out", str(box / "named.csv")], [box / "named.csv"]
    if kind == "trajectory":
        argv = ["run", "paper_sphere", "--kinematic", "--set", "planner.max_steps=3"]
        return argv + ["--trajectory", str(box / "named.csv")], [box / "named.csv"]
    raise AssertionError(kind)


KINDS = ("report", "export", "resume", "export_out", "scene_xml", "model_out", "trajectory")


def _plant(box: Path, kind: str, plant: str, name: str) -> None:
    """Plant the hostile thing of the case."""
    victim_file, victim_dir = box / "victim" / "file.txt", box / "victim" / "dir"
    if kind in ("report", "export", "resume"):
        target = box / "res" / name
    else:
        target = box / "named.csv"
    if plant == "none":
        return
    if target.exists() or target.is_symlink():
        target.unlink()
    if plant == "link_file":
        target.symlink_to(victim_file)
    elif plant == "link_dir":
        target.symlink_to(victim_dir)
    elif plant == "link_missing":
        target.symlink_to(box / "victim" / "absent.txt")
    elif plant == "fifo":
        os.mkfifo(target)
    if kind == "resume":  # a garbage line, so that the resume repairs (rewrites) the file
        csv_path = box / "res" / "episodes.csv"
        if csv_path.is_file() and not csv_path.is_symlink():
            with open(csv_path, "ab") as fh:
                fh.write(b"garbage\n")


@settings(
    max_examples=int(os.environ.get("APF_MJ_ESCAPE_EXAMPLES", "40")),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(
    kind=st.sampled_from(KINDS),
    plant=st.sampled_from(("link_file", "link_dir", "link_missing", "fifo", "none")),
    name=st.sampled_from(FOLDER_NAMES),
)
def test_no_command_writes_outside_its_named_paths(
    template, tmp_path_factory, monkeypatch, capsys, kind, plant, name
):
    box = tmp_path_factory.mktemp("box")
    shutil.copy(template / "t.toml", box / "t.toml")
    shutil.copytree(template / "res", box / "res")
    (box / "victim" / "dir").mkdir(parents=True)
    (box / "victim" / "file.txt").write_text("precious\n")
    (box / "victim" / "dir" / "keep.txt").write_text("precious too\n")
    (box / "cwd").mkdir()
    (box / "home").mkdir()
    monkeypatch.chdir(box / "cwd")
    monkeypatch.setenv("HOME", str(box / "home"))
    _plant(box, kind, plant, name)
    argv, allowed = _case_argv(kind, box)
    # the libraries' own per-user folders (matplotlib's font cache and config folder)
    allowed += [box / "home" / ".cache", box / "home" / ".config"]
    before = _snapshot(box, skip=tuple(allowed))
    victims = _snapshot(box / "victim")
    code = main(argv)
    err = capsys.readouterr().err
    assert code in (0, 1, 2), (argv, code, err)
    assert _snapshot(box, skip=tuple(allowed)) == before, (argv, plant, name, err)
    assert _snapshot(box / "victim") == victims
    if plant.startswith("link") and (
        kind not in ("report", "export", "resume") or name in (FOLDER_NAMES[:6])
    ):
        # a link at a name the command writes: refused with one line, the link left as it was
        if kind in ("report", "export") and name in (".lock", "rejected.txt"):
            return  # names these commands do not write
        if kind == "report" and name == "episodes_sorted.csv":
            return
        assert code == 2, (argv, plant, name, err)


SET = {"name": "s", "parts": [{"name": "NAME", "path": "x"}]}


@pytest.mark.parametrize(
    "name", ["../escaped", "../../escaped", "/tmp/apf_mj_escape_test", ".", "..", "", "a/../.."]
)
@pytest.mark.parametrize("command", ["report", "export"])
def test_a_set_record_cannot_send_a_command_outside(template, tmp_path, name, command, capsys):
    box = tmp_path
    out = box / "sets" / "out"
    out.mkdir(parents=True)
    shutil.copytree(template / "res", box / "sets" / "escaped")
    shutil.copytree(template / "res", box / "escaped")
    record = json.loads(json.dumps(SET).replace("NAME", name))
    (out / "sweep_set.json").write_text(json.dumps(record))
    before = _snapshot(box)
    assert main([command, str(out)]) == 2
    assert "sweep_set.json" in capsys.readouterr().err
    assert _snapshot(box) == before
    assert not Path("/tmp/apf_mj_escape_test").exists()
