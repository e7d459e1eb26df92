"""The layers of docs/architecture.md, checked over the whole import graph of the package.

Every import counts: absolute and relative, at module level and inside functions (the lazy
imports that keep torch and mlflow off the start-up path). The simulated participant and its
world (`exorun.sim`) are hidden from the system under test: no module below the application
layer reaches them, directly or through any chain of imports. A second check imports every
such module in a fresh interpreter and looks at what was actually loaded, so an import built
at run time (importlib) cannot slip past the static graph either.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "exorun"

# Bottom to top, as in docs/architecture.md. A module may import its own layer (no cycles,
# below) and any layer under it, never one above.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("ground", ("exorun.types", "exorun.errors", "exorun.netloc", "exorun.safety", "exorun.settings")),
    ("protocol", ("exorun.protocol",)),
    ("components", ("exorun.perception", "exorun.interpret", "exorun.bandit", "exorun.hardware")),
    ("control and records", ("exorun.control", "exorun.records")),
    ("device, learning and tracking", ("exorun.device", "exorun.metrics", "exorun.frameworks", "exorun.tracking")),
    ("session", ("exorun.session",)),
    ("simulation", ("exorun.sim",)),
    ("reports", ("exorun.reports",)),
    ("application", ("exorun.app",)),
)
# Only the composition root and the other application modules may know the simulator.
MAY_IMPORT_SIM = ("exorun.app", "exorun.sim")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")[: -node.level]  # `from .` is the module's own package
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(path: Path) -> set[str]:
    """Every exorun module `path` imports, anywhere in it (`from a import b` counts `a.b` too,
    which is `a`'s submodule when one exists)."""
    module = module_name(path)
    if path.name == "__init__.py":
        module += ".__init__"  # so a relative import resolves against the package itself
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve(module, node)
            found.add(base)
            found.update(f"{base}.{a.name}" for a in node.names)
    return {m for m in found if m == "exorun" or m.startswith("exorun.")}


def graph() -> dict[str, set[str]]:
    modules = {module_name(p): p for p in PKG.rglob("*.py")}
    edges: dict[str, set[str]] = {}
    for name, path in modules.items():
        # Keep only names that are modules of the package (drop `exorun.x.SomeClass`).
        edges[name] = {m for m in imports_of(path) if m in modules and m != name}
    return edges


def layer_of(module: str) -> int:
    for rank, (_, prefixes) in enumerate(LAYERS):
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return rank
    raise AssertionError(f"{module} is on no layer of docs/architecture.md: add it there and to LAYERS")


def reachable(edges: dict[str, set[str]], start: str) -> dict[str, str]:
    """Every module reachable from `start`, each with the module that first imported it."""
    seen: dict[str, str] = {}
    todo = [start]
    while todo:
        here = todo.pop()
        for nxt in edges.get(here, ()):
            if nxt not in seen and nxt != start:
                seen[nxt] = here
                todo.append(nxt)
    return seen


def chain(seen: dict[str, str], start: str, end: str) -> str:
    path = [end]
    while path[-1] != start:
        path.append(seen[path[-1]])
    return " → ".join(reversed(path))


def system_under_test(edges: dict[str, set[str]]) -> list[str]:
    return sorted(m for m in edges if m != "exorun" and not m.startswith(MAY_IMPORT_SIM) and m != "exorun.__init__")


def test_the_graph_sees_function_level_and_relative_imports(tmp_path):
    """The checker itself: a lazy import inside a function and a relative import both count."""
    pkg = tmp_path / "exorun" / "demo"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from exorun.sim import world\n")
    (pkg / "b.py").write_text("from . import a\nfrom ..sim.world import SimWorld\n")
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        assert "exorun.sim.world" in imports_of(pkg / "a.py")
        assert {"exorun.demo.a", "exorun.sim.world"} <= imports_of(pkg / "b.py")
    finally:
        ROOT = saved


def test_every_module_is_on_a_layer():
    for module in graph():
        if module != "exorun":
            layer_of(module)


def test_no_import_runs_up_a_layer():
    edges = graph()
    upward = [
        f"{a} ({LAYERS[layer_of(a)][0]}) imports {b} ({LAYERS[layer_of(b)][0]})"
        for a, targets in edges.items()
        if a != "exorun"
        for b in targets
        if b != "exorun" and layer_of(b) > layer_of(a)
    ]
    assert not upward, "imports that run up a layer:\n" + "\n".join(sorted(upward))


def test_no_import_cycles():
    edges = graph()
    cycles = sorted(
        chain(seen, m, m2) + f" → {m}"
        for m in edges
        for seen in [reachable(edges, m)]
        for m2 in seen
        if m in edges.get(m2, ())
    )
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def test_the_system_under_test_never_reaches_the_simulator():
    """Interpreter, frameworks, bandit, perception, control, hardware, device, session, records,
    metrics, tracking and reports: not one chain of imports from any of them ends in exorun.sim."""
    edges = graph()
    sut = system_under_test(edges)
    assert "exorun.session.session" in sut and "exorun.device.exo" in sut  # the check covers them
    leaks = [
        chain(seen, m, s)
        for m in sut
        for seen in [reachable(edges, m)]
        for s in seen
        if s == "exorun.sim" or s.startswith("exorun.sim.")
    ]
    assert not leaks, "the system under test reaches the simulator:\n" + "\n".join(sorted(leaks)[:20])


@pytest.mark.slow
def test_importing_the_system_under_test_loads_no_simulator_module():
    """What Python actually loads, module by module in fresh interpreters (catches importlib)."""
    sut = [m for m in system_under_test(graph()) if not m.endswith("__init__")]
    probe = (
        "import importlib, json, sys\n"
        "out = {}\n"
        "for m in json.loads(sys.argv[1]):\n"
        "    before = set(sys.modules)\n"
        "    importlib.import_module(m)\n"
        "    out[m] = sorted(n for n in sys.modules if n.startswith('exorun.sim') and n not in before)\n"
        "    for n in [n for n in sys.modules if n.startswith('exorun')]:\n"
        "        del sys.modules[n]\n"
        "print(json.dumps(out))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", probe, json.dumps(sut)], capture_output=True, text=True, cwd=ROOT, check=True
    )
    loaded = {m: sims for m, sims in json.loads(result.stdout).items() if sims}
    assert len(json.loads(result.stdout)) == len(sut)
    assert not loaded, f"importing these loads the simulator: {loaded}"
