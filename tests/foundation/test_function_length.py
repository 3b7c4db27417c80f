"""Functions read as named steps (issue 24): none over ``MAX_LINES`` lines, counted with ast from
the source (decorators and docstrings included). The modules already split into steps are held
to it strictly; the whole package is expected to fail until issue 24 is done."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from tests.conftest import REPO

SRC = REPO / "src"
MAX_LINES = 100

#: modules whose long functions have been turned into orchestrations of named steps
DONE = (
    "mimic/preprocess/pipeline.py",
    "mimic/preprocess/stages.py",
    "mimic/preprocess/demo_events.py",
    "mimic/preprocess/demo_targets.py",
    "mimic/policies/training.py",
    "mimic/flight.py",
    "mimic/end_to_end/html_report.py",
)


def _long_functions(path: Path, root: Path = SRC) -> list[str]:
    """``path:line name (N lines)`` (path relative to ``root``) of every function or method
    over ``MAX_LINES`` lines, from its first decorator to its last line."""
    tree = ast.parse(path.read_text(), filename=str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno, *(d.lineno for d in node.decorator_list)])
            n = (node.end_lineno or node.lineno) - first + 1
            if n > MAX_LINES:
                out.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({n} lines)")
    return out


def test_the_counter_finds_a_long_function_and_only_it(tmp_path) -> None:
    body = "\n".join(f"        x{i} = {i}" for i in range(MAX_LINES - 1))
    src = tmp_path / "long.py"
    src.write_text(
        f"def short():\n    return 1\n\n\nclass A:\n    @staticmethod\n    def long():\n{body}\n"
    )
    assert _long_functions(src, tmp_path) == [f"long.py:7 long ({MAX_LINES + 1} lines)"]


@pytest.mark.parametrize("module", DONE)
def test_no_function_over_the_limit_in_the_split_modules(module: str) -> None:
    assert _long_functions(SRC / module) == []


def test_no_function_over_the_limit_anywhere() -> None:
    long = [f for p in sorted(SRC.joinpath("mimic").rglob("*.py")) for f in _long_functions(p)]
    assert long == []
