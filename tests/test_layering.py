"""The layers of docs/design.md: dependencies point one way, down the list.

``servo`` (perception and control) never imports the simulator, so a vision
module cannot peek at ground truth; ``envs`` never imports ``experiments``.
Checked on every import statement, top-level or inside a function.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

FORBIDDEN = {
    "servo": {"mujoco", "dm_control", "envs", "experiments"},
    "envs": {"experiments"},
}


def imported_roots(path: Path) -> set[str]:
    """Top-level package names imported anywhere in one source file."""
    roots: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module.split(".")[0])
    return roots


def test_imported_roots_sees_nested_imports(tmp_path):
    source = tmp_path / "m.py"
    source.write_text("import os\ndef f():\n    from mujoco import viewer\n    import envs.sim\n")
    assert imported_roots(source) == {"os", "mujoco", "envs"}


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_only_what_it_may(layer):
    offenders = [
        f"{path.relative_to(ROOT)} imports {sorted(bad)}"
        for path in sorted((ROOT / layer).rglob("*.py"))
        if (bad := imported_roots(path) & FORBIDDEN[layer])
    ]
    assert not offenders, "layering broken (docs/design.md):\n" + "\n".join(offenders)
