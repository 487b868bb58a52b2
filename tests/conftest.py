import logging

import numpy as np
import pytest

# apf_mj before mujoco: importing apf_mj picks MUJOCO_GL, which MuJoCo reads when it is imported
from apf_mj.scenario import SCENARIO_DIR, load_scenario
from apf_mj.scene import build_scene


# MuJoCo writes its warnings (a NaN state, a full contact buffer) to MUJOCO_LOG.TXT in the working
# directory unless a handler takes them: the suite routes them to logging instead, so it never
# writes into the tree (the episodes still see them: MjData.warning counts them either way).
def _route_mujoco_warnings() -> None:
    import mujoco

    mujoco.set_mju_user_warning(lambda msg: logging.getLogger("mujoco").warning(msg))


_route_mujoco_warnings()


# A cold numba cache (a fresh machine, CI) makes the first CLI command of a process that compiles
# a kernel print apf_mj.kernels.COMPILE_NOTE on stderr, once. In the suite's own processes that
# line would land in whichever test compiles first; the tests of the note itself
# (tests/test_guidance.py) set this back, and subprocesses filter it (without_compile_note).
def _note_already_printed() -> None:
    from apf_mj import kernels

    kernels._NOTE["printed"] = True


_note_already_printed()

PI = np.pi
TABLE2_START = (-PI / 1.7, -PI / 3, PI / 4, PI / 6, PI / 4, PI / 20)
TABLE2_GOAL = (-PI / 0.9, -PI / 6, PI / 4, PI / 3, -PI / 4, PI / 20)
TABLE3_START = (4 * PI / 3, -PI / 2, 0, 0, PI, 0)
TABLE3_GOAL = (7 * PI / 6, -PI / 8, PI / 6, PI / 8, 3 * PI / 4, PI / 4)


@pytest.fixture(scope="session")
def gantry_scene():
    return build_scene(load_scenario(SCENARIO_DIR / "paper_gantry.toml"))


@pytest.fixture(scope="session")
def sphere_scene():
    return build_scene(load_scenario(SCENARIO_DIR / "paper_sphere.toml"))


# The slow tier runs on pytest-xdist workers (`make test`: `-m slow -n 2 --dist loadgroup`), which
# take the tests in the order collected (pytest-xdist sorts groups ahead: the "ray" group, one
# cluster, goes to a worker first). The million-row folder (tests/test_results_memory.py, about
# 3.5 minutes alone) is collected first, so that the other worker starts it at once and the rest
# share the workers meanwhile; collected where it is, it would run last, alone.
FIRST = ("tests/test_results_memory.py::test_a_million_row_folder_in_bounded_memory",)


def pytest_collection_modifyitems(config, items):
    items.sort(key=lambda item: item.nodeid not in FIRST)  # a stable sort: the rest keep order


def without_compile_note(err: str) -> str:
    """``err`` without the one line a cold numba cache prints (apf_mj.kernels.COMPILE_NOTE):
    on a fresh machine (CI) whichever test compiles the kernels first in its process sees it."""
    from apf_mj.kernels import COMPILE_NOTE

    return "".join(line for line in err.splitlines(keepends=True) if line.strip() != COMPILE_NOTE)
