"""The file readers (apf_mj/readers): the declared tables and their checker, the planner's
sub-tables ([planner.ompl], ...) and their flat aliases, the sweep key ``oracle``, the algorithm
names checked where files are read, and the layer's imports (no cycle back to the readers)."""

import subprocess
import sys

import pytest

from apf_mj.cli import main
from apf_mj.errors import ScenarioError
from apf_mj.planners.registry import ALGORITHMS
from apf_mj.readers.tables import REQUIRED, Key, Reader, Table, read_table
from apf_mj.scenario import SCENARIO_DIR, load_scenario
from apf_mj.settings import PlannerSettings
from apf_mj.sweep import load_sweep

SPHERE = (SCENARIO_DIR / "paper_sphere.toml").read_text()
SUBTABLES = """
[planner.ompl]
budget = 2.5
seed = 7
[planner.mink]
min_distance = 0.02
[planner.guided]
max_queries = 3
"""
FLAT = {
    "planner.ompl_budget": 2.5,
    "planner.ompl_seed": 7,
    "planner.mink_min_distance": 0.02,
    "planner.guided_max_queries": 3,
}
SWEEP = f"""
name = "t"
base = "{SCENARIO_DIR / "paper_sphere.toml"}"
episodes = 2
seed = 3
mode = "kinematic"
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _with_planner(text: str, extra: str) -> str:
    """The sphere scenario with ``extra`` (sub-tables) after its own tables."""
    return text + "\n" + extra


# ---------------------------------------------------------------------------------------------
# The declared tables
TABLE = Table(
    "[t]",
    (
        Key("n", "int", REQUIRED, bounds=(1, 10)),
        Key("x", "number", 0.5, bounds=(0.0, 1.0), unit="m"),
        Key("mode", "str", "a", choices=("a", "b")),
        Key("name", "str", "ok", rules=((lambda s: s.isalnum(), "letters and digits"),)),
        Key("flag", "bool", True),
    ),
)


def test_a_declared_table_gives_every_key_with_its_default():
    got = read_table(Reader("f.toml"), {"n": 3, "x": 1}, TABLE, "t.")
    assert got == {"n": 3, "x": 1.0, "mode": "a", "name": "ok", "flag": True}
    assert isinstance(got["x"], float)


@pytest.mark.parametrize(
    "table, message",
    [
        ({}, "f.toml: key 't.n': expected a whole number in [1, 10] (it is missing)"),
        ({"n": 11}, "key 't.n': expected a whole number in [1, 10], got 11"),
        ({"n": True}, "key 't.n': expected a whole number in [1, 10], got True"),
        ({"n": 2, "x": float("nan")}, "key 't.x': expected a number in [0, 1] m"),
        ({"n": 2, "x": 10**400}, "key 't.x': expected a number in [0, 1] m"),
        ({"n": 2, "mode": "c"}, "key 't.mode': expected one of ['a', 'b'], got 'c'"),
        ({"n": 2, "mode": ["a"]}, "key 't.mode': expected one of ['a', 'b'], got ['a']"),
        ({"n": 2, "name": "a b"}, "key 't.name': expected letters and digits, got 'a b'"),
        ({"n": 2, "flag": 1}, "key 't.flag': expected true or false, got 1"),
        (
            {"n": 2, "nope": 1},
            "key 't.nope': expected one of ['flag', 'mode', 'n', 'name', 'x'] in [t] (unknown key)",
        ),  # noqa: E501
    ],
)
def test_the_checker_says_the_file_the_key_and_what_was_expected(table, message):
    with pytest.raises(ScenarioError) as info:
        read_table(Reader("f.toml"), table, TABLE, "t.")
    assert message in str(info.value)


def test_a_key_of_an_unknown_type_is_refused_where_it_is_declared():
    with pytest.raises(ValueError, match="type must be one of"):
        Key("k", "float64")


# ---------------------------------------------------------------------------------------------
# [planner.mink], [planner.ompl], [planner.guided]
def test_planner_sub_tables_are_the_flat_settings(tmp_path):
    sub = load_scenario(_write(tmp_path, _with_planner(SPHERE, SUBTABLES)))
    flat = load_scenario(SCENARIO_DIR / "paper_sphere.toml", FLAT)
    assert sub.planner == flat.planner
    assert sub.planner.ompl_budget == 2.5 and sub.planner.ompl_seed == 7
    assert sub.planner.mink_min_distance == 0.02 and sub.planner.guided_max_queries == 3
    assert sub.planner.to_dict() == flat.planner.to_dict()  # rows: the same flat fields


def test_one_setting_in_both_spellings_is_an_error_naming_both(tmp_path):
    text = _with_planner(SPHERE, "[planner.ompl]\nbudget = 2.0\n")
    text = text.replace("[planner]\n", "[planner]\nompl_budget = 1.0\n")
    assert "ompl_budget = 1.0" in text
    p = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    msg = str(info.value)
    assert "'planner.ompl.budget'" in msg and "planner.ompl_budget" in msg and "not both" in msg
    assert main(["check", str(p)]) == 2  # the command line: one line, exit code 2


@pytest.mark.parametrize(
    "extra, key",
    [
        ("[planner.ompl]\nbogus = 1\n", "planner.ompl.bogus"),
        ("[planner.mink]\nbudget = 1.0\n", "planner.mink.budget"),  # an ompl setting
        ("[planner.guided]\nmax_queries = true\n", "planner.guided_max_queries"),
        ("[planner.ompl]\nbudget = -1.0\n", "planner.ompl_budget"),
    ],
)
def test_bad_sub_table_keys(tmp_path, extra, key):
    with pytest.raises(ScenarioError, match=f"'{key}'"):
        load_scenario(_write(tmp_path, _with_planner(SPHERE, extra)))


def test_a_sub_table_must_be_a_table():
    with pytest.raises(ScenarioError, match="'planner.ompl': expected a table of the ompl_"):
        load_scenario("paper_sphere", {"planner.ompl": 3})


@pytest.mark.parametrize(
    "override",
    [
        {"planner.ompl_budget": 1.5},
        {"planner.ompl.budget": 1.5},
        {"planner.ompl": {"budget": 1.5}},
        {"planner": {"ompl": {"budget": 1.5}}},
        {"planner": {"ompl_budget": 1.5}},
    ],
)
def test_an_override_in_either_spelling_replaces_the_file_s_in_either(tmp_path, override):
    sub = _write(tmp_path, _with_planner(SPHERE, SUBTABLES))
    for path in (sub, SCENARIO_DIR / "paper_sphere.toml"):
        sc = load_scenario(path, override)
        assert sc.planner.ompl_budget == 1.5
    assert load_scenario(sub, override).planner.ompl_seed == 7  # the rest of the table stays


def test_set_takes_the_flat_name_and_the_sub_table_s(tmp_path, capsys):
    from apf_mj.cli import _parse_overrides

    over = _parse_overrides(["planner.ompl.budget=1.25", "planner.guided_max_queries=2"])
    sc = load_scenario(_write(tmp_path, _with_planner(SPHERE, SUBTABLES)), over)
    assert sc.planner.ompl_budget == 1.25 and sc.planner.guided_max_queries == 2


# ---------------------------------------------------------------------------------------------
# Sweeps: [planner] sub-tables, [[variant]] inline tables and dotted keys, [variants] grids
def test_variant_sub_tables_are_the_flat_settings_and_labels(tmp_path):
    inline = SWEEP + '[[variant]]\nalgorithm = "ompl"\nompl = { budget = 2.0 }\n'
    inline += '[[variant]]\nalgorithm = "ompl"\nompl.budget = 1.0\nompl.seed = 4\n'
    flat = SWEEP + '[[variant]]\nalgorithm = "ompl"\nompl_budget = 2.0\n'
    flat += '[[variant]]\nalgorithm = "ompl"\nompl_budget = 1.0\nompl_seed = 4\n'
    a = load_sweep(_write(tmp_path, inline, "a.toml"))
    b = load_sweep(_write(tmp_path, flat, "b.toml"))
    assert (
        a.variants
        == b.variants
        == (
            {"algorithm": "ompl", "ompl_budget": 2.0},
            {"algorithm": "ompl", "ompl_budget": 1.0, "ompl_seed": 4},
        )
    )
    assert (
        a.labels()
        == b.labels()
        == [
            "algorithm=ompl,ompl_budget=2.0",
            "algorithm=ompl,ompl_budget=1.0,ompl_seed=4",
        ]
    )


def test_a_variant_in_both_spellings_is_an_error_naming_both(tmp_path):
    p = _write(tmp_path, SWEEP + "[[variant]]\nompl_budget = 2.0\nompl = { budget = 1.0 }\n")
    with pytest.raises(ScenarioError) as info:
        load_sweep(p)
    msg = str(info.value)
    assert "'variant[0].ompl.budget'" in msg and "variant[0].ompl_budget" in msg
    assert main(["check", str(p)]) == 2


def test_a_variants_grid_and_a_sweep_planner_table_take_sub_tables(tmp_path):
    text = SWEEP + "[planner.ompl]\nseed = 9\n[variants.ompl]\nbudget = [1.0, 2.0]\n"
    s = load_sweep(_write(tmp_path, text))
    assert s.labels() == ["ompl_budget=1.0", "ompl_budget=2.0"]
    assert s.base.planner.ompl_seed == 9
    text = SWEEP + "[planner]\nompl_seed = 8\n[planner.ompl]\nseed = 9\n"
    with pytest.raises(ScenarioError, match="'planner.ompl.seed'"):
        load_sweep(_write(tmp_path, text, "c.toml"))


# ---------------------------------------------------------------------------------------------
# oracle = true | false
def test_oracle_defaults_to_true_and_counts_in_the_fingerprint_only_when_false(tmp_path):
    default = load_sweep(_write(tmp_path, SWEEP, "d.toml"))
    on = load_sweep(_write(tmp_path, SWEEP + "oracle = true\n", "on.toml"))
    off = load_sweep(_write(tmp_path, SWEEP + "oracle = false\n", "off.toml"))
    assert default.oracle is True and on.oracle is True and off.oracle is False
    assert default.fingerprint == on.fingerprint != off.fingerprint
    assert "oracle" not in default.definition() and off.definition()["oracle"] is False
    with pytest.raises(ScenarioError, match="'oracle': expected true or false, got 'no'"):
        load_sweep(_write(tmp_path, SWEEP + 'oracle = "no"\n', "bad.toml"))


# ---------------------------------------------------------------------------------------------
# The algorithm names: the planner registry's, checked where files are read
def test_the_algorithm_is_checked_by_the_readers():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_sphere", {"planner.algorithm": "nope"})
    assert f"'planner.algorithm': expected one of {list(ALGORITHMS)}, got 'nope'" in str(info.value)


def test_a_variant_s_algorithm_is_checked(tmp_path):
    p = _write(tmp_path, SWEEP + '[variants]\nalgorithm = ["apf", "nope"]\n')
    with pytest.raises(ScenarioError, match=r"'variants \(1\)': expected valid planner settings"):
        load_sweep(p)


def test_the_settings_import_no_planner_and_keep_their_other_choices():
    code = (
        "import sys, apf_mj.settings; "
        "print(any(m.startswith('apf_mj.planners') or m.startswith('apf_mj.readers') "
        "for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
    assert not hasattr(__import__("apf_mj.settings").settings, "ALGORITHMS")
    with pytest.raises(ValueError, match="implementation: expected one of"):
        PlannerSettings(implementation="slow")
    with pytest.raises(ValueError, match="max_steps: expected a whole number, got 1.5"):
        PlannerSettings(max_steps=1.5)


# ---------------------------------------------------------------------------------------------
# The layer's imports
@pytest.mark.parametrize(
    "first",
    [
        "apf_mj.readers.sweep",
        "apf_mj.readers.scenario",
        "apf_mj.sweep.file",
        "apf_mj.sweep",
        "apf_mj.scenario",
        "apf_mj.paths",
        "apf_mj.motion",
        "apf_mj.readers.planner",
    ],
)
def test_every_reader_imports_first(first):
    """Whichever module is imported first, the others follow (no cycle at import time), and
    the old homes re-export the readers' names."""
    code = (
        f"import {first}\n"
        "from apf_mj.sweep import load_sweep as b\n"
        "from apf_mj.readers.sweep import load_sweep as c\n"
        "from apf_mj.scenario import load_scenario, scenario_from_dict, parse_angle, Reader\n"
        "from apf_mj.readers.scenario import load_scenario as d\n"
        "import apf_mj\n"
        "assert b is c and load_scenario is d is apf_mj.load_scenario\n"
        "print(b('sweep_sphere').name)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "sweep_sphere"


def test_scenario_paths_and_motion_import_no_reader_of_scenarios():
    """The data modules (a scenario, its paths, their motion) import none of the scenario
    readers: only the leaf readers of angles and input files."""
    code = (
        "import sys, apf_mj.scenario, apf_mj.paths, apf_mj.motion; "
        "print(sorted(m for m in sys.modules if m.startswith('apf_mj.readers')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert (
        out.stdout.strip() == "['apf_mj.readers', 'apf_mj.readers.angles', 'apf_mj.readers.inputs']"
    )
