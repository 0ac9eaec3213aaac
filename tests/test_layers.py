"""The package's layers (pyproject.toml [tool.importlinter]) hold, nothing imports in a circle,
and the code passes the project's lint rules (pyproject.toml [tool.ruff])."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import grimp
import pytest

from windquad_cosim.paths import project_root

REPO_ROOT = project_root()
BIN = Path(sys.executable).parent


def test_import_contracts_are_kept():
    proc = subprocess.run([BIN / "lint-imports", "--no-cache"], cwd=REPO_ROOT, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def _cycles(graph) -> list[list[str]]:
    """Every module that reaches itself, with one path (Tarjan-free DFS; the package is small)."""
    found = []
    modules = sorted(m for m in graph.modules if not m.endswith("__init__"))
    edges = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in modules}
    for start in modules:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in edges.get(node, ()):
                if nxt == start:
                    found.append(path + [start])
                    stack.clear()
                    break
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
    return found


def test_no_import_circles():
    graph = grimp.build_graph("windquad_cosim")
    # a package's __init__ re-exporting its own modules is not a circle of modules
    cycles = [c for c in _cycles(graph) if not any(m.count(".") == 1 and m in graph.modules and
                                                   c[0].startswith(m + ".") for m in c[1:-1])]
    assert cycles == [], "import circles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_ruff_lint_passes():
    proc = subprocess.run([BIN / "ruff", "check", "--no-cache", "src", "tests"], cwd=REPO_ROOT,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.slow
def test_every_function_is_under_100_lines():
    import ast

    long = []
    for path in sorted((REPO_ROOT / "src" / "windquad_cosim").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 100:
                long.append(f"{path.relative_to(REPO_ROOT)}:{node.lineno} {node.name}")
    assert long == [], "split these at their sections: " + ", ".join(long)


def test_only_the_master_and_the_benchmarks_construct_a_simulation():
    """master.run is the one way to run a system: the CLI, the campaign and the studies use it."""
    import ast

    package = REPO_ROOT / "src" / "windquad_cosim"
    found = []
    for path in package.rglob("*.py"):
        if path.relative_to(package).parts[0] in ("master", "bench"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) == "Simulation":
                found.append(f"{path.relative_to(package)}:{node.lineno}")
    assert not found, f"a Simulation constructed outside the master: {found}"
