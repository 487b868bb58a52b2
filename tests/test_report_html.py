"""The report to look at: ``report.md`` with its figures and failure videos linked,
``report.html`` with them shown and playing, loaded in a real headless browser (Chromium through
Playwright), the figures' palette and ticks, and the swept parameters the figures plot.

The browser tests need ``/usr/bin/chromium`` (or ``chromium`` on PATH; Debian's package plays
H.264) and the ``playwright`` Python package (``pip install 'apf-mj[dev]'``), which drives that
Chromium: nothing is downloaded. Without them the tests skip, unless
``APF_MJ_REQUIRE_BROWSER=1`` (CI), where they fail. ``APF_MJ_SCREENSHOT_DIR=DIR`` keeps the
page's full screenshot there (to look at).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

from apf_mj.report import write_report
from apf_mj.report.html import markdown_html
from apf_mj.report.parameters import SweptValues, euler_zyx_of_quats, swept_parameters
from apf_mj.report.plots import (
    FIGURES,
    OUTCOME_COLORS,
    SERIES_COLORS,
    short_label,
)
from apf_mj.rotations import matrix_to_euler_zyx, quat_to_matrix
from apf_mj.sweep.results import ALL_OUTCOMES

from ._folders import sphere_sweep_head, write_folder
from ._gl import gl_or_skip

REQUIRE = os.environ.get("APF_MJ_REQUIRE_BROWSER") == "1"

# A small real sweep: six problems around the Table 2 sphere, kinematic, two variants; the
# step budget makes some failures (one is rendered as a failure video).
SWEEP = (
    sphere_sweep_head("browser", 6, "oracle = false\n")
    + """
[planner]
max_steps = 700

[[variant]]
algorithm = "apf"

[[variant]]
algorithm = "apf"
escape = false
"""
)

# The failure video, rendered in a subprocess (a GL context in the test process would not
# survive the fork of tests/test_fuzz.py's cases; tests/_gl.py) by the project's writer.
RENDER = """
import sys
from apf_mj.render import VideoSettings
from apf_mj.runs import sweep_failure_videos
settings = VideoSettings(width=160, height=120, fps=10, speed=4.0)
runs = sweep_failure_videos(sys.argv[1], sys.argv[2], 1, video_settings=settings)
print(len(runs))
"""


def _chromium() -> str:
    """The Chromium to drive, or skip (fail with APF_MJ_REQUIRE_BROWSER=1)."""
    found = "/usr/bin/chromium" if os.path.isfile("/usr/bin/chromium") else None
    found = found or shutil.which("chromium")
    if found is None:
        _missing("no chromium here (apt-get install chromium)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        _missing("no playwright Python package (pip install playwright)")
    assert found is not None
    return found


def _missing(why: str) -> None:
    if REQUIRE:
        pytest.fail(f"APF_MJ_REQUIRE_BROWSER=1 but {why}")
    pytest.skip(f"{why}; set APF_MJ_REQUIRE_BROWSER=1 to fail instead")


@pytest.fixture(scope="module")
def real_folder(tmp_path_factory) -> Path:
    """A real sweep's results folder with one failure video and its report."""
    from apf_mj.sweep import run_sweep

    gl_or_skip()
    d = tmp_path_factory.mktemp("browser")
    (d / "t.toml").write_text(SWEEP)
    out = d / "out"
    run_sweep(d / "t.toml", out, workers=1, progress=False)
    done = subprocess.run(
        [sys.executable, "-c", RENDER, str(out), str(d / "t.toml")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "1", "the sweep should have a failure to render"
    write_report(out)
    return out


# --------------------------------------------------------------------------------------------
# Links, without a browser
class _Links(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[tuple[str, str, str]] = []  # (tag, attribute, value)
        self.ids: set[str] = set()

    def handle_starttag(self, tag, attrs):
        for k, v in attrs:
            if k in ("src", "href") and v is not None:
                self.links.append((tag, k, v))
            if k == "id" and v:
                self.ids.add(v)


def _check_links(folder: Path, html: str) -> list[tuple[str, str, str]]:
    """Every link of the page resolves: a relative one to a file in the folder, a fragment to
    an id of the page; none leaves the folder or the machine (the icon is an empty data: URL).
    Returns the links."""
    p = _Links()
    p.feed(html)
    for tag, attr, url in p.links:
        parts = urlsplit(url)
        if url == "data:," and tag == "link":
            continue
        assert not parts.scheme and not parts.netloc, f"external resource {tag} {attr}={url}"
        if not parts.path:
            assert parts.fragment in p.ids, f"no #{parts.fragment} in the page"
            continue
        target = (folder / unquote(parts.path)).resolve()
        assert target.is_file(), f"{tag} {attr}={url}: no file {target}"
        assert folder.resolve() in target.parents, f"{url} leaves the folder"
    return p.links


def _rows(n: int = 40) -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for e in range(n):
        radius = rng.uniform(0.1, 0.3)
        for v, label in enumerate(("algorithm=apf", "algorithm=apf,escape=false")):
            outcome = ALL_OUTCOMES[(e + v) % 5] if e % 3 else "reached"
            rows.append(
                {
                    "episode": e,
                    "variant": v,
                    "variant_label": label,
                    "start_index": 0,
                    "obstacle0_radius": radius,
                    "outcome": outcome,
                    "min_clearance": rng.normal(0.03, 0.02),
                    "contacts": int(outcome == "collision"),
                }
            )
    return rows


_DEFINITION = {"sweep": {"obstacles": [{"index": 0, "radius_low": 0.1, "radius_high": 0.3}]}}


def test_report_md_and_html_link_every_figure_and_video(tmp_path):
    pytest.importorskip("matplotlib")
    out = write_folder(tmp_path / "r", _rows(), definition=_DEFINITION)
    (out / "videos").mkdir()
    name = "episode1_variant0_algorithm-apf_start0.mp4"
    (out / "videos" / name).write_bytes(b"not really a video")  # listed: a non-empty file
    (out / "videos" / "notes.txt").write_text("not a failure video")  # not listed
    write_report(out)
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for figure in FIGURES:
        assert f"]({figure})" in md and f'<img src="{figure}"' in html
        assert (out / figure).stat().st_size > 10_000
    assert (
        f"(videos/{name})" in md
        and f'<video controls preload="metadata" src="videos/{name}"' in html
    )
    assert "episode 1, apf, start 0: local minimum" in md  # the row's outcome, a short label
    assert "notes.txt" not in html
    # the same tables in both
    assert "| success rate [95 % CI] |" in md and "<td>success rate [95 % CI]</td>" in html
    links = _check_links(out, html)
    assert {u for t, _, u in links if t == "img"} == set(FIGURES)


def test_a_report_without_matplotlib_says_so(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib: ImportError
    out = write_folder(tmp_path / "r", _rows(6), definition=_DEFINITION)
    write_report(out)
    md, html = (out / "report.md").read_text(), (out / "report.html").read_text()
    assert "No figures: matplotlib is not installed" in md
    assert "No figures: matplotlib is not installed" in html and "<img" not in html
    assert not list(out.glob("*.png"))
    write_report(out, plots=False)
    assert "No figures: the report was written without plots" in (out / "report.md").read_text()


def test_the_page_escapes_text_and_keeps_links_relative():
    page = markdown_html(
        "# T <b>\n\n- <script>alert(1)</script>\n- [a](javascript:alert(1)) [b](https://x.org) "
        "[c](//x.org/c) [d](/etc/passwd) [ok](sub/f%20g.png)\n\n![x](http://x.org/x.png)\n"
    )
    assert "<script>" not in page and "&lt;script&gt;" in page
    assert "<title>T &lt;b&gt;</title>" in page
    assert 'href="javascript' not in page and 'href="https' not in page
    assert 'href="//' not in page and 'href="/etc' not in page and "<img" not in page
    assert '<a href="sub/f%20g.png">ok</a>' in page
    assert "http" not in page[: page.index("<body>")]  # the head: no remote stylesheet or font


def test_a_sweep_sets_page_links_its_parts_reports(tmp_path):
    out = tmp_path / "set"
    for part in ("a", "b"):
        write_folder(out / part, _rows(4))
    (out / "sweep_set.json").write_text(
        json.dumps({"name": "s", "parts": [{"name": "a", "path": "x"}, {"name": "b", "path": "y"}]})
    )
    write_report(out, plots=False)
    html = (out / "report.html").read_text()
    for part in ("a", "b"):
        assert f'<li>{part}: <a href="{part}/report.md">report.md</a>, ' in html
        assert f'<a href="{part}/report.html">report.html</a></li>' in html
    _check_links(out, html)


# --------------------------------------------------------------------------------------------
# The swept parameters
def _header_and_doc(name: str) -> tuple[list[str], dict]:
    from apf_mj.sweep import columns, load_sweep

    sweep = load_sweep(name)
    return columns(sweep), sweep.document


def test_the_gantry_sweeps_ranges_are_its_start_joints_and_goal_pose():
    header, doc = _header_and_doc("sweep_gantry")
    labels = [s.label for s in swept_parameters(doc, header)]
    assert labels[:6] == [f"start_q{j} [rad]" for j in range(1, 7)]
    assert labels[6:9] == ["goal_x [m]", "goal_y [m]", "goal_z [m]"]
    assert [x.split(" (")[0] for x in labels[9:]] == ["goal yaw", "goal pitch", "goal roll"]


def test_obstacle_ranges_become_the_obstacles_columns():
    header, doc = _header_and_doc("sweep_sphere")  # between + offset: the centre; the radius
    cols = [s.columns[0] for s in swept_parameters(doc, header)]
    assert cols == [f"obstacle0_center_{k}" for k in "xyz"] + ["obstacle0_radius"]
    header, doc = _header_and_doc("sweep_moving_track")  # a moving obstacle's path ranges
    cols = [s.columns[0] for s in swept_parameters(doc, header)]
    assert cols[:3] == [f"obstacle0_path_start_{k}" for k in "xyz"]
    assert {"obstacle0_speed", "obstacle0_delay", "obstacle0_radius"} <= set(cols)


def test_euler_angles_of_quaternions_match_the_rotations_module():
    rng = np.random.default_rng(4)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    want = np.array([matrix_to_euler_zyx(quat_to_matrix(x)) for x in q])
    np.testing.assert_allclose(euler_zyx_of_quats(q), want, atol=1e-9)
    np.testing.assert_allclose(euler_zyx_of_quats(-q), want, atol=1e-9)  # the same rotation


def test_a_fixed_range_is_no_panel():
    """A range whose low equals its high (sweep_box's centre height) fixes the value: no
    panel for it."""
    rows = _rows(12)
    for r in rows:
        r["obstacle0_center_z"] = 0.15
    doc = {"obstacles": [{"index": 0, "center_low": [0, 0, 0.15], "radius_low": 0.1}]}
    v = SweptValues({"definition": {"sweep": doc}})
    collect = v.collector(list(rows[0]))
    for r in rows:
        collect([str(x) for x in r.values()])
    assert [s.columns[0] for s in v.parameters] == ["obstacle0_center_z", "obstacle0_radius"]
    assert [label for label, _ in v.values()] == ["obstacle0_radius [m]"]


def test_a_large_folder_keeps_every_stride_th_row(monkeypatch):
    """Beyond ROW_LIMIT rows the values keep every stride-th row (memory stays bounded), and
    ``take`` picks those rows among the kept ones, so the figure pairs each value with its
    row's variant and outcome."""
    from apf_mj.report import parameters

    monkeypatch.setattr(parameters, "ROW_LIMIT", 8)
    doc = {"obstacles": [{"index": 0, "radius_low": 0.1, "radius_high": 0.3}]}
    header = ["episode", "obstacle0_radius"]
    v = SweptValues({"definition": {"sweep": doc}})
    collect = v.collector(header)
    n = 100
    for i in range(n):
        collect([str(i), str(i)])  # the value is the row's number
    assert v.stride == 16  # 100 rows -> 7 kept at stride 16 (<= 8)
    kept = np.ones(n, dtype=bool)
    kept[::3] = False  # the index drops some rows (a resumed folder's duplicates)
    v.keep(kept)
    [(_, values)] = v.values()
    rows = np.flatnonzero(kept)  # the table's rows: the kept ones, in order
    assert v.take is not None and len(v.take) == len(rows)
    assert np.array_equal(values, rows[v.take].astype(np.float32))
    assert np.all(rows[v.take] % 16 == 0)


# --------------------------------------------------------------------------------------------
# Legibility: one palette, integer counts, short labels, the legend beside the curves
def test_one_colour_per_outcome_reached_green_collision_red():
    assert set(OUTCOME_COLORS) == set(ALL_OUTCOMES)
    assert len(set(OUTCOME_COLORS.values())) == len(OUTCOME_COLORS)
    assert OUTCOME_COLORS["reached"] == "#2ca02c" and OUTCOME_COLORS["collision"] == "#d62728"
    assert not {OUTCOME_COLORS[k] for k in ("reached", "collision")} & set(SERIES_COLORS)


def test_short_labels_drop_the_algorithm_key():
    assert short_label("algorithm=apf") == "apf"
    assert short_label("algorithm=apf,escape=false") == "apf, escape=false"
    assert short_label("max_steps=300,algorithm=mink") == "max_steps=300, mink"
    assert short_label("default") == "default"


@pytest.fixture
def figures(monkeypatch):
    """The figures the plots save, by file name, kept open (and closed after the test)."""
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt

    import apf_mj.report.plots as plots

    kept: dict = {}

    def keep(fig, path):
        fig.canvas.draw()
        kept[Path(path).name] = fig
        Path(path).write_bytes(b"")
        return Path(path)

    monkeypatch.setattr(plots, "save_figure", keep)
    monkeypatch.setattr(plt, "close", lambda fig: None)
    yield kept
    monkeypatch.undo()
    plt.close("all")


def test_sweep_figures_use_the_palette_and_integer_counts(tmp_path, figures):
    from matplotlib.colors import to_hex

    out = write_folder(tmp_path / "r", _rows(), definition=_DEFINITION)
    write_report(out)
    (ax,) = figures["outcomes.png"].axes
    for bars in ax.containers:
        outcome = bars.get_label()
        assert {to_hex(b.get_facecolor()) for b in bars} == {OUTCOME_COLORS[outcome]}
    assert all(float(t).is_integer() for t in ax.get_yticks())
    assert [t.get_text() for t in ax.get_xticklabels()] == ["apf", "apf, escape=false"]
    (ax,) = figures["success_by_variant.png"].axes
    assert {to_hex(b.get_facecolor()) for b in ax.patches} == {OUTCOME_COLORS["reached"]}
    for ax in figures["clearance_histogram.png"].axes:  # 40 rows a variant: histograms
        assert all(float(t).is_integer() for t in ax.get_yticks())
    assert figures["success_by_parameter.png"].axes[0].get_xlabel() == "obstacle0_radius [m]"


def test_the_joints_legend_is_beside_the_curves(tmp_path, figures):
    import apf_mj.report.plots as plots
    from apf_mj.episode import run_episode
    from apf_mj.scenario import load_scenario

    sc = load_scenario("paper_sphere", {"planner.max_steps": 30})
    result, traj = run_episode(sc, mode="kinematic", record=True)
    plots.plot_episode(traj, result, sc, tmp_path, "x")
    for name in ("x_joints.png", "x_distances.png"):
        (ax,) = figures[name].axes
        legend = ax.get_legend().get_window_extent()
        assert legend.x0 >= ax.get_window_extent().x1, name  # right of the axes
        assert legend.x1 <= figures[name].bbox.x1 + 1, name  # inside the figure


# --------------------------------------------------------------------------------------------
# The page in a real browser
_PROBE = """() => ({
  images: [...document.images].map(i => ({src: i.getAttribute('src'), w: i.naturalWidth,
    h: i.naturalHeight, shown: i.getBoundingClientRect().width})),
  videos: [...document.querySelectorAll('video')].map(v => ({src: v.getAttribute('src'),
    w: v.videoWidth, h: v.videoHeight, error: v.error && v.error.code,
    shown: v.getBoundingClientRect().width})),
})"""
_PLAY = """async () => { for (const v of document.querySelectorAll('video')) {
  v.muted = true; await v.play(); } }"""
_PLAYED = "[...document.querySelectorAll('video')].every(v => v.currentTime > 0)"
_VIDEOS_READY = "[...document.querySelectorAll('video')].every(v => v.readyState >= 2 || v.error)"


def _load(page_path: Path, screenshot: Path) -> tuple[dict, list[str], str]:
    """Load the page in headless Chromium: (the probe's result, the console errors, the DOM),
    a full screenshot at ``screenshot``, then play every video."""
    from playwright.sync_api import sync_playwright

    errors: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=_chromium())
        try:
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.on("console", lambda m: errors.append(m.text) if m.type in ("error",) else None)
            page.on("pageerror", lambda e: errors.append(f"page error: {e}"))
            page.on("requestfailed", lambda r: errors.append(f"request failed: {r.url}"))
            page.goto(page_path.resolve().as_uri(), wait_until="load")
            page.wait_for_function(_VIDEOS_READY, timeout=30_000)
            probe = page.evaluate(_PROBE)
            for video in page.query_selector_all("video"):  # its first frame painted
                video.scroll_into_view_if_needed()
            page.wait_for_timeout(300)
            page.screenshot(path=str(screenshot), full_page=True)
            dom = page.content()
            page.evaluate(_PLAY)  # and they play, inline
            page.wait_for_function(_PLAYED, timeout=30_000)
        finally:
            browser.close()
    return probe, errors, dom


def test_the_report_page_in_a_headless_browser(real_folder, tmp_path):
    _chromium()
    shot = tmp_path / "report.png"
    probe, errors, dom = _load(real_folder / "report.html", shot)
    keep = os.environ.get("APF_MJ_SCREENSHOT_DIR")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, Path(keep) / "report_html.png")
    assert errors == []
    assert sorted(i["src"] for i in probe["images"]) == sorted(FIGURES)
    for img in probe["images"]:
        assert img["w"] > 0 and img["h"] > 0 and img["shown"] > 0, img
    assert len(probe["videos"]) == 1
    for video in probe["videos"]:
        assert video["error"] is None and video["w"] == 160 and video["h"] == 120, video
        assert video["shown"] > 0
    _check_links(real_folder, dom)
    from PIL import Image

    assert Image.open(shot).size[0] == 1280
    md = (real_folder / "report.md").read_text()
    assert "## Failure videos" in md and "(videos/episode" in md


def test_the_real_page_has_no_script_or_remote_resource(real_folder):
    html = (real_folder / "report.html").read_text()
    assert "<script" not in html and "@import" not in html and "url(" not in html
    _check_links(real_folder, html)
    md = (real_folder / "report.md").read_text()
    for figure in FIGURES:  # success against start_q1..6 and the sphere's centre and radius
        assert f"]({figure})" in md
