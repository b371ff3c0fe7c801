"""The packages import top-down, rodload_cli -> scenarios -> sim -> rodload, without circles.

Read from the sources (every import statement, those inside functions too), so a circle that
only a lazy import closes is found as well.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("rodload", "sim", "scenarios", "rodload_cli")  # each may import those before it


def module_names() -> dict[str, Path]:
    names = {}
    for package in LAYERS:
        for path in (ROOT / package).rglob("*.py"):
            parts = path.relative_to(ROOT).with_suffix("").parts
            names[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return names


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of the four packages it imports (`from p import m` -> p.m)."""
    names = module_names()
    graph = {}
    for name, path in names.items():
        package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                found = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(package[: len(package) - node.level + 1]
                                    + ([base] if base else []))
                found = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in names else base
                         for alias in node.names]
            else:
                continue
            for target in found:
                while target not in names and "." in target:
                    target = target.rsplit(".", 1)[0]
                if target in names and target != name:
                    targets.add(target)
        graph[name] = targets
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_the_packages():
    graph = import_graph()
    assert {"rodload", "sim._solve", "scenarios._report", "rodload_cli.study"} <= set(graph)
    assert "sim._equilibrium" in graph["sim._solve"]
    assert "scenarios" in graph["rodload_cli.study"]


def test_no_import_circles():
    assert cycles(import_graph()) == []


def test_packages_import_only_lower_layers():
    rank = {package: i for i, package in enumerate(LAYERS)}
    upward = [(a, b) for a, targets in import_graph().items() for b in sorted(targets)
              if rank[b.split(".")[0]] > rank[a.split(".")[0]]]
    assert upward == []


def test_the_cli_uses_public_names_of_scenarios():
    private = [(a, b) for a, targets in import_graph().items() if a.startswith("rodload_cli")
               for b in sorted(targets) if b.startswith("scenarios.")]
    assert private == []


def test_cycles_finds_a_circle_closed_by_any_edge():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []
