"""The package's structure: no import cycles between its modules, one planner interface."""

import ast
from pathlib import Path

import pytest

import apf_mj

ROOT = Path(apf_mj.__file__).parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _top_level_imports(path: Path, name: str) -> set[str]:
    """Modules of apf_mj that ``path`` imports when it is imported (module level only, not
    inside functions, not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in tree.body:
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            continue
        for sub in [node] if not isinstance(node, ast.Try) else node.body:
            if isinstance(sub, ast.ImportFrom):
                if sub.level:
                    base = package.split(".")
                    base = base[: len(base) - (sub.level - 1)]
                    mod = ".".join(base + ([sub.module] if sub.module else []))
                else:
                    mod = sub.module or ""
                if mod.startswith("apf_mj"):
                    out.add(mod)
                    for alias in sub.names:  # `from . import kernels` imports a submodule
                        if (ROOT.parent / (mod.replace(".", "/") + f"/{alias.name}.py")).exists():
                            out.add(f"{mod}.{alias.name}")
                        if (ROOT.parent / (mod.replace(".", "/") + f"/{alias.name}")).is_dir():
                            out.add(f"{mod}.{alias.name}")
            elif isinstance(sub, ast.Import):
                out |= {a.name for a in sub.names if a.name.startswith("apf_mj")}
    return out


def test_no_import_cycles():
    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph = {
        m: {d for d in _top_level_imports(p, m) if d in modules and d != m}
        for m, p in modules.items()
    }
    # a package's own __init__ is imported before its submodules: edges to parents are implied
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycle = stack[stack.index(d) :] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


@pytest.mark.parametrize(
    "overrides",
    [
        {"planner.algorithm": "apf"},
        {"planner.algorithm": "apf", "planner.implementation": "reference"},
        {"planner.algorithm": "apf-khatib"},
        {"planner.algorithm": "mink"},
        {"planner.algorithm": "ompl"},
        {"planner.algorithm": "apf-guided"},
    ],
)
def test_every_planner_has_the_planner_interface(overrides, sphere_scene):
    from apf_mj.planners import Planner, make_planner
    from apf_mj.scenario import load_scenario

    sc = load_scenario("paper_sphere", overrides)
    p = make_planner(sphere_scene.model, sc.obstacles, sc.goal, sc.planner)
    assert isinstance(p, Planner)
    p.reset(sc.start_configurations()[0])
    info = p.step()
    assert info.q.shape == (6,) and p.local_minima == 0 and p.escapes == 0
