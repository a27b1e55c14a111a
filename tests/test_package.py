"""The shape of the package (CONTRIBUTING.md): no import circles, no private names across modules,
no private API of scipy or numpy, numba only where it is needed, teaching solvers that fit on a screen.

The grading code (rlcourse/grading) is left out: it is reworked on its own (issue 14, item 4)."""

import ast
import importlib.util
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import rlcourse
from rlcourse import dp

PACKAGE = Path(rlcourse.__file__).parent
MODULES = {
    ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__"): path
    for path in sorted(PACKAGE.rglob("*.py"))
    if "grading" not in path.relative_to(PACKAGE).parts and path.name != "_jupyter.py"
}


def module_level_imports(path: Path) -> list[tuple[str, list[str]]]:
    """``(module, names)`` of the import statements that run when the module is imported."""
    found = []
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.module, [alias.name for alias in node.names]))
    return found


def package_imports(name: str) -> set[str]:
    """The package's modules that ``name`` imports at import time (``from rlcourse import x`` counts as x)."""
    out = set()
    for module, names in module_level_imports(MODULES[name]):
        if not module.startswith("rlcourse"):
            continue
        out |= {f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES} or {module}
    return out & set(MODULES)


def test_the_package_has_no_import_circle():
    graph = {name: package_imports(name) - {name} for name in MODULES}
    state: dict[str, str] = {}

    def visit(name, path):
        state[name] = "open"
        for other in sorted(graph[name]):
            if state.get(other) == "open":
                cycle = path[path.index(other) :] + [other]
                pytest.fail("import circle: " + " -> ".join(cycle))
            if other not in state:
                visit(other, [*path, other])
        state[name] = "done"

    for name in MODULES:
        if name not in state:
            visit(name, [name])


def test_no_private_name_is_imported_from_another_module():
    bad = []
    for name, path in MODULES.items():
        for module, names in module_level_imports(path):
            if module.startswith("rlcourse"):
                bad += [f"{name}: from {module} import {n}" for n in names if n.startswith("_") and n != "__version__"]
    assert bad == []


def test_no_private_attribute_of_another_module_is_used():
    """``dp._helper`` in another module: a private name that should be public in its home, or moved."""
    bad = []
    for name, path in MODULES.items():
        tree = ast.parse(path.read_text())
        aliases = {}  # local name -> package module
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rlcourse"):
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in MODULES:
                        aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
                if node.attr.startswith("_") and not node.attr.startswith("__"):
                    bad.append(f"{name}: {node.value.id}.{node.attr}")
    assert bad == []


def test_no_private_api_of_scipy_or_numpy():
    bad = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            modules = []
            if isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                modules = [node.module] + [f"{node.module}.{alias.name}" for alias in node.names]
            for module in modules:
                parts = module.split(".")
                if parts[0] in ("numpy", "scipy") and any(p.startswith("_") for p in parts[1:]):
                    bad.append(f"{name}: {module}")
    assert bad == []


def test_numba_is_imported_only_to_sweep_a_sparse_mdp():
    """Importing the package, solving a dense MDP and building a sparse one never load numba (half a
    second, 110 MB); the first value iteration of a sparse MDP does, if numba is installed."""
    code = (
        "import sys, rlcourse, rlcourse.dp, rlcourse.control, rlcourse.envs\n"
        "from rlcourse.examples import grid_world, russell_norvig_4x3\n"
        "rlcourse.dp.value_iteration(russell_norvig_4x3()); rlcourse.dp.policy_iteration(russell_norvig_4x3())\n"
        "mdp = grid_world(10, 10); rlcourse.dp.policy_iteration(mdp)\n"
        "print(sorted({m.split('.')[0] for m in sys.modules} & {'numba', 'llvmlite'}))\n"
        "rlcourse.dp.value_iteration(mdp)\n"
        "print('numba' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out[0] == "[]"
    assert out[1] == str(importlib.util.find_spec("numba") is not None)


@pytest.mark.parametrize(
    "solver,calls",
    [
        (dp.value_iteration, ["bellman_backup"]),
        (dp.policy_iteration, ["policy_evaluation_exact", "bellman_backup", "greedy_policy", "optimal_actions"]),
        (dp.policy_evaluation_iterative, ["policy_chain"]),
        (dp.modified_policy_iteration, ["bellman_backup", "policy_chain"]),
    ],
)
def test_the_teaching_solvers_fit_on_a_screen_and_call_the_named_equations(solver, calls):
    """The DP chapter shows these with inspect.getsource: a body of at most 30 lines (docstring
    aside) that calls the functions of the lecture's equations, and hands over in one place."""
    source = inspect.getsource(solver)
    body = ast.parse(source).body[0].body[1:]  # without the docstring
    lines = body[-1].end_lineno - body[0].lineno + 1
    assert lines <= 30, f"{solver.__name__}: {lines} lines"
    tree = ast.parse(source)
    called = {node.func.id for node in ast.walk(tree) if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    assert set(calls) <= called
    hand_overs = [
        node
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and getattr(node.value, "id", "") == "dp_large"
    ]
    assert len(hand_overs) <= 2  # the one hand-over: a test and a call
