"""Feasibility at the level a user means: the clearance ladder (2 cm, 1 cm, 5 mm), the goal zone
(the margin's taper near the goal configuration), the label columns and the report's success
over feasible problems at each margin; held-out seeds (``--seed``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from apf_mj import load_scenario
from apf_mj.cli import main
from apf_mj.errors import ScenarioError
from apf_mj.global_planning.oracle import LADDER, NO_FREE_GOAL, solve, solve_ladder
from apf_mj.global_planning.validity import ValidityChecker
from apf_mj.kinematics import Kinematics
from apf_mj.report import summarize
from apf_mj.scene import build_scene
from apf_mj.sweep import load_sweep, read_rows, run_sweep
from apf_mj.sweep.rows import feasibility_cells

from ._folders import write_folder
from .test_sweep import SWEEP, _reached_row

pytest.importorskip("ompl")

GANTRY = load_scenario("paper_gantry")


@pytest.fixture(scope="module")
def checkers():
    kin = Kinematics(build_scene(GANTRY).model, GANTRY.robot_description)
    made: dict[float, ValidityChecker] = {}

    def get(margin: float) -> ValidityChecker:
        if margin not in made:
            made[margin] = ValidityChecker(kin, GANTRY.obstacles, margin=margin)
        return made[margin]

    return get


def _clearance(checker: ValidityChecker, q) -> float:
    return checker.nearest(q)[0]


@pytest.fixture(scope="module")
def near_start(checkers):
    """A start configuration 11-19 mm from the gantry: within the 2 cm rung, outside 1 cm."""
    rng = np.random.default_rng(5)
    base = np.array(GANTRY.start_configurations()[0])
    lo = checkers(0.02)
    for _ in range(20000):
        q = base + rng.uniform(-0.6, 0.6, 6)
        c = _clearance(lo, q)
        if 0.011 < c < 0.019 and lo.self_clearance(q) > 0.01:
            return q
    pytest.skip("no start 11-19 mm from the gantry found")


def test_the_ladder_finds_the_largest_margin_with_a_path(checkers, near_start):
    ladder = solve_ladder(
        GANTRY.robot_description,
        GANTRY.goal,
        GANTRY.obstacles,
        near_start,
        budget=3.0,
        seed=1,
        checkers=checkers,
    )
    assert ladder.answers[0.02].answer == "infeasible"
    assert ladder.answers[0.02].reason.startswith("start in collision")
    assert ladder.margin == 0.01 and ladder.answer.feasible
    assert list(ladder.answers) == [0.02, 0.01]  # stops at the first path
    assert checkers(0.01).path_valid(ladder.answer.path)
    cells = feasibility_cells(ladder)
    assert cells["feasible"] == "feasible" and cells["feasible_margin"] == 0.01
    assert "margin 0.01 m" in cells["feasible_reason"]
    assert cells["feasible_ms"] == pytest.approx(ladder.time_ms)


def test_a_goal_inside_the_transit_margin_is_reached_through_the_goal_zone(checkers):
    """The goal configuration is 8-15 mm from the gantry: no path at a uniform 2 cm ("no
    collision-free goal configuration"), a path with the 5 mm goal zone, whose states beyond
    the zone's radius keep 2 cm."""
    from apf_mj.global_planning.oracle import goal_configurations
    from apf_mj.pose import Pose

    kin = Kinematics(build_scene(GANTRY).model, GANTRY.robot_description)
    rng = np.random.default_rng(11)
    two, five = checkers(0.02), checkers(0.005)
    start = np.array(GANTRY.start_configurations()[0])
    robot = GANTRY.robot_description
    goal = None
    for _ in range(5000):  # a pose every IK branch of which is within 2 cm, one beyond 5 mm
        q = start + rng.uniform(-1.2, 1.2, 6)
        if not 0.006 < _clearance(two, q) < 0.015 or not five.is_valid(q):
            continue
        kin.update(q)
        pose = Pose.from_matrix(kin.flange_pose())
        branches = goal_configurations(robot, pose.matrix(), start, two.q_min, two.q_max)
        if len(branches) and not any(two.is_valid(g) for g in branches):
            goal = pose
            break
    if goal is None:
        pytest.skip("no goal pose with every branch 6-15 mm from the gantry found")
    flat = solve(robot, goal, GANTRY.obstacles, start, budget=3.0, seed=1, checker=two)
    assert flat.answer == "infeasible" and flat.reason.startswith(NO_FREE_GOAL)
    zoned = solve(
        GANTRY.robot_description,
        goal,
        GANTRY.obstacles,
        start,
        budget=3.0,
        seed=1,
        checker=two,
        goal_margin=0.005,
        goal_radius=0.05,
    )
    if zoned.answer == "infeasible":  # every IK branch within 5 mm too: another draw
        pytest.skip(zoned.reason)
    assert zoned.answer == "feasible", zoned.reason
    path = zoned.path
    assert path is not None
    # every waypoint keeps 5 mm, and 2 cm where its links are beyond 5 cm of the goal's
    goals = np.asarray(path[-1])[None, :]
    two.set_goal_zone(goals, 0.05, 0.005)
    try:
        assert two.path_valid(path)
    finally:
        two.set_goal_zone(None)
    assert not two.is_valid(path[-1])  # the goal configuration itself is inside 2 cm
    assert checkers(0.005).path_valid(path)


def test_feasibility_cells_of_a_single_answer_and_of_none():
    empty = feasibility_cells(error="boom")
    assert empty == {
        "feasible": "",
        "feasible_reason": "boom",
        "feasible_ms": "",
        "feasible_margin": "",
    }


def test_the_report_gives_success_over_feasible_at_each_margin(tmp_path):
    rows = []
    for i, (margin, outcome) in enumerate(
        [
            ("0.02", "reached"),
            ("0.02", "reached"),
            ("0.01", "reached"),
            ("0.01", "local_minimum"),
            ("0.005", "local_minimum"),
            ("", "local_minimum"),
        ]
    ):
        rows.append(
            _reached_row(
                i,
                outcome=outcome,
                feasible="feasible" if margin else "infeasible",
                feasible_margin=margin,
            )
        )
    s = summarize(rows)["v"]
    by = s["success_feasible_by_margin"]
    assert list(by) == [f"{m:g}" for m in LADDER]
    assert (by["0.02"]["feasible"], by["0.02"]["success"]) == (2, 2)
    assert (by["0.01"]["feasible"], by["0.01"]["success"]) == (4, 3)
    assert (by["0.005"]["feasible"], by["0.005"]["success"]) == (5, 3)
    assert by["0.005"]["rate"] == pytest.approx(0.6)
    assert s["feasible"] == 5 and s["success_feasible"] == 3
    write_folder(tmp_path, rows)
    from apf_mj.report import write_report

    write_report(tmp_path, plots=False)
    text = (tmp_path / "report.md").read_text()
    assert "success over feasible at 5 mm [95 % CI] | 3/5 = 60.0%" in text
    assert "success over feasible at 20 mm [95 % CI] | 2/2 = 100.0%" in text


@pytest.mark.parametrize(
    "key, value",
    [("ompl_goal_margin", -0.001), ("ompl_goal_radius", 2.0), ("ompl_goal_margin", math.nan)],
)
def test_the_goal_zone_settings_are_bounded(key, value):
    with pytest.raises(ScenarioError, match=key):
        load_scenario("paper_gantry", {f"planner.{key}": value})


def test_a_goal_margin_above_the_transit_margin_is_the_transit_margin(checkers):
    """The zone keeps min(ompl_goal_margin, ompl_margin): a zone margin above the margin
    changes nothing."""
    sc = load_scenario("paper_gantry", {"planner.ompl_goal_margin": 0.5})
    from apf_mj.global_planning.oracle import check_feasibility

    a = check_feasibility(sc, checker=checkers(0.02))
    assert a.feasible and a.margin == 0.02


def test_seed_draws_a_held_out_set(tmp_path, capsys):
    (tmp_path / "t.toml").write_text(SWEEP.replace("episodes = 6", "episodes = 2"))
    sweep = load_sweep(tmp_path / "t.toml")
    run_sweep(tmp_path / "t.toml", tmp_path / "a", workers=1, progress=False)
    run_sweep(tmp_path / "t.toml", tmp_path / "b", workers=1, progress=False, seed=99)
    a, b = read_rows(tmp_path / "a"), read_rows(tmp_path / "b")
    assert [r["start_q1"] for r in a] != [r["start_q1"] for r in b]
    assert a[0]["sweep_fingerprint"] != b[0]["sweep_fingerprint"]
    held = sweep.with_seed(99)
    assert held.seed == 99 and held.fingerprint[:12] == b[0]["sweep_fingerprint"]
    # the same folder with the file's seed is another sweep: refused, nothing changed
    assert main(["sweep", str(tmp_path / "t.toml"), "--out", str(tmp_path / "b"), "--quiet"]) == 2
    assert "seed" in capsys.readouterr().err
    assert (
        main(["sweep", str(tmp_path / "t.toml"), "--seed", "-1", "--out", str(tmp_path / "c")]) == 2
    )


def test_a_resume_across_the_new_column_is_refused(tmp_path, capsys):
    """A folder written before ``feasible_margin`` existed: its definition's columns differ, so
    a resume is refused with one line naming them, and nothing is touched."""
    import json

    (tmp_path / "t.toml").write_text(SWEEP.replace("episodes = 6", "episodes = 1"))
    run_sweep(tmp_path / "t.toml", tmp_path / "o", workers=1, progress=False)
    meta_path = tmp_path / "o" / "sweep.json"
    meta = json.loads(meta_path.read_text())
    meta["definition"]["columns"].remove("feasible_margin")
    meta["fingerprint"] = "an older definition"
    meta_path.write_text(json.dumps(meta))
    before = (tmp_path / "o" / "episodes.csv").read_bytes()
    argv = ["sweep", str(tmp_path / "t.toml"), "--out", str(tmp_path / "o"), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "What differs: columns" in err[0]
    assert (tmp_path / "o" / "episodes.csv").read_bytes() == before
