"""Layers only look down: nothing in ``drivers/`` or ``estimation/`` imports ``daemon`` or ``web``.

Checked on the source (every import statement, at any depth, including
those inside functions and ``TYPE_CHECKING`` blocks), so an import that a
test run never executes still counts.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

LOWER = ("drivers", "estimation")
HIGHER = frozenset({"daemon", "web"})


def imported_packages(source: str) -> list[tuple[int, str]]:
    """``(line, dotted module)`` of every absolute import in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
    return found


def upward_imports(root: Path) -> list[str]:
    """``path:line: imports module`` for every import of a higher layer in the lower layers under ``root``."""
    problems = []
    for package in LOWER:
        for path in sorted((root / package).rglob("*.py")):
            for line, module in sorted(imported_packages(path.read_text(encoding="utf-8"))):
                if module.split(".")[0] in HIGHER:
                    problems.append(f"{path.relative_to(root)}:{line}: imports {module}")
    return problems


def test_drivers_and_estimation_never_import_daemon_or_web():
    assert upward_imports(REPO) == []


def test_the_check_sees_imports_in_every_form(tmp_path):
    (tmp_path / "drivers" / "deep").mkdir(parents=True)
    (tmp_path / "estimation").mkdir()
    (tmp_path / "drivers" / "deep" / "a.py").write_text("import os\nfrom daemon.errors import X\n")
    (tmp_path / "estimation" / "b.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import web.app\ndef f():\n    from . import sibling\n    import daemon\n")
    assert upward_imports(tmp_path) == [
        "drivers/deep/a.py:2: imports daemon.errors",
        "estimation/b.py:3: imports web.app",
        "estimation/b.py:6: imports daemon",
    ]
