"""The library calls behind the command line (``apf_mj.runs``), used from Python."""

from __future__ import annotations

import pytest

from apf_mj.errors import ApfMjError, ScenarioError
from apf_mj.runs import EpisodeRun, run_scenario, scene_summary
from apf_mj.scenario import load_scenario


def test_run_scenario_writes_its_outputs_and_calls_back(tmp_path):
    events = []
    runs = run_scenario(
        "paper_table3_ik",
        overrides={"planner.max_steps": 50},
        mode="kinematic",
        trajectory=tmp_path / "t" / "traj.csv",
        on_result=lambda run: events.append(("result", run.start_index)),
        on_output=lambda run, what: events.append((what, run.start_index)),
    )
    assert len(runs) == 3 and all(isinstance(r, EpisodeRun) for r in runs)
    assert [r.start_index for r in runs] == [0, 1, 2]
    assert events == [("result", 0), ("result", 1), ("result", 2)]
    assert all(
        r.trajectory is not None and r.trajectory_csv == tmp_path / "t" / "traj.csv" for r in runs
    )
    lines = (tmp_path / "t" / "traj.csv").read_text().splitlines()
    assert lines[0].startswith("episode,time,q1") and len(lines) == 1 + sum(
        len(r.trajectory.time) for r in runs
    )


def test_run_scenario_takes_a_scenario(tmp_path):
    sc = load_scenario("paper_sphere", {"planner.max_steps": 20})
    (run,) = run_scenario(sc, mode="kinematic")
    assert run.result.steps <= 20 and run.trajectory is None and run.video is None
    (run,) = run_scenario(sc, mode="kinematic", record=True)
    assert len(run.trajectory.time) > 0
    with pytest.raises(ApfMjError, match="overrides apply to a scenario file"):
        run_scenario(sc, overrides={"planner.escape": False})
    with pytest.raises(ScenarioError, match="'--start': expected an index below 1"):
        run_scenario(sc, start=1)


def test_outputs_are_checked_before_any_episode(tmp_path, monkeypatch):
    import apf_mj.episode as episode

    def never(*a, **kw):
        raise AssertionError("an episode ran")

    monkeypatch.setattr(episode, "run_episode", never)
    (tmp_path / "file").write_text("")
    with pytest.raises(ApfMjError, match="cannot write"):
        run_scenario("paper_sphere", trajectory=tmp_path / "file" / "t.csv")


def test_scene_summary():
    text = scene_summary("paper_gantry")
    assert text.startswith("scenario paper_gantry") and "start[0]" in text and "goal flange" in text


def test_pose_has_its_own_module():
    from apf_mj.pose import Pose
    from apf_mj.scenario import Pose as ScenarioPose

    assert Pose is ScenarioPose
