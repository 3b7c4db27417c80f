"""What a file or folder given to a command is, when it is not what the command takes.

``what_is(path)`` recognises mimic's own file types (plan CSV, TRAJ.json, a throw's result.json,
metrics.json, the truth file, dataset, run, sweep and demo folders, the exports: a LeRobot
dataset folder, a rerun .rrd file) and recordings by their
extension, and names the command that writes each and the one that takes it. A command that
refuses an input appends this ("... is a plan CSV (written by `mimic rollout`): `mimic plan`
takes it"), so that swapped inputs are recognised instead of being reported as bad JSON.

It reads at most a few kilobytes of a file (never a whole recording) and never raises."""

from __future__ import annotations

import json
import os
from pathlib import Path

#: (what, written by, taken by) of each kind ``what_is`` recognises.
KINDS: dict[str, tuple[str, str, str]] = {
    "plan": ("a Cartesian plan CSV", "`mimic rollout`", "`mimic plan PLAN.csv`"),
    "traj": ("a joint trajectory (TRAJ.json)", "`mimic plan`", "`mimic sim-throw TRAJ.json`"),
    "result": ("a throw result (result.json)", "`mimic sim-throw --out`", "nothing (read it)"),
    "metrics": ("evaluation metrics (metrics.json)", "`mimic evaluate --out`", "nothing (read it)"),
    "truth": ("a simulated session's truth file", "`mimic simulate`", "the tests and benchmarks"),
    "dataset": (
        "a dataset folder",
        "`mimic preprocess`",
        "`mimic train DATASET`, `mimic evaluate --dataset`, `mimic place`",
    ),
    "run": (
        "a run folder (a trained policy)",
        "`mimic train`",
        "`mimic rollout RUN`, `mimic evaluate RUN`, `mimic plan --dataset RUN`",
    ),
    "sweep": ("a sweep folder", "`mimic sweep`", "`mimic report SWEEP`"),
    "demo": ("a demo folder", "`mimic demo`", "a browser (index.html)"),
    "recording": (
        "a recording",
        "a mocap system or `mimic simulate`",
        "`mimic inspect`, `mimic preprocess`",
    ),
    "config": ("a TOML config", "you", "`--config` of the command it is for"),
    "lerobot": (
        "a LeRobot dataset folder",
        "`mimic export --format lerobot`",
        "lerobot's LeRobotDataset (mimic takes the dataset folder it came from)",
    ),
    "rrd": ("a rerun recording (.rrd)", "`mimic view`", "the rerun viewer (`rerun FILE.rrd`)"),
}

_RECORDING_SUFFIXES = {".bag", ".mcap", ".db3", ".c3d", ".tsv"}
_FORMATS = {
    "mimic-joint-trajectory": "traj",
    "mimic-policy": "run",
    "mimic-dataset": "dataset",
    "mimic-truth": "truth",
}


def _head(path: Path, n: int = 4096) -> str:
    with open(path, "rb") as f:
        return f.read(n).decode("utf-8", errors="replace")


def kind_of(path: str | os.PathLike[str]) -> str | None:
    """The key of KINDS that ``path`` is, or None (unknown, unreadable or missing)."""
    p = Path(path)
    try:
        if p.is_dir():
            if (p / "dataset.json").is_file():
                return "dataset"
            if (p / "run.json").is_file():
                return "run"
            if (p / "results.parquet").is_file() or (p / "sweep.toml").is_file():
                return "sweep"
            if (p / "index.html").is_file() and (p / "sessions").is_dir():
                return "demo"
            if (p / "metadata.yaml").is_file():
                return "recording"
            if (p / "meta" / "info.json").is_file():
                return "lerobot"
            return None
        if not p.is_file():
            return None
        suffix = p.suffix.lower()
        if suffix in _RECORDING_SUFFIXES:
            return "recording"
        if suffix == ".toml":
            return "config"
        if suffix == ".rrd":
            return "rrd"
        head = _head(p)
        if suffix == ".csv" or head.startswith("time,"):
            first = head.splitlines()[0] if head else ""
            cols = [c.strip() for c in first.split(",")]
            if cols[:9] == ["time", "x", "y", "z", "qx", "qy", "qz", "qw", "release"]:
                return "plan"
            motive = first.lstrip("\ufeff").startswith("Format Version")
            return "recording" if motive or any(".position." in c for c in cols) else None
        if head.lstrip().startswith("{"):
            if p.stat().st_size > 64 * 1024 * 1024:
                return None
            data = json.loads(p.read_text(encoding="utf-8"))
            if not isinstance(data, dict):
                return None
            if data.get("format") in _FORMATS:
                return _FORMATS[str(data["format"])]
            if "outcome" in data and "released" in data:
                return "result"
            if "pearson" in data and "cosine" in data:
                return "metrics"
    except (OSError, ValueError, UnicodeDecodeError, RecursionError):
        return None
    return None


def what_is(path: str | os.PathLike[str], expected: str | None = None) -> str | None:
    """A clause saying what ``path`` is and which command takes it ("is a plan CSV (written by
    `mimic rollout`); `mimic plan PLAN.csv` takes it"), or None when it is not recognised or
    is the ``expected`` kind."""
    kind = kind_of(path)
    if kind is None or kind == expected:
        return None
    what, writer, taker = KINDS[kind]
    return f"this is {what}, written by {writer}; give it to {taker}"


def missing(path: str | os.PathLike[str], what: str) -> str | None:
    """For a path that does not exist: the message to give ("no such folder"), with the nearest
    existing parent, else None when it exists."""
    p = Path(path)
    if p.exists():
        return None
    parent = p.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return f"no such {what} (nothing at this path; {parent} exists)"
