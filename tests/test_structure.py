"""The package's shape: no import circle (module-level and function-level imports alike), no
module over 350 lines, one list of methods, a correct ``__all__``."""

from __future__ import annotations

import ast
import typing
from pathlib import Path

import pegexplore
from pegexplore import experiments, methods

PACKAGE = Path(pegexplore.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def import_graph() -> dict[str, set[str]]:
    """Module -> the package's modules it imports anywhere in its file (``TYPE_CHECKING`` and
    function-level imports included); ``from pkg import name`` names the submodule when
    ``name`` is one, else ``pkg``."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package[: len(package) - node.level + 1]
                                    + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base
                           for a in node.names]
            else:
                continue
            for target in targets:
                while target and target not in mods:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    deps.add(target)
        graph[name] = deps
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import circle of ``graph`` (empty when there is none)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                return [*stack[stack.index(dep):], dep]
            if dep not in state and (found := visit(dep)):
                return found
        stack.pop()
        state[node] = 2
        return []

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return []


def test_import_graph_sees_function_level_imports() -> None:
    graph = import_graph()
    assert "pegexplore.exploration.explorer" in graph["pegexplore.exploration.runner"]
    assert "pegexplore.learner.fused" in graph["pegexplore.learner.agent"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_module_imports_one_that_imports_it_back() -> None:
    cycle = _cycle(import_graph())
    assert not cycle, "import circle: " + " -> ".join(cycle)


def test_every_module_is_small() -> None:
    big = {name: n for name, path in sorted(_modules().items())
           if (n := len(path.read_text().splitlines())) > 350}
    assert not big, f"modules over 350 lines (split them): {big}"


def test_experiments_all_is_what_it_exports() -> None:
    assert len(experiments.__all__) == len(set(experiments.__all__))
    missing = [n for n in experiments.__all__ if not hasattr(experiments, n)]
    assert not missing
    public = {n for n, v in vars(experiments).items()
              if not n.startswith("_") and not isinstance(v, type(typing))
              and n != "annotations"}
    assert public <= set(experiments.__all__), public - set(experiments.__all__)


def test_one_list_of_methods() -> None:
    from pegexplore import plotting
    from pegexplore.exploration import explorer
    from pegexplore.workbook.profiles import Profile

    assert typing.get_args(methods.MethodName) == tuple(methods.METHODS)
    assert set(methods.METHOD_ORDER) == set(methods.METHODS)
    assert explorer.METHODS is methods.METHODS
    assert plotting.METHODS == methods.METHOD_ORDER
    assert tuple(Profile().methods) == methods.METHOD_ORDER
    assert experiments.PAPER_METHODS == methods.METHOD_ORDER[:3]
