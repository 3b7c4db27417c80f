"""A mimic dataset as a LeRobot dataset (format ``v2.1``, the one ``lerobot`` 0.3 reads).

Why written here and not through ``LeRobotDataset.create``: the only lerobot release that accepts
the pinned torch 2.13 on Python 3.11 is 0.3.2, and its dataset module imports torchvision, whose
wheels on the package index are CUDA builds that do not load next to the CPU torch (see
docs/export.md). The format is small and documented, so it is written with the libraries lerobot
itself uses for it (pyarrow parquet in the layout of Hugging Face ``datasets``, JSON and JSON
lines); tests load it back with ``datasets`` and, where it imports, with ``LeRobotDataset``.

One episode per kept demonstration, train demos first then val (``info.json`` ``splits`` gives
both as episode ranges). Frame i of a demonstration of T steps (i < T - 1):

- ``observation.state`` = ``x, y, z, qx, qy, qz, qw, release`` at step i (position relative to the
  motion start, metres; quaternion x, y, z, w; the release signal g, 0 held, 1 released);
- ``action`` = the same eight at step i + 1 (what a mimic policy predicts);
- ``observation.target`` = ``tx, ty, tz``, the target relative to the motion start (metres), the
  conditioning input;
- ``timestamp`` = i / fps with fps = the dataset's ``rate_hz`` (mimic's time signal ``t``).

The last step of a demonstration appears only as the last frame's action, so every value of the
dataset is in the export and no action is made up.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from mimic.dataset import Dataset, DemoInfo, load_dataset
from mimic.errors import DatasetError, InputError
from mimic.features import IDX, OUTPUTS, TARGET
from mimic.io_utils import atomic_dir, check_output_dir, json_text

CODEBASE_VERSION = "v2.1"
CHUNK_SIZE = 1000
DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
#: The one task of every episode (LeRobot datasets name each episode's task in words).
TASK = "throw the bottle onto the target"
STATE_NAMES = ["x", "y", "z", "qx", "qy", "qz", "qw", "release"]
TARGET_NAMES = ["tx", "ty", "tz"]
_STATE_COLS = [IDX[name] for name in OUTPUTS]
_SCALARS = {
    "timestamp": "float32",
    "frame_index": "int64",
    "episode_index": "int64",
    "index": "int64",
    "task_index": "int64",
}


@dataclass(frozen=True)
class LeRobotExport:
    """What :func:`export_lerobot` wrote: the folder, its fps and its size."""

    path: Path
    fps: int
    n_episodes: int
    n_frames: int
    splits: dict[str, str]


def lerobot_features() -> dict[str, dict[str, Any]]:
    """The ``features`` table of ``meta/info.json``: dtype, shape and element names."""
    vec = {"dtype": "float32"}
    features: dict[str, dict[str, Any]] = {
        "observation.state": {**vec, "shape": [8], "names": list(STATE_NAMES)},
        "observation.target": {**vec, "shape": [3], "names": list(TARGET_NAMES)},
        "action": {**vec, "shape": [8], "names": list(STATE_NAMES)},
    }
    for key, dtype in _SCALARS.items():
        features[key] = {"dtype": dtype, "shape": [1], "names": None}
    return features


def dataset_fps(ds: Dataset) -> int:
    """The dataset's rate as LeRobot's integer fps; a DatasetError for a fractional rate."""
    fps = round(ds.rate_hz)
    if abs(ds.rate_hz - fps) > 1e-9 or fps < 1:
        raise DatasetError(
            f"{ds.path}: rate_hz {ds.rate_hz} is not a whole number of frames per second, which "
            "a LeRobot dataset needs (re-run mimic preprocess with an integer [resample] rate_hz)"
        )
    return fps


def episode_columns(seq: np.ndarray, fps: int, episode: int, first_index: int) -> dict[str, Any]:
    """The frames of one demonstration ``seq`` [T, 12] as column arrays (see the module doc)."""
    if len(seq) < 2:
        raise DatasetError(f"a demonstration of {len(seq)} step(s) has no action to export")
    n = len(seq) - 1
    state = seq[:, _STATE_COLS].astype(np.float32)
    frame = np.arange(n, dtype=np.int64)
    return {
        "observation.state": state[:-1],
        "observation.target": seq[:-1, TARGET].astype(np.float32),
        "action": state[1:],
        "timestamp": (frame / fps).astype(np.float32),
        "frame_index": frame,
        "episode_index": np.full(n, episode, dtype=np.int64),
        "index": first_index + frame,
        "task_index": np.zeros(n, dtype=np.int64),
    }


def _hf_features(features: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """The features as Hugging Face ``datasets`` stores them in a parquet file's metadata."""
    out: dict[str, Any] = {}
    for key, ft in features.items():
        value = {"dtype": ft["dtype"], "_type": "Value"}
        out[key] = (
            value
            if ft["shape"] == [1]
            else {
                "feature": value,
                "length": ft["shape"][0],
                "_type": "Sequence",
            }
        )
    return out


def episode_table(columns: dict[str, Any], features: dict[str, dict[str, Any]]) -> pa.Table:
    """One episode's parquet table: a fixed-size list column per vector, as ``datasets`` does."""
    arrays = {}
    for key, ft in features.items():
        data = columns[key]
        if ft["shape"] == [1]:
            arrays[key] = pa.array(data, type=pa.from_numpy_dtype(np.dtype(ft["dtype"])))
        else:
            flat = pa.array(np.ascontiguousarray(data).reshape(-1))
            arrays[key] = pa.FixedSizeListArray.from_arrays(flat, ft["shape"][0])
    meta = {"info": {"features": _hf_features(features)}}
    return pa.table(arrays).replace_schema_metadata({"huggingface": json.dumps(meta)})


def feature_stats(data: np.ndarray) -> dict[str, list[float]]:
    """min, max, mean, std (population) and count over frames, per element, as LeRobot's stats."""
    values = np.asarray(data, dtype=np.float64).reshape(len(data), -1)
    return {
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "count": [len(values)],
    }


def _episode_order(ds: Dataset) -> list[DemoInfo]:
    """Kept demos, train then val, so each split is one range of episode indices."""
    return ds.kept("train") + [d for d in ds.kept("all") if d.split != "train"]


def _splits(demos: list[DemoInfo]) -> dict[str, str]:
    n_train = sum(d.split == "train" for d in demos)
    splits = {"train": f"0:{n_train}"}
    if n_train < len(demos):
        splits["val"] = f"{n_train}:{len(demos)}"
    return splits


def _jsonl(rows: list[dict[str, Any]]) -> str:
    return "".join(json.dumps(row) + "\n" for row in rows)


def _write_episodes(ds: Dataset, demos: list[DemoInfo], fps: int, root: Path) -> dict[str, Any]:
    """Write the parquet files; return the episode rows, their stats and all columns."""
    features = lerobot_features()
    episodes, stats_rows, every = [], [], []
    total = 0
    for ep, demo in enumerate(demos):
        try:
            cols = episode_columns(ds.sequence(demo.id), fps, ep, total)
        except DatasetError as exc:
            raise DatasetError(f"{ds.path}: demo {demo.id!r}: {exc}") from None
        path = root / DATA_PATH.format(episode_chunk=ep // CHUNK_SIZE, episode_index=ep)
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(episode_table(cols, features), path)
        n = len(cols["index"])
        episodes.append({"episode_index": ep, "tasks": [TASK], "length": n, "mimic_demo": demo.id})
        stats = {key: feature_stats(cols[key]) for key in features}
        stats_rows.append({"episode_index": ep, "stats": stats})
        every.append(cols)
        total += n
    return {"episodes": episodes, "stats": stats_rows, "columns": every, "frames": total}


def _info(ds: Dataset, fps: int, n_episodes: int, n_frames: int, splits: dict[str, str]) -> dict:
    return {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": "human_demonstrator",
        "total_episodes": n_episodes,
        "total_frames": n_frames,
        "total_tasks": 1,
        "total_videos": 0,
        "total_chunks": (n_episodes - 1) // CHUNK_SIZE + 1,
        "chunks_size": CHUNK_SIZE,
        "fps": fps,
        "splits": splits,
        "data_path": DATA_PATH,
        "video_path": None,
        "features": lerobot_features(),
        "mimic": {"dataset_id": ds.dataset_id, "source": str(ds.path)},
    }


def _is_lerobot_dir(path: Path) -> bool:
    """Whether ``path`` holds a LeRobot dataset written by mimic (so --overwrite may replace it)."""
    try:
        info = json.loads((path / "meta" / "info.json").read_text())
    except (OSError, ValueError):
        return False
    return isinstance(info, dict) and "mimic" in info and "codebase_version" in info


def export_lerobot(
    dataset_dir: str | os.PathLike[str], out: str | os.PathLike[str], *, overwrite: bool = False
) -> LeRobotExport:
    """Write the kept demonstrations of the mimic dataset at ``dataset_dir`` as a LeRobot dataset
    folder ``out`` (atomic: the whole folder appears at once or not at all)."""
    out = check_output_dir(
        out,
        own=_is_lerobot_dir,
        kind="a LeRobot dataset",
        overwrite=overwrite,
        inputs=[dataset_dir],
    )
    ds = load_dataset(dataset_dir)
    fps = dataset_fps(ds)
    demos = _episode_order(ds)
    if not demos:
        raise InputError(f"{ds.path}: no kept demonstrations to export")
    with atomic_dir(out) as root:
        written = _write_episodes(ds, demos, fps, root)
        splits = _splits(demos)
        meta = root / "meta"
        meta.mkdir()
        cat = {k: np.concatenate([c[k] for c in written["columns"]]) for k in lerobot_features()}
        stats = {key: feature_stats(values) for key, values in cat.items()}
        info = _info(ds, fps, len(demos), written["frames"], splits)
        (meta / "info.json").write_text(json_text(info))
        (meta / "stats.json").write_text(json_text(stats))
        (meta / "episodes.jsonl").write_text(_jsonl(written["episodes"]))
        (meta / "episodes_stats.jsonl").write_text(_jsonl(written["stats"]))
        (meta / "tasks.jsonl").write_text(_jsonl([{"task_index": 0, "task": TASK}]))
    return LeRobotExport(Path(out), fps, len(demos), written["frames"], splits)
