"""Helpers shared by the policy tests: a synthetic dataset of smooth throw-like demonstrations,
written with the real dataset writer."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.dataset import DemoInfo, write_dataset
from mimic.features import FEATURES, QUAT, G


def make_dataset(path, n_demos: int = 12, seed: int = 0, lengths=(30, 45)):
    """``n_demos`` synthetic throws (every fourth in the val split) of ``lengths`` steps, written
    as a dataset at ``path`` and loaded back."""
    rng = np.random.default_rng(seed)
    demos, seqs = [], {}
    for i in range(n_demos):
        target = np.array([2.0 + rng.uniform(-0.5, 0.5), rng.uniform(-0.8, 0.8), -0.5])
        seq = synthetic_throw(target, int(rng.integers(lengths[0], lengths[1])), rng)
        demo_id = f"synth:{i:03d}"
        split = "val" if i % 4 == 3 else "train"
        demos.append(
            DemoInfo(
                id=demo_id,
                source="synthetic",
                split=split,
                n_steps=len(seq),
                target=target.tolist(),
                origin=[0.0, 0.0, 1.0],
            )
        )
        seqs[demo_id] = seq
    return write_dataset(path, demos, seqs, {"target": {"plane_z": 0.5}})


def synthetic_throw(target: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """A smooth throw-like demonstration [n, 12] toward ``target`` (relative to the start)."""
    s = np.linspace(0.0, 1.0, n)
    ease = 3 * s**2 - 2 * s**3
    direction = target / np.linalg.norm(target)
    reach = 0.5 + 0.1 * rng.standard_normal()
    pos = (reach * ease)[:, None] * direction[None, :]
    pos[:, 2] += 0.3 * np.sin(np.pi * s)  # lift the arm along an arc
    axis = np.array([0.0, 1.0, 0.2]) / np.linalg.norm([0.0, 1.0, 0.2])
    start = Rotation.from_euler("xyz", [0.1, -0.2, 0.3] + 0.05 * rng.standard_normal(3))
    quat = (Rotation.from_rotvec((0.8 * ease)[:, None] * axis[None, :]) * start).as_quat()
    quat *= np.sign(quat[:, 3:4])  # one hemisphere (w > 0 for these small rotations)
    f = np.zeros((n, len(FEATURES)))
    f[:, 0] = np.arange(n) / 100.0
    f[:, 1:4] = pos
    f[:, QUAT] = quat
    f[:, G] = (s >= 0.6 + 0.05 * rng.standard_normal()).astype(float)
    f[:, 9:12] = target
    return f
