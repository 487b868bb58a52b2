"""Headless videos and plots: a clip renders, decodes, moves, shows the robot and marks contacts."""

import os
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from apf_mj.cli import main
from apf_mj.episode import run_episode
from apf_mj.render import (
    RenderError,
    VideoSettings,
    choose_corner,
    frame_ticks,
    overlay_box,
    overlay_layout,
    project_points,
    read_video,
    render_frames,
    write_video,
)
from apf_mj.scenario import load_scenario
from apf_mj.scene import build_scene

SMALL = VideoSettings(width=160, height=120, fps=10, speed=2.0)


def _gl_or_skip(scene):
    try:
        with mujoco.Renderer(scene.model, 32, 32):
            pass
    except Exception as exc:
        if os.environ.get("APF_MJ_REQUIRE_GL"):
            raise
        pytest.skip(f"no offscreen GL here ({exc}); set APF_MJ_REQUIRE_GL=1 to fail instead")


@pytest.fixture(scope="module")
def sphere_episode():
    sc = load_scenario("paper_sphere", {"planner.max_steps": 150})
    scene = build_scene(sc)
    _gl_or_skip(scene)
    result, traj = run_episode(sc, scene=scene, record=True)
    return scene, result, traj


def test_clip_renders_and_decodes(tmp_path, sphere_episode):
    scene, result, traj = sphere_episode
    path = tmp_path / "clip.mp4"
    stats = write_video(path, scene, traj, SMALL, result=result, progress=False)
    frames = read_video(path)
    expected = len(frame_ticks(traj.arrays()["time"], SMALL))
    assert stats.frames == expected == len(frames)
    assert frames.shape[1:] == (120, 160, 3)
    # Frames differ over time (the arm moves), and none is blank.
    assert np.abs(frames[0].astype(float) - frames[-1].astype(float)).mean() > 1.0
    assert all(f.std() > 10 for f in frames)


def test_robot_is_in_the_picture(sphere_episode):
    """Hiding the robot's visual geoms changes a visible part of the frame."""
    scene, _, traj = sphere_episode
    m = scene.model
    d = mujoco.MjData(m)
    d.qpos[:6] = traj.q[0]
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 120, 160) as r:
        opt = mujoco.MjvOption()
        r.update_scene(d, camera="three_quarter", scene_option=opt)
        with_robot = r.render().astype(float)
        opt.geomgroup[2] = 0
        r.update_scene(d, camera="three_quarter", scene_option=opt)
        without = r.render().astype(float)
    changed = (np.abs(with_robot - without).sum(axis=2) > 30).mean()
    assert changed > 0.01


def _red_pixels(frame):
    f = frame.astype(int)
    return int(((f[..., 0] > 200) & (f[..., 1] < 60) & (f[..., 2] < 60)).sum())


def test_contact_is_marked():
    """An arm driven into the sphere (k_rep = 0): the contact frame is full of red."""
    sc = load_scenario("paper_sphere", {"planner.k_rep": 0.0})
    scene = build_scene(sc)
    _gl_or_skip(scene)
    result, traj = run_episode(sc, scene=scene, record=True)
    assert result.outcome == "collision"
    frames = list(
        render_frames(scene, traj, VideoSettings(width=160, height=120, fps=30), result=result)
    )
    assert _red_pixels(frames[-1]) > 20 * max(1, _red_pixels(frames[0]))
    assert _red_pixels(frames[-1]) > 0.02 * 160 * 120


def test_frame_size_beyond_the_buffer_is_a_clear_error(sphere_episode):
    scene, _, traj = sphere_episode
    with pytest.raises(RenderError, match="smaller size"):
        next(render_frames(scene, traj, VideoSettings(width=4000, height=3000)))


def test_video_settings_are_validated():
    with pytest.raises(ValueError, match="camera"):
        VideoSettings(camera="nowhere")
    with pytest.raises(ValueError, match="speed"):
        VideoSettings(speed=0)


def test_cli_run_with_video_and_plots(tmp_path, capsys, sphere_episode):
    out = tmp_path / "v" / "s.mp4"
    code = main(
        [
            "run",
            "paper_sphere",
            "--kinematic",
            "--set",
            "planner.max_steps=40",
            "--video",
            str(out),
            "--width",
            "160",
            "--height",
            "120",
            "--fps",
            "10",
        ]
    )
    assert code == 1  # step budget, not reached
    text = capsys.readouterr().out
    assert "frames/s rendered" in text
    assert out.exists() and (tmp_path / "v" / "s_joints.png").exists()
    from PIL import Image

    img = Image.open(tmp_path / "v" / "s_distances.png")
    assert img.size[0] > 400


def test_plots_mark_local_minima(tmp_path):
    from apf_mj.report.plots import plot_episode

    sc = load_scenario(
        "paper_table4",
        {
            "planner.repulsion_profile": "paper",
            "planner.repulsion_fade_distance": 0.1,
            "planner.k_rep": 0.001,
            "planner.max_escapes": 1,
        },
    )
    result, traj = run_episode(sc, start_index=5, mode="kinematic", record=True)
    assert any(kind == "local_minimum" for _, kind in traj.events)
    paths = plot_episode(traj, result, sc, tmp_path, "t4")
    assert [p.name for p in paths] == ["t4_joints.png", "t4_distances.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_view_without_display_is_a_clear_message(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", "paper_sphere"]) == 2
    assert "needs a window: no display is set" in capsys.readouterr().err


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full (a full disk)")
def test_a_video_that_cannot_be_written_is_one_clear_error(tmp_path, sphere_episode):
    """ffmpeg failing (here: a full device) is RenderError 'cannot write PATH: REASON'."""
    scene, result, traj = sphere_episode
    with pytest.raises(RenderError, match=r"^cannot write /dev/full: "):
        write_video("/dev/full", scene, traj, SMALL, result=result, progress=False)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RenderError, match="is a file, not a folder"):
        write_video(blocker / "v.mp4", scene, traj, SMALL, progress=False)


# ---- what a frame shows: the sky, the overlay's place -------------------------------------------
def test_scene_has_a_sky(sphere_episode):
    """A skybox gradient (light blue overhead to white), not a black background."""
    m = sphere_episode[0].model
    sky = [i for i in range(m.ntex) if m.tex_type[i] == mujoco.mjtTexture.mjTEXTURE_SKYBOX]
    assert len(sky) == 1
    with mujoco.Renderer(m, 120, 160) as r:
        r.update_scene(mujoco.MjData(m), camera="gantry_axis")
        top = r.render()[:10].reshape(-1, 3).astype(float).mean(axis=0)
    assert top.min() > 120 and top[2] >= top[0]  # light and blue-ish, not black


@pytest.fixture(scope="module")
def gantry_episode():
    sc = load_scenario("paper_gantry")
    scene = build_scene(sc)
    _gl_or_skip(scene)
    result, traj = run_episode(sc, scene=scene, mode="kinematic", record=True)
    return scene, result, traj


def _markers_px(scene, traj, settings):
    d = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, d)
    pts = [traj.arrays()["tcp"][0], scene.scenario.goal.position]
    uv, front = project_points(
        scene.model, d, settings.camera, settings.width, settings.height, pts
    )
    assert front.all()
    return uv


@pytest.mark.parametrize("camera", ["gantry_axis", "three_quarter", "top"])
def test_overlay_hides_neither_start_nor_goal(gantry_episode, camera):
    """The overlay's box (its corner chosen per clip) keeps clear of the projected start and
    goal markers; in the gantry_axis view the top-left corner would hide the path's start."""
    scene, result, traj = gantry_episode
    s = VideoSettings(camera=camera)
    box = overlay_layout(scene, traj, s, result=result)
    x0, y0, x1, y1 = box.rect()
    assert x1 - x0 < 0.45 * s.width and y1 - y0 < 0.2 * s.height
    margin = 10
    for u, v in _markers_px(scene, traj, s):
        assert 0 <= u < s.width and 0 <= v < s.height  # in the picture
        assert not (x0 - margin <= u <= x1 + margin and y0 - margin <= v <= y1 + margin)
    # nor the start of the path (its first tenth)
    tcp = traj.arrays()["tcp"]
    d = mujoco.MjData(scene.model)
    mujoco.mj_forward(scene.model, d)
    uv, _ = project_points(scene.model, d, camera, s.width, s.height, tcp[: len(tcp) // 10])
    inside = (uv[:, 0] >= x0) & (uv[:, 0] <= x1) & (uv[:, 1] >= y0) & (uv[:, 1] <= y1)
    assert not inside.any()


def test_projection_finds_the_start_marker(gantry_episode):
    """project_points puts the start marker where the renderer draws it (within 3 px), and
    the blue marker is visible in the overlaid frame."""
    scene, result, traj = gantry_episode
    s = VideoSettings(camera="gantry_axis", fps=5)
    u, v = _markers_px(scene, traj, s)[0]
    for overlay in (False, True):
        frames = list(render_frames(scene, traj, replace(s, overlay=overlay), result=result))
        f = frames[-1].astype(int)  # the arm is at the goal: the start marker stands alone
        r = 12
        win = f[int(v) - r : int(v) + r + 1, int(u) - r : int(u) + r + 1]
        blue = (win[..., 2] > 150) & (win[..., 0] < 90) & (win[..., 1] < 130)
        assert blue.sum() > 10
        ys, xs = np.nonzero(blue)
        assert abs(xs.mean() - r - (u - int(u))) < 3 and abs(ys.mean() - r - (v - int(v))) < 3


def test_choose_corner_avoids_points():
    s = VideoSettings(width=200, height=100)
    box = overlay_box(["a line of overlay text"], s)
    assert box.corner == "top_left"
    # points in the top-left corner send the box elsewhere; a marker outweighs many path points
    assert choose_corner(box, [[5, 5]], [1.0]).corner == "top_right"
    pts = [[5, 5], [195, 5], [5, 95]] + [[190, 95]] * 50
    assert choose_corner(box, pts, [1000, 1000, 1000] + [1] * 50).corner == "bottom_right"
    # nothing to avoid: the preferred corner
    assert choose_corner(box, np.zeros((0, 2)), []).corner == "top_left"


def test_a_moving_obstacle_moves_in_the_video():
    """Two frames of the same arm configuration at different times (the overlay off) differ
    only because the crossing sphere is elsewhere: the video replays the obstacle's path. A
    scene that stands still gives equal frames."""
    from apf_mj.episode import Trajectory

    settings = replace(SMALL, overlay=False, max_path_points=2)
    frames = {}
    for name in ("crossing_sphere", "paper_sphere"):
        sc = load_scenario(name)
        scene = build_scene(sc)
        _gl_or_skip(scene)
        q = np.array(sc.start_configurations()[0])
        traj = Trajectory(njoints=6)
        for t in (0.0, 2.5):  # the crossing sphere at y = -0.6 and at y = 0.2
            traj.time.append(t)
            traj.q.append(q)
            traj.target.append(q)
            traj.flange.append(np.zeros(3))
            traj.tcp.append(np.zeros(3))
            traj.clearance.append(1.0)
            traj.contacts.append(0)
        out = list(render_frames(scene, traj, replace(settings, fps=1, speed=2.5)))
        frames[name] = (out[0], out[-1])
    a, b = frames["crossing_sphere"]
    assert np.abs(a.astype(int) - b.astype(int)).max() > 50
    a, b = frames["paper_sphere"]
    assert np.array_equal(a, b)
