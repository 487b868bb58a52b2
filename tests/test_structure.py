"""The package's structure: no import cycles between its modules (at module level, and with the
imports inside functions), one home for each shared constant, a reason beside every complex
function, one planner interface."""

import ast
import importlib.util
import re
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
                    for alias in sub.names:  # `from . import kernels` imports a submodule
                        folder = ROOT.parent / mod.replace(".", "/")
                        if (folder / f"{alias.name}.py").exists() or (folder / alias.name).is_dir():
                            out.add(f"{mod}.{alias.name}")
                        else:  # a name of the package's __init__ (a parent's too)
                            out.add(mod)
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


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """The ids of the nodes under an ``if TYPE_CHECKING:`` block (never imported at run time)."""
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for stmt in node.body:
                skip |= {id(n) for n in ast.walk(stmt)}
    return skip


def _all_imports(path: Path, name: str, modules: dict[str, Path]) -> dict[str, int]:
    """Modules of apf_mj that ``path`` imports anywhere: at module level and inside functions and
    methods (not under TYPE_CHECKING), each with the line of its first import. ``from P import
    x`` imports the module ``P.x`` where there is one, else ``P`` itself (its ``__init__``: a
    parent package too, as usual); a package's own parents are implied, not edges."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_nodes(tree)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out: dict[str, int] = {}
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if not mod.startswith("apf_mj"):
                continue
            attributes = False
            for alias in node.names:
                if f"{mod}.{alias.name}" in modules:
                    out.setdefault(f"{mod}.{alias.name}", node.lineno)
                else:
                    attributes = True
            if attributes:
                out.setdefault(mod, node.lineno)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("apf_mj"):
                    out.setdefault(alias.name, node.lineno)
    return out


#: Imports (importer, imported) left out of the cycle test until their cycle is broken; each
#: names the cycle it closes.
KNOWN_CYCLE_EDGES: set[tuple[str, str]] = set()  # none: every cycle is broken


def _find_cycle(graph: dict[str, dict[str, int]]) -> list[str] | None:
    """One cycle of ``graph`` as a chain of modules (the first again at its end), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                return stack[stack.index(d) :] + [d]
            if d not in state and (cycle := visit(d)) is not None:
                return cycle
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)) is not None:
            return cycle
    return None


def test_no_import_cycles_with_the_imports_inside_functions():
    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph = {
        m: {
            d: line
            for d, line in _all_imports(p, m, modules).items()
            if d in modules and d != m and (m, d) not in KNOWN_CYCLE_EDGES
        }
        for m, p in modules.items()
    }
    cycle = _find_cycle(graph)
    if cycle is not None:
        chain = [
            f"{a} ({modules[a].relative_to(ROOT.parent)}:{graph[a][b]})"
            for a, b in zip(cycle, cycle[1:])
        ]
        pytest.fail("import cycle: " + " -> ".join([*chain, cycle[-1]]))


def test_the_cycle_finder_names_the_chain():
    graph = {"a": {"b": 1}, "b": {"c": 2}, "c": {"a": 3}, "d": {"a": 4}}
    assert _find_cycle(graph) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b": 1}, "b": {}}) is None


def test_function_level_imports_are_seen(tmp_path):
    pkg = tmp_path / "apf_mj"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .low import x\n")
    (pkg / "sub" / "low.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from ..other import T\n"
        "def f():\n    from apf_mj.sub import y\n    from . import low\n"
    )
    modules = {"apf_mj": pkg, "apf_mj.sub": pkg / "sub", "apf_mj.sub.low": pkg, "apf_mj.other": pkg}
    found = _all_imports(pkg / "sub" / "low.py", "apf_mj.sub.low", modules)
    assert found == {"apf_mj.sub": 5, "apf_mj.sub.low": 6}  # not the TYPE_CHECKING import


#: Each shared constant, its one home (the lowest layer that needs it), and the other names it
#: went by. No other module assigns any of these names at module level.
CONSTANT_HOMES = {
    "FIELD_VARIANTS": ("apf_mj.settings", ("VARIANTS",)),
    "MIN_CLEARANCE": ("apf_mj.fields.base", ()),
    "TIE": ("apf_mj.fields.base", ("_TIE",)),
}
#: Modules that still define a constant's old copy: their owners import it next (issue 21).
KNOWN_CONSTANT_COPIES: set[tuple[str, str]] = set()


def _module_level_names(tree: ast.Module) -> dict[str, int]:
    """Names a module assigns at its top level (also under if/try), with their lines."""
    out: dict[str, int] = {}
    stack: list[ast.stmt] = list(tree.body)
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.If, ast.Try)):
            stack += [*node.body, *node.orelse, *getattr(node, "finalbody", [])]
            stack += [s for h in getattr(node, "handlers", []) for s in h.body]
        targets = []
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        for t in targets:
            for n in ast.walk(t):
                if isinstance(n, ast.Name):
                    out.setdefault(n.id, node.lineno)
    return out


def test_each_shared_constant_has_one_home():
    import importlib

    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    names = {n: c for c, (_, aliases) in CONSTANT_HOMES.items() for n in (c, *aliases)}
    found = []
    for m, p in sorted(modules.items()):
        for name, line in _module_level_names(ast.parse(p.read_text())).items():
            constant = names.get(name)
            if constant is None or m == CONSTANT_HOMES[constant][0]:
                continue
            if (m, name) not in KNOWN_CONSTANT_COPIES:
                found.append(
                    f"{p.relative_to(ROOT.parent)}:{line}: {name} (home: {constant} in "
                    f"{CONSTANT_HOMES[constant][0]})"
                )
    assert not found, "a shared constant defined again:\n" + "\n".join(found)
    for constant, (home, _) in CONSTANT_HOMES.items():
        assert hasattr(importlib.import_module(home), constant)


#: Files (or folders, ending in "/") whose functions above the threshold have no reason yet:
#: (issue 21: being split) as pyproject.toml's per-file-ignores, or their owners add it next.
COMPLEXITY_COMMENT_PENDING = ()
#: Above this (McCabe) complexity a function carries a ``# complexity N: why`` comment.
COMPLEXITY_NOTE = 12


def test_complex_functions_say_why_they_stay():
    if importlib.util.find_spec("mccabe") is None:
        pytest.skip("the mccabe package counts the complexity (pip install mccabe)")
    import mccabe

    missing = []
    for p in sorted(ROOT.rglob("*.py")):
        rel = p.relative_to(ROOT.parent).as_posix()
        if any(
            rel == f or (f.endswith("/") and rel.startswith(f)) for f in COMPLEXITY_COMMENT_PENDING
        ):
            continue
        text = p.read_text()
        lines = text.splitlines()
        tree = ast.parse(text)
        first_line = {  # a decorated function's first line is its first decorator's
            n.lineno: min([d.lineno for d in n.decorator_list] or [n.lineno])
            for n in ast.walk(tree)
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
        }
        visitor = mccabe.PathGraphingAstVisitor()
        visitor.preorder(tree, visitor)
        for graph in visitor.graphs.values():
            if graph.complexity() <= COMPLEXITY_NOTE:
                continue
            top = first_line.get(graph.lineno, graph.lineno)
            above = lines[max(0, top - 4) : top - 1]
            if not any(re.match(r"\s*# complexity\b", line) for line in above):
                missing.append(f"{rel}:{graph.lineno}: {graph.entity} ({graph.complexity()})")
    assert not missing, "no '# complexity N: why' comment above:\n" + "\n".join(missing)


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
    from apf_mj.planners import Planner, Problem, make_planner
    from apf_mj.scenario import load_scenario

    sc = load_scenario("paper_sphere", overrides)
    p = make_planner(Problem.from_scenario(sc, sphere_scene))
    assert isinstance(p, Planner)
    p.reset(sc.start_configurations()[0])
    info = p.step()
    assert info.q.shape == (6,) and p.local_minima == 0 and p.escapes == 0
