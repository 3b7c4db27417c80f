"""The test tree mirrors the package: every test module sits in ``tests/<package>/`` named after
the ``mimic`` subpackage it tests (or ``foundation`` for the top-level modules, ``docs`` for the
documentation, ``helpers`` for shared helper modules); every folder is a Python package, so two
folders may hold test files of the same name (``tests/cli/bad_inputs/test_demo.py`` beside
``tests/end_to_end/test_demo.py``); and no test module imports another test module: shared code
lives in ``tests/helpers``, fixtures in conftest.py files (``REPO`` in tests/conftest.py)."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import REPO

TESTS = REPO / "tests"
#: Folders of tests/ that are not a subpackage of mimic, and why they exist.
NOT_A_SUBPACKAGE = {
    "foundation": "the top-level modules (config, errors, io_utils, terminal, layers, ...)",
    "docs": "README.md and docs/",
    "helpers": "helper modules shared by tests of several folders",
    "data": "fixture files, no Python",
}


def python_folders() -> list[Path]:
    """Every folder under tests/ (tests/ included) that holds a Python file."""
    return sorted({p.parent for p in TESTS.rglob("*.py") if "__pycache__" not in p.parts})


def test_no_test_module_at_the_top() -> None:
    flat = sorted(p.name for p in TESTS.glob("test_*.py"))
    assert not flat, f"move these into tests/<package>/: {flat}"


def test_top_folders_are_named_after_the_package() -> None:
    subpackages = {
        p.name for p in (REPO / "src" / "mimic").iterdir() if (p / "__init__.py").is_file()
    }
    folders = {p.name for p in TESTS.iterdir() if p.is_dir() and p.name != "__pycache__"}
    stray = folders - subpackages - set(NOT_A_SUBPACKAGE)
    assert not stray, f"tests/ folders named after no mimic subpackage: {sorted(stray)}"


def test_every_test_folder_is_a_package() -> None:
    missing = [
        str(d.relative_to(REPO)) for d in python_folders() if not (d / "__init__.py").is_file()
    ]
    assert not missing, (
        f"folders without __init__.py (same-named test files would clash): {missing}"
    )


def imported_modules(path: Path) -> list[str]:
    """The modules ``path`` imports (``from X import`` and ``import X``, at any depth)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
        elif isinstance(node, ast.Import):
            names += [a.name for a in node.names]
    return names


def test_no_test_module_imports_another() -> None:
    bad = {
        str(p.relative_to(REPO)): m
        for p in sorted(TESTS.rglob("*.py"))
        if (m := [n for n in imported_modules(p) if n.split(".")[-1].startswith("test_")])
    }
    assert not bad, f"import helpers from tests.helpers or use fixtures instead: {bad}"
