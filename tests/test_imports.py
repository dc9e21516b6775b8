"""The package's modules import each other without a cycle.

Every ``import hrcplan...`` and ``from hrcplan... import ...`` counts: at the top of a
module, inside a function (a deferred import is still a dependency), and under
``if TYPE_CHECKING:`` (a type-only import still ties the two modules' designs
together). Importing ``hrcplan.a.b`` runs ``hrcplan/a/__init__.py`` first, so it
depends on the package ``hrcplan.a`` as well, unless the importer is in that package
itself (its ``__init__`` may import its own modules; naming the package explicitly counts).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator, Mapping
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "hrcplan"


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imported(node: ast.AST, module: str, is_package: bool, known: set[str]) -> Iterator[str]:
    """The package's modules that one import statement names."""
    if isinstance(node, ast.Import):
        yield from (alias.name for alias in node.names if alias.name.startswith("hrcplan"))
        return
    if not isinstance(node, ast.ImportFrom):
        return
    base = node.module or ""
    if node.level:  # relative: from the module's package, one level up per extra dot
        anchor = module.split(".") if is_package else module.split(".")[:-1]
        anchor = anchor[: len(anchor) - node.level + 1]
        base = ".".join([*anchor, base] if base else anchor)
    if base != "hrcplan" and not base.startswith("hrcplan."):
        return
    yield base
    # ``from hrcplan.pkg import name`` imports a submodule when ``name`` is one.
    yield from (f"{base}.{alias.name}" for alias in node.names if f"{base}.{alias.name}" in known)


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """Per module of the package, the package's modules it imports."""
    files = {_module_name(path): path for path in sorted(package.rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            for name in _imported(node, module, is_package, set(files)):
                # A name that is no module of ours is an attribute: its module counts.
                while name not in files and "." in name:
                    name = name.rsplit(".", 1)[0]
                parents = name.split(".")
                # The packages a module is in are run before it, not because of it: a
                # package's __init__ may import its own modules.
                targets |= {".".join(parents[:n]) for n in range(1, len(parents))
                            if not module.startswith(".".join(parents[:n]) + ".")}
                targets.add(name)
        graph[module] = targets & set(files) - {module}
    return graph


def cycles(graph: Mapping[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan's algorithm), each
    sorted; a group is a set of modules each reachable from every other."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return sorted(found)


def _path(graph: Mapping[str, set[str]], group: list[str]) -> str:
    """One cycle through the group's first module, as ``a -> b -> a``."""
    members = set(group)
    start, seen, trail = group[0], {group[0]}, [group[0]]
    while True:
        nexts = sorted(graph[trail[-1]] & members)
        if start in nexts and len(trail) > 1:
            return " -> ".join([*trail, start])
        step = next((n for n in nexts if n not in seen), None)
        if step is None:  # no new module on this walk: close the loop where it is
            return " -> ".join([*trail, nexts[0]])
        seen.add(step)
        trail.append(step)


def test_the_graph_sees_every_kind_of_import() -> None:
    graph = import_graph()
    assert "hrcplan.errors" in graph["hrcplan.domain"]  # at the top of the module
    assert "hrcplan.scenario" in graph["hrcplan.domain"]  # in a function, and type-only


def test_cycles_are_found() -> None:
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycle() -> None:
    graph = import_graph()
    found = [_path(graph, group) for group in cycles(graph)]
    assert not found, "import cycles: " + "; ".join(found)


if __name__ == "__main__":
    graph = import_graph()
    for group in cycles(graph):
        print(f"{len(group)} modules: {_path(graph, group)}")
