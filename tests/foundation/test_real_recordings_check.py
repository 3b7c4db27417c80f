"""The real-recording fixture (conftest.real_dir): when the folder is missing, a CI run
(``CI=true``) fails and a plain clone skips with a reason that says where the files are expected
and why. Checked end to end: a copy of conftest.py in a fresh tree without the folder, a test
that uses the fixture, and pytest run on it."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO

USES_FIXTURE = """
def test_reads_a_real_file(real_dir):
    assert real_dir.is_dir()
"""


def _run(tmp_path: Path, ci: str | None) -> subprocess.CompletedProcess[str]:
    tests = tmp_path / "clone" / "tests"  # no shared/real-recordings beside "clone"
    tests.mkdir(parents=True, exist_ok=True)
    shutil.copy(REPO / "tests" / "conftest.py", tests / "conftest.py")
    (tests / "test_uses_real.py").write_text(USES_FIXTURE)
    env = {k: v for k, v in os.environ.items() if k != "CI"}
    if ci is not None:
        env["CI"] = ci
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rsfE", "-p", "no:cacheprovider", str(tests)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tests.parent,
        timeout=300,
    )


def test_missing_recordings_skip_on_a_plain_clone(tmp_path: Path) -> None:
    res = _run(tmp_path, ci=None)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 skipped" in res.stdout
    expected = tmp_path / "shared" / "real-recordings"
    assert f"real recordings not found at {expected}" in res.stdout
    assert "may not be copied into the repository" in res.stdout  # the why


@pytest.mark.parametrize("ci", ["true", "1", "TRUE"])
def test_missing_recordings_fail_in_ci(tmp_path: Path, ci: str) -> None:
    res = _run(tmp_path, ci=ci)
    assert res.returncode == 1, res.stdout + res.stderr
    # the fixture fails, so pytest reports the test as an error in setup: the run fails
    assert "1 error" in res.stdout and "skipped" not in res.stdout
    assert "CI=true: a missing fixture folder fails the run" in res.stdout


def test_ci_false_is_a_plain_clone(tmp_path: Path) -> None:
    res = _run(tmp_path, ci="false")
    assert res.returncode == 0 and "1 skipped" in res.stdout, res.stdout + res.stderr


def test_the_folder_is_used_when_present(tmp_path: Path) -> None:
    (tmp_path / "shared" / "real-recordings").mkdir(parents=True)
    res = _run(tmp_path, ci="true")
    assert res.returncode == 0 and "1 passed" in res.stdout, res.stdout + res.stderr
