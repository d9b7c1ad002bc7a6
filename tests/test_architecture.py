"""The package structure: imports run one way. Parsed from the source (every import, function-local ones too)."""

from __future__ import annotations

import ast
from pathlib import Path

import quadcrawl

SRC = Path(quadcrawl.__file__).parent

# Low to high. A part may import parts at its own level or below, never above.
LAYERS = [
    {"errors"},
    {"schema"},
    {"mathx"},
    {"config"},
    {"perception"},  # below the interface: Sensors carries a HeightMap
    {"interface"},
    {"robot"},
    {"estimation"},
    {"reflexes"},
    {"planning"},
    {"control"},
    {"controller"},
    {"sim"},
    {"experiments", "bench", "sweep"},
    {"report"},
    {"cli"},
    {"__init__"},
]
# the controller's layers must run on a robot: none of them may know the simulator
NO_SIM = {"control", "planning", "estimation", "reflexes", "robot", "mathx", "perception", "interface", "config"}


def _part(path: Path) -> str:
    """The part of quadcrawl a source file belongs to: its subpackage, or its module at the top level."""
    rel = path.relative_to(SRC)
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _imported_parts(path: Path) -> set[str]:
    """Parts of quadcrawl that ``path`` imports (absolute and relative imports, at any depth in the file)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = ["quadcrawl", *path.relative_to(SRC).parts[:-1]]
    out = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                mod = ".".join([*base, node.module] if node.module else base)
            else:
                mod = node.module or ""
            names = [mod] if mod != "quadcrawl" else [f"quadcrawl.{a.name}" for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "quadcrawl" and len(parts) > 1:
                out.add(parts[1])
    return out


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        part = _part(path)
        graph.setdefault(part, set()).update(p for p in _imported_parts(path) if p != part)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the graph (as a path that returns to its start), or None."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_every_part_has_a_layer() -> None:
    known = set().union(*LAYERS)
    assert set(_graph()) <= known, f"parts without a layer: {sorted(set(_graph()) - known)}"


def test_no_import_cycles_between_parts() -> None:
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_imports_run_down_the_layers() -> None:
    level = {part: i for i, layer in enumerate(LAYERS) for part in layer}
    upward = [
        f"{a} -> {b}" for a, deps in sorted(_graph().items()) for b in sorted(deps) if level.get(b, 0) > level.get(a, 0)
    ]
    assert not upward, "imports of a higher layer: " + ", ".join(upward)


def test_the_controller_layers_never_import_the_simulator() -> None:
    bad = [f"{a} -> sim" for a, deps in sorted(_graph().items()) if a in NO_SIM and "sim" in deps]
    assert not bad, ", ".join(bad)


def test_the_checker_sees_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_checker_reads_relative_and_local_imports(tmp_path: Path) -> None:
    global SRC
    saved = SRC
    try:
        SRC = tmp_path
        (tmp_path / "planning").mkdir()
        f = tmp_path / "planning" / "x.py"
        f.write_text("def g():\n    from ..sim import world\n    import quadcrawl.control.trunk\n")
        assert _imported_parts(f) == {"sim", "control"}
    finally:
        SRC = saved
