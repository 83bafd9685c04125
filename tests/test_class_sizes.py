"""No class in ``daemon/`` grows past ~250 lines: a class that long has more than one job (issue 12).

Checked on the source, so a class no test instantiates still counts.
"""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

MAX_CLASS_LINES = 250


def long_classes(root: Path, limit: int = MAX_CLASS_LINES) -> list[str]:
    """``path:line: Class is N lines`` for every class of more than ``limit`` lines (its whole body, docstring included)."""
    found = []
    for path in sorted((root / "daemon").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef):
                length = (node.end_lineno or node.lineno) - node.lineno + 1
                if length > limit:
                    found.append(f"{path.relative_to(root)}:{node.lineno}: {node.name} is {length} lines")
    return found


def test_no_class_in_daemon_is_over_250_lines():
    assert long_classes(REPO) == []


def test_the_check_counts_a_class_to_its_last_line(tmp_path):
    (tmp_path / "daemon" / "deep").mkdir(parents=True)
    body = "".join(f"    x{i} = {i}\n" for i in range(11))
    (tmp_path / "daemon" / "deep" / "a.py").write_text(f"class Short:\n    pass\n\n\nclass Long:\n{body}")
    assert long_classes(tmp_path, limit=11) == ["daemon/deep/a.py:5: Long is 12 lines"]
