"""Helpers shared by the evaluation tests (and others that need a small dataset or a results
table): a tiny synthetic dataset written with the real dataset writer, replaying policies with
known errors, and a hand-made sweep results table with known best values."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from mimic.dataset import Dataset, DemoInfo, load_dataset, write_dataset
from mimic.evaluation.evaluate import METRIC_KEYS
from mimic.features import POS, QUAT, G

PLANE_Z = 0.2  # world height of the target plane


def throw_sequence(n: int, release: int, vel: np.ndarray, target: np.ndarray) -> np.ndarray:
    """A constant-velocity throw of ``n`` steps that releases at ``release``."""
    seq = np.zeros((n, 12))
    t = np.arange(n) / 100.0
    seq[:, 0] = t
    seq[:, POS] = t[:, None] * vel
    seq[:, QUAT] = Rotation.from_euler("zy", np.c_[0.5 * t, 0.2 - t]).as_quat()
    seq[release:, G] = 1.0
    seq[:, 9:12] = target
    return seq


def tiny_dataset(path: Path, n_demos: int = 6, seed: int = 0, physics: bool = False) -> Dataset:
    """``n_demos`` short demos of different lengths (20-34 steps), two in the val split.

    ``physics``: each demo also has ``drag_k`` 0.1 + 0.02 i and ``object_offset``
    (0.02 i, 0, -0.06), as pre-processing writes them."""
    rng = np.random.default_rng(seed)
    demos, seqs = [], {}
    for i in range(n_demos):
        n = 20 + (7 * i) % 15
        vel = np.array([1.0 + 0.2 * i, 0.3 * rng.standard_normal(), 1.5 + 0.1 * i])
        target = np.array([1.5 + 0.1 * i, 0.2, -0.6])
        origin = [0.1 * i, 0.0, 1.0 + 0.02 * i]
        did = f"demo{i:02d}"
        seqs[did] = throw_sequence(n, n - 8, vel, target)
        demos.append(
            DemoInfo(
                id=did,
                source="synthetic",
                split="val" if i % 3 == 2 else "train",
                origin=origin,
                target=[origin[k] + target[k] for k in range(3)],
                start_time=float(i),
                release_time=float(i) + (n - 8) / 100,
                extra={"release_step": n - 8, "target_relative": target.tolist()},
            )
        )
        if physics:
            demos[-1].extra["drag_k"] = 0.1 + 0.02 * i
            demos[-1].extra["object_offset"] = [0.02 * i, 0.0, -0.06]
    config = {"target": {"plane_z": PLANE_Z}, "events": {"throw_axis": "x"}}
    write_dataset(path, demos, seqs, config)
    return load_dataset(path)


class ReplayPolicy:
    """Replays the demonstration whose target matches each initial vector, with a fixed offset
    added to the position; pads past the demo's end by repeating its last row. Records calls."""

    def __init__(self, dataset: Dataset, offset=(0.0, 0.0, 0.0), release: bool = True) -> None:
        self.seqs = dataset.sequences("all")
        self.offset = np.asarray(offset, dtype=float)
        self.release = release
        self.calls: list[tuple[int, int]] = []

    def rollout(self, initial: np.ndarray, steps: int) -> np.ndarray:
        self.calls.append((len(initial), steps))
        out = np.empty((len(initial), steps + 1, 12))
        for b, x0 in enumerate(initial):
            seq = next(s for s in self.seqs if np.allclose(s[0], x0))
            idx = np.minimum(np.arange(steps + 1), len(seq) - 1)
            traj = seq[idx].copy()
            traj[1:, POS] += self.offset
            if not self.release:
                traj[:, G] = 0.0
            out[b] = traj
        return out


def hand_table() -> pd.DataFrame:
    """A sweep results table made by hand, with known best runs per model and one failed run."""
    rows = []
    for i, (model, hidden, epochs) in enumerate(
        itertools.chain(
            itertools.product(["mlp"], [128, 256, 512], [20, 50]),
            itertools.product(["gru"], [128, 256], [300]),
        )
    ):
        row = {
            "run_id": f"r{i}",
            "group": model,
            "dataset": "compact",
            "dataset_id": "abc",
            "status": "ok",
            "error": "",
            "model": model,
            "hidden": hidden,
            "epochs": epochs,
            "lr": 1e-4 if model == "mlp" else 1e-3,
            "time_signal": True,
            "train_seconds": 1.0 + i,
        }
        for split in ("train", "val"):
            for key in METRIC_KEYS:
                row[f"{split}_{key}"] = 0.5
            row[f"{split}_cosine"] = 0.9 + 0.01 * i
            row[f"{split}_throw_error"] = 1.0 / (1 + i)
            # target miss ranks differently: best MLP r1, best GRU r6
            row[f"{split}_target_miss"] = 0.1 + 0.05 * abs(i - (1 if model == "mlp" else 6))
            row[f"{split}_release_rate"] = 1.0
        rows.append(row)
    df = pd.DataFrame(rows)
    # the best MLP by throw error is r5 (512, 50 epochs); make r4 never release on val
    df.loc[df.run_id == "r4", "val_throw_error"] = np.inf
    df.loc[df.run_id == "r4", "val_release_rate"] = 0.8
    df.loc[df.run_id == "r7", "train_release_rate"] = 0.9  # one of the two GRUs
    failed = {c: np.nan for c in df.columns}
    failed.update(run_id="bad", status="failed", error="boom", model="gru", hidden=512)
    return pd.concat([df, pd.DataFrame([failed])], ignore_index=True)
