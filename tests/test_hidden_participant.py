"""The simulated participant is hidden from the system under test."""

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "exorun"
SYSTEM_UNDER_TEST = ("interpret", "frameworks", "bandit", "analysis")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def test_system_under_test_never_imports_the_simulator():
    for layer in SYSTEM_UNDER_TEST:
        for path in (PKG / layer).rglob("*.py"):
            leaked = {m for m in _imports(path) if m.startswith("exorun.participants")}
            assert not leaked, f"{path.relative_to(PKG)} imports {leaked}"
