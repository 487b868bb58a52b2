"""examples/ runs: every script (in a subprocess, from a scratch folder) and the quickstart
notebook (nbclient, an ipykernel kernel); and mediapy's ffmpeg is set up by apf-mj itself."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ._gl import gl_or_skip

pytestmark = pytest.mark.slow  # system tests: the example scripts and the notebook

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SCRIPTS = sorted(EXAMPLES.glob("*.py"))


def test_there_is_a_script_per_task():
    assert {p.stem for p in SCRIPTS} >= {
        "run_scenario",
        "change_settings",
        "small_sweep",
        "render_video",
    }


@pytest.mark.parametrize("script", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_script_runs(script, tmp_path):
    if script.stem == "render_video":
        gl_or_skip()
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, str(script), "--out", str(out)]
        if "--out" in script.read_text()
        else [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.strip()
    if script.stem == "run_scenario":
        assert "outcome reached" in done.stdout and (out / "paper_gantry.csv").is_file()
    elif script.stem == "small_sweep":
        assert (out / "episodes.csv").is_file() and (out / "report.md").is_file()
        assert "success" in done.stdout
    elif script.stem == "render_video":
        assert (out / "paper_sphere_kinematic.mp4").stat().st_size > 0
    elif script.stem == "change_settings":
        assert "rejected:" in done.stdout and "mink" in done.stdout
    assert not (tmp_path / "out" / "examples").exists()  # --out was followed


def test_quickstart_notebook_runs(tmp_path):
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    pytest.importorskip("matplotlib")
    gl_or_skip()
    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")  # stored clean
    client = nbclient.NotebookClient(
        nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)  # the clearance plot
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("<video" in h for h in html)  # mediapy.show_video's inline video
    text = "".join(o.get("text", "") for o in outputs)
    assert "reached in" in text and "paper_gantry" in text


def _fresh_python(code: str) -> subprocess.CompletedProcess:
    """``code`` in a new interpreter whose PATH has no ffmpeg."""
    env = dict(os.environ, PATH=str(Path(sys.executable).parent))  # the venv's bin only
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )


def test_mediapy_finds_ffmpeg_when_render_is_imported_after_it():
    code = (
        "import shutil, numpy as np, mediapy\n"
        "assert shutil.which('ffmpeg') is None\n"
        "import imageio_ffmpeg, apf_mj.render\n"
        "assert mediapy._get_ffmpeg_path() == imageio_ffmpeg.get_ffmpeg_exe()\n"
        "data = mediapy.compress_video(np.zeros((4, 32, 32, 3), np.uint8), fps=5)\n"
        "print(len(data) > 0)\n"
    )
    done = _fresh_python(code)
    assert done.returncode == 0 and done.stdout.strip() == "True", done.stderr


def test_mediapy_finds_ffmpeg_after_render_frames():
    """Imported in the other order (mediapy after apf_mj.render), the first render_frames call
    sets it up."""
    code = (
        "import numpy as np, apf_mj\n"
        "from apf_mj.episode import Trajectory\n"
        "scene = apf_mj.build_scene(apf_mj.load_scenario('paper_sphere'))\n"
        "import mediapy\n"
        "assert list(apf_mj.render_frames(scene, Trajectory())) == []\n"
        "mediapy.compress_video(np.zeros((4, 32, 32, 3), np.uint8), fps=5)\n"
        "print('ok')\n"
    )
    done = _fresh_python(code)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr
