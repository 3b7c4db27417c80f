"""Faults a user meets by bad luck or by design (issue 21): crafted files that crash native
parsers, names that leave their folder, outputs replaced without asking, killed runs, a Ray
cluster that wants a token. Each test fails without its fix; see docs/errors.md."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import REPO, require_real_recordings
from tests.helpers.c3d_bytes import mutations

# --- native parsers cannot take the process down ------------------------------------------------

#: Reads each file given through mimic's C3D reader and prints one JSON line per file: "ok" and
#: the marker count, or the RecordingError's one line. Run as a subprocess, so that a parser
#: crash fails the test (a non-zero exit) instead of taking pytest down.
READ_ALL = """
import json, sys
from mimic.errors import RecordingError
from mimic.recording.c3d import read_c3d_markers
for path in sys.argv[1:]:
    try:
        m = read_c3d_markers(path)
        print(json.dumps({"path": path, "ok": True, "markers": len(m.labels)}))
    except RecordingError as exc:
        print(json.dumps({"path": path, "ok": False, "error": str(exc)}))
    sys.stdout.flush()
"""

FUZZ_SEED = 2121
FUZZ_PER_FILE = 24


def test_fuzzed_real_c3d_files_are_read_or_refused_in_one_line(tmp_path: Path) -> None:
    """Mutated copies of the real C3D files (header bytes, parameter bytes, cut copies; fixed
    seed): every one is read or refused with one RecordingError line; none kills the reader."""
    real = require_real_recordings()
    sources = sorted(real.glob("*.c3d"))
    assert sources, f"no C3D file in {real}"
    files = [p for src in sources for p in mutations(src, tmp_path, FUZZ_PER_FILE, FUZZ_SEED)]
    proc = subprocess.run(
        [sys.executable, "-c", READ_ALL, *map(str, files)],
        capture_output=True,
        text=True,
        timeout=600,
        env={"PYTHONPATH": str(REPO / "src"), "PATH": "/usr/bin:/bin"},
    )
    assert proc.returncode == 0, f"the reader died (exit {proc.returncode}):\n{proc.stderr[-3000:]}"
    results = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [r["path"] for r in results] == [str(p) for p in files]
    for r in results:
        if not r["ok"]:
            assert "\n" not in r["error"] and r["error"].isprintable(), r["error"]
            assert Path(r["path"]).name in r["error"]
    refused = [r for r in results if not r["ok"]]
    assert refused, "no mutation was refused: the fuzz does not reach the parser's checks"
    cut = [r for r in results if r["path"].endswith("-cut.c3d")]
    assert all(not r["ok"] for r in cut), [r for r in cut if r["ok"]]


def test_the_real_c3d_files_still_read(real_dir: Path) -> None:
    from mimic.recording.c3d import read_c3d_markers

    for path in sorted(real_dir.glob("*.c3d")):
        m = read_c3d_markers(path)
        assert m.positions.shape[1] == len(m.labels) > 0 and m.rate > 0


# --- outputs stay in their folder, and are replaced only when asked --------------------------


def _cli(*argv: str):
    from typer.testing import CliRunner

    from mimic.cli import app

    return CliRunner().invoke(app, list(argv))


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_report_out_refuses_an_existing_report_unless_overwrite(tmp_path: Path) -> None:
    from tests.helpers.evaluation import hand_table

    table = tmp_path / "results.csv"
    hand_table().to_csv(table, index=False)
    out = tmp_path / "rep"
    first = _cli("report", str(table), "--out", str(out))
    assert first.exit_code == 0, first.output
    before = _snapshot(out)
    again = _cli("report", str(table), "--out", str(out), "--metric", "throw_error")
    assert again.exit_code == 1
    assert "already exists (use --overwrite" in again.stderr, again.stderr
    assert _snapshot(out) == before
    forced = _cli("report", str(table), "--out", str(out), "--overwrite")
    assert forced.exit_code == 0, forced.output
    # a folder of the user's is never a report
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "index.html").write_text("<html>my page</html>")
    refused = _cli("report", str(table), "--out", str(mine), "--overwrite")
    assert refused.exit_code == 1 and "is not a mimic report" in refused.stderr
    assert (mine / "index.html").read_text() == "<html>my page</html>"
    # the default folder beside the table is the report's own: replaced without asking
    for _ in range(2):
        res = _cli("report", str(table))
        assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


# --- kills ----------------------------------------------------------------------------------

KILL_SPEC = """
name = "kill"

[datasets.tiny]
path = "ds"

[[groups]]
name = "mlp"
settings = { model = "mlp", epochs = 20000, val_every = 1000 }
grid = { seed = [0, 1, 2, 3] }
"""


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids |= {int(c) for c in (task / "children").read_text().split()}
        except OSError:
            pass
    return kids


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_sweep_workers_die_with_their_sweep(tmp_path: Path, sig: signal.Signals) -> None:
    """SIGKILL / SIGTERM of `mimic sweep --workers 2` ends its workers too (they used to finish
    the queue and sit idle at ~520 MB each)."""
    import time

    from tests.helpers.evaluation import tiny_dataset

    tiny_dataset(tmp_path / "ds")
    spec = tmp_path / "spec.toml"
    spec.write_text(KILL_SPEC)
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    proc = subprocess.Popen(
        [sys.executable, "-m", "mimic.cli", "sweep", str(spec), "--out", str(tmp_path / "o"),
         "--workers", "2"],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            workers = {
                k for k in _children(proc.pid) if "spawn_main" in _cmdline(k)
            }  # the pool's workers, not the resource tracker
            time.sleep(0.2)
        assert len(workers) == 2, f"no two workers came up: {workers}"
        time.sleep(1.0)  # let them take a task
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 15
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not [w for w in workers if _alive(w)], "workers outlived their sweep"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for w in workers:  # ours: never leave them running if the test failed
            with contextlib.suppress(ProcessLookupError):
                os.kill(w, signal.SIGKILL)


TERM_SPEC = """
name = "term"

[datasets.tiny]
path = "ds"

[[groups]]
name = "slow"
settings = { model = "mlp", epochs = 20000, val_every = 1000 }

[[groups]]
name = "fast"
settings = { model = "mlp", epochs = 1 }
grid = { seed = [0, 1] }
"""


def test_sigterm_of_a_sweep_still_writes_the_results_of_its_finished_runs(tmp_path: Path) -> None:
    """`kill` of `mimic sweep` (SIGTERM) ends it as Ctrl-C does: the runs that finished are in
    results.csv, the message says how many are complete, the exit is 1, no traceback."""
    import time

    import pandas as pd

    from tests.helpers.evaluation import tiny_dataset

    tiny_dataset(tmp_path / "ds")
    spec = tmp_path / "spec.toml"
    spec.write_text(TERM_SPEC)
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "mimic.cli", "sweep", str(spec), "--out", str(out),
         "--workers", "2"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:  # the slow run takes one worker, the two fast ones finish on the other
        deadline = time.monotonic() + 180
        while len(list(out.glob("runs/*/result.json"))) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 1, err
    assert "Traceback" not in err and "sweep interrupted with 2 of 3 runs complete" in err, err
    table = pd.read_csv(out / "results.csv")
    assert sorted(table["group"]) == ["fast", "fast"], table


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_temporary_folders_of_a_killed_run_are_cleaned_by_the_next(tmp_path: Path) -> None:
    """A run killed while writing leaves its hidden temporary output beside the target; the
    next write of that target removes it (and only those of dead processes of this host)."""
    from mimic.io_utils import atomic_dir, temp_prefix, write_text_atomic

    target = tmp_path / "run"
    dead, live = _dead_pid(), os.getpid()
    stale_dir = tmp_path / f"{temp_prefix(target).replace(f'~{live}~', f'~{dead}~')}abc"
    stale_dir.mkdir()
    (stale_dir / "weights.safetensors").write_bytes(b"half")
    stale_file = tmp_path / f"{temp_prefix(tmp_path / 'x.json').replace(f'~{live}~', f'~{dead}~')}q"
    stale_file.write_text("{")
    ours = tmp_path / f"{temp_prefix(target)}busy"  # a live process's: left alone
    ours.mkdir()
    other_host = tmp_path / f".run.~elsewhere~{dead}~abc"  # another node's: left alone
    other_host.mkdir()
    with atomic_dir(target) as tmp:
        (tmp / "run.json").write_text("{}")
    write_text_atomic(tmp_path / "x.json", "{}")
    assert not stale_dir.exists() and not stale_file.exists()
    assert ours.exists() and other_host.exists()
    # a kill between the two renames of the older scheme: the old folder comes back
    target2 = tmp_path / "ds"
    old = tmp_path / ".ds.old"
    old.mkdir()
    (old / "dataset.json").write_text("{}")
    from mimic.io_utils import clean_stale_temps

    clean_stale_temps(target2)
    assert (target2 / "dataset.json").is_file() and not old.exists()


def test_a_folder_is_replaced_in_one_step(tmp_path: Path) -> None:
    """Replacing a folder never leaves its name missing: the new one takes its place by one
    exchange, and the old one is gone afterwards."""
    from mimic.io_utils import atomic_dir, exchange

    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "f").write_text("a")
    if not exchange(a, b):
        pytest.skip("no renameat2(RENAME_EXCHANGE) here")
    assert (b / "f").read_text() == "a" and not (a / "f").exists()
    target = tmp_path / "out"
    target.mkdir()
    (target / "old").write_text("1")
    with atomic_dir(target) as tmp:
        (tmp / "new").write_text("2")
    assert sorted(p.name for p in target.iterdir()) == ["new"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "b", "out"]


def test_a_killed_preprocess_leaves_its_figures_folder_to_the_next_run(tmp_path: Path) -> None:
    """SIGKILL while the figures are drawn leaves the hidden figures folder beside the dataset;
    the next preprocess of that dataset removes it, and writes the dataset."""
    import time

    from mimic.mocap_sim import simulate_to_file

    src = tmp_path / "s.bag"
    simulate_to_file(src, 12, seed=0)
    argv = [sys.executable, "-m", "mimic.cli", "preprocess", str(src), "--out", "ds"]
    env = {**os.environ, "PYTHONPATH": str(REPO / "src"), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    figures: list[Path] = []
    while not figures and proc.poll() is None and time.monotonic() < deadline:
        figures = [p for p in tmp_path.glob(".ds.*figures*") if any(p.glob("*.png"))]
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert figures, "the preprocess ended before it drew a figure"
    assert figures[0].is_dir() and not (tmp_path / "ds").exists()
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "ds" / "dataset.json").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds", "s.bag", "s.bag.truth.json"]


def test_force_and_overwrite_replace_a_damaged_output_of_their_own(tmp_path: Path) -> None:
    """A cut C3D (with its truth file) that `inspect` cannot read, a dataset whose dataset.json
    was cut short, a run whose run.json was: `--force` / `--overwrite` replace each, and the
    result reads; a user's folder with a foreign dataset.json is still refused."""
    from mimic.mocap_sim import simulate_to_file

    rec = tmp_path / "t.c3d"
    simulate_to_file(rec, 2, seed=0, fmt="c3d")
    rec.write_bytes(rec.read_bytes()[: rec.stat().st_size // 5])
    assert _cli("inspect", str(rec)).exit_code == 1
    res = _cli("simulate", str(rec), "--format", "c3d", "--demos", "2", "--force")
    assert res.exit_code == 0, res.output
    assert _cli("inspect", str(rec)).exit_code == 0
    bag = tmp_path / "s.bag"
    simulate_to_file(bag, 6, seed=0)
    ds = tmp_path / "ds"
    assert _cli("preprocess", str(bag), "--out", str(ds), "--no-figures").exit_code == 0
    meta = (ds / "dataset.json").read_bytes()
    (ds / "dataset.json").write_bytes(meta[:300])
    (ds / "steps.parquet").unlink()
    res = _cli("preprocess", str(bag), "--out", str(ds), "--no-figures", "--overwrite")
    assert res.exit_code == 0, res.output
    assert json.loads((ds / "dataset.json").read_text())["format"] == "mimic-dataset"
    run = tmp_path / "run"
    train = ["train", str(ds), "--model", "gru", "--hidden", "8", "--epochs", "1"]
    assert _cli(*train, "--out", str(run)).exit_code == 0
    (run / "run.json").write_text((run / "run.json").read_text()[:200])
    res = _cli(*train, "--out", str(run), "--overwrite")
    assert res.exit_code == 0, res.output
    assert json.loads((run / "run.json").read_text())["format"] == "mimic-policy"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "dataset.json").write_text('{"format": "my-own", "years": 3}')
    res = _cli("preprocess", str(bag), "--out", str(mine), "--overwrite")
    assert res.exit_code == 1 and "is not a mimic dataset" in res.stderr
    assert (mine / "dataset.json").read_text() == '{"format": "my-own", "years": 3}'


# --- a full disk ----------------------------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path: Path):
    """A folder on a 1 MiB tmpfs (root can mount one; elsewhere the test is skipped)."""
    import shutil

    mnt = tmp_path / "disk"
    mnt.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("a small tmpfs needs root (mount)")
    made = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m,mode=0755", "tmpfs", str(mnt)],
        capture_output=True,
        text=True,
    )
    if made.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {made.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(disk: Path, leave: int) -> None:
    """Fill ``disk`` up to ``leave`` free bytes."""
    free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
    with (disk / "filler").open("ab") as fh:
        fh.write(b"\0" * max(free - leave, 0))


def _one_error_line(res, names: str) -> None:
    assert res.exception is None or isinstance(res.exception, SystemExit), res.exception
    assert res.exit_code == 1, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip() and "━" not in ln]  # no bars
    assert len(lines) == 1 and lines[0].startswith("error:"), res.stderr
    assert names in lines[0] and "cannot write" in lines[0], lines[0]


def test_a_full_disk_is_one_error_line_and_no_partial_file(
    small_disk: Path, tmp_path: Path
) -> None:
    """Every writing command on a full disk: one error line naming its output, no traceback,
    no partial file in place, and an output that was there before is still there, intact."""
    from mimic.mocap_sim import simulate_to_file

    # earlier outputs on the disk: a small recording with its truth file
    simulate_to_file(small_disk / "old.c3d", 2, seed=0, fmt="c3d")
    before = {p.name: p.read_bytes() for p in small_disk.iterdir()}
    src = tmp_path / "s.bag"
    simulate_to_file(src, 8, seed=0)
    _fill(small_disk, 64 << 10)
    for name, fmt in [("old.c3d", "c3d"), ("s.bag", "ros1"), ("s.csv", "motive-csv"),
                      ("s2", "ros2")]:  # fmt: skip
        res = _cli("simulate", str(small_disk / name), "--format", fmt, "--demos", "8", "--force")
        _one_error_line(res, name)
    for figures in (["--no-figures"], []):  # a figure on a full disk names the dataset too
        res = _cli("preprocess", str(src), "--out", str(small_disk / "ds"), *figures)
        _one_error_line(res, str(small_disk / "ds"))
    from tests.helpers.evaluation import tiny_dataset

    tiny_dataset(tmp_path / "ds")
    res = _cli("train", str(tmp_path / "ds"), "--epochs", "1", "--hidden", "512",
               "--model", "mlp", "--out", str(small_disk / "run"))  # fmt: skip
    _one_error_line(res, str(small_disk / "run"))
    left = {p.name: p.read_bytes() for p in small_disk.iterdir() if p.name != "filler"}
    assert left == before, f"{sorted(set(left) ^ set(before))} appeared, vanished or changed"


def test_two_writers_of_one_folder_both_finish(tmp_path: Path) -> None:
    """Two runs writing the same output folder at once (two `mimic train --out RUN`): both
    finish without an error, the folder is one of theirs, whole, and nothing is left beside it."""
    import threading

    from mimic.io_utils import atomic_dir

    target = tmp_path / "run"
    target.mkdir()
    (target / "run.json").write_text("old")
    barrier = threading.Barrier(2)
    errors: list[BaseException] = []

    def write(tag: str) -> None:
        try:
            with atomic_dir(target) as tmp:
                (tmp / "run.json").write_text(tag)
                (tmp / "weights.safetensors").write_text(tag)
                barrier.wait(timeout=30)  # both rename at the same moment
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    for _ in range(20):
        threads = [threading.Thread(target=write, args=(t,)) for t in ("a", "b")]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors, errors
        tags = {(target / n).read_text() for n in ("run.json", "weights.safetensors")}
        assert len(tags) == 1 and tags <= {"a", "b"}
        assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


# --- terminal hygiene -----------------------------------------------------------------------


def test_names_from_files_reach_the_terminal_escaped(tmp_path: Path) -> None:
    """A body named with an escape sequence (a terminal title, a colour) and rich markup is
    printed escaped by `mimic inspect`, never as raw control bytes."""
    import io

    from rich.console import Console

    from mimic.mocap_sim import simulate_to_file
    from mimic.recording.inspect import print_summary, summarize_recording

    take = tmp_path / "take.csv"
    simulate_to_file(take, 2, seed=0, fmt="motive-csv")
    evil = "Trash\x1b]0;pwned\x07\x1b[31m[bold]Pickup"
    take.write_text(take.read_text().replace("TrashPickup", evil))
    res = _cli("inspect", str(take))  # the command itself, on a narrow console
    assert res.exit_code == 0, res.output
    assert "\x1b" not in res.output and "\x07" not in res.output and "pwned" in res.output
    out = io.StringIO()
    print_summary(summarize_recording(take), Console(file=out, width=300, force_terminal=True))
    text = out.getvalue()
    assert "Trash\\x1b]0;pwned\\x07\\x1b[31m[bold]Pickup" in text  # escaped, markup literal
    assert "[motive-csv]" in text  # the format in the title is no markup tag either
    assert "\x07" not in text and "pwned\x07" not in text


# --- a Ray cluster that wants a token -------------------------------------------------------


@pytest.mark.parametrize("content", [None, ""])
def test_a_ray_token_file_that_cannot_be_read_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, content: str | None
) -> None:
    """RAY_AUTH_TOKEN_PATH naming a missing or empty file: one line naming it, before Ray is
    called (Ray itself aborts the process on such a file). The two-node cluster in
    tests/evaluation/test_ray_cluster.py checks a cluster that refuses a client without the
    token."""
    pytest.importorskip("ray")
    from tests.helpers.evaluation import tiny_dataset

    tiny_dataset(tmp_path / "ds")
    spec = tmp_path / "spec.toml"
    spec.write_text(KILL_SPEC.replace("epochs = 20000", "epochs = 1"))
    token = tmp_path / "token"
    if content is not None:
        token.write_text(content)
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    res = _cli("sweep", str(spec), "--out", str(tmp_path / "o"), "--backend", "ray",
               "--address", "127.0.0.1:9")  # fmt: skip
    assert res.exit_code == 1, res.output
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and f"RAY_AUTH_TOKEN_PATH={token}" in lines[0], res.stderr
    assert ("empty" if content == "" else "cannot read") in lines[0]
