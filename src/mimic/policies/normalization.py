"""Feature standardization, fitted on the training split and stored with the model (run.json).

Inputs: every network input column (the 12 features of paper Eq. 16, or 11 without the time
signal) is standardized, ``(f - mean) / std``, with mean and std over all steps of the training
demonstrations.

Pose outputs: the network predicts seven standardized pose values. With ``residual=True`` (the
default) they are the standardized step-to-step change of the pose, ``(p[i+1] - p[i] - mean) /
std``, and the next pose is the current pose plus the de-standardized change; with
``residual=False`` they are the standardized next pose itself (the paper's plain formulation).
The release output is a logit and is not standardized.

A standard deviation below a floor (a feature that is constant in the training data, e.g. a single
target) is replaced by 1 for inputs, so an unseen value is not blown up by a tiny divisor.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from mimic.errors import CheckpointError

#: Input standard deviations below this (metres, seconds, quaternion units) are treated as 1.
INPUT_STD_FLOOR = 1e-3
#: Output standard deviations below this are treated as 1 (only guards a constant output).
OUTPUT_STD_FLOOR = 1e-9

POSE = slice(1, 8)  # x, y, z, qx, qy, qz, qw within the 12 features


@dataclass
class Normalization:
    """Standardization of network inputs and pose outputs (see module docstring)."""

    time_signal: bool
    residual: bool
    in_mean: np.ndarray  # [F_in]
    in_std: np.ndarray  # [F_in]
    out_mean: np.ndarray  # [7]
    out_std: np.ndarray  # [7]

    @property
    def n_inputs(self) -> int:
        return len(self.in_mean)

    @classmethod
    def fit(
        cls, sequences: list[np.ndarray], *, time_signal: bool = True, residual: bool = True
    ) -> Normalization:
        """Fit on the training sequences (each [T_i, 12], T_i >= 2)."""
        if not sequences:
            raise ValueError("cannot fit a normalization on zero sequences")
        allf = np.concatenate([np.asarray(s, dtype=np.float64) for s in sequences])
        inputs = allf if time_signal else allf[:, 1:]
        if residual:
            out = np.concatenate([np.diff(s[:, POSE], axis=0) for s in sequences])
        else:
            out = np.concatenate([s[1:, POSE] for s in sequences])
        in_std = inputs.std(axis=0)
        out_std = out.std(axis=0)
        return cls(
            time_signal=time_signal,
            residual=residual,
            in_mean=inputs.mean(axis=0),
            in_std=np.where(in_std < INPUT_STD_FLOOR, 1.0, in_std),
            out_mean=out.mean(axis=0),
            out_std=np.where(out_std < OUTPUT_STD_FLOOR, 1.0, out_std),
        )

    # --- NumPy transforms used to build training data -----------------------------------------
    def inputs(self, features: np.ndarray) -> np.ndarray:
        """Standardized network inputs [..., F_in] from features [..., 12]."""
        f = features if self.time_signal else features[..., 1:]
        return (f - self.in_mean) / self.in_std

    def pose_targets(self, current: np.ndarray, following: np.ndarray) -> np.ndarray:
        """Standardized pose targets [..., 7] for the step ``current`` -> ``following``."""
        raw = following[..., POSE] - current[..., POSE] if self.residual else following[..., POSE]
        return (raw - self.out_mean) / self.out_std

    # --- storage ------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "time_signal": self.time_signal,
            "residual": self.residual,
            "input_columns": ["t", *_REST] if self.time_signal else list(_REST),
            "in_mean": self.in_mean.tolist(),
            "in_std": self.in_std.tolist(),
            "output_columns": ["x", "y", "z", "qx", "qy", "qz", "qw"],
            "out_mean": self.out_mean.tolist(),
            "out_std": self.out_std.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Normalization:
        """Inverse of ``to_dict``; CheckpointError when a field is missing or malformed."""
        try:
            norm = cls(
                time_signal=bool(d["time_signal"]),
                residual=bool(d["residual"]),
                in_mean=np.asarray(d["in_mean"], dtype=np.float64),
                in_std=np.asarray(d["in_std"], dtype=np.float64),
                out_mean=np.asarray(d["out_mean"], dtype=np.float64),
                out_std=np.asarray(d["out_std"], dtype=np.float64),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"normalization in run.json is malformed ({exc!r})") from None
        n_in = 12 if norm.time_signal else 11
        shapes_ok = norm.in_mean.shape == norm.in_std.shape == (n_in,) and (
            norm.out_mean.shape == norm.out_std.shape == (7,)
        )
        values = (norm.in_mean, norm.in_std, norm.out_mean, norm.out_std)
        if not shapes_ok or not all(np.isfinite(v).all() for v in values):
            raise CheckpointError("normalization in run.json has wrong sizes or non-finite values")
        if (norm.in_std <= 0).any() or (norm.out_std <= 0).any():
            raise CheckpointError("normalization in run.json has non-positive deviations")
        return norm

    def torch(self, device: torch.device | str = "cpu") -> TorchNormalization:
        """The same transform as float32 tensors on ``device``, for training and rollout."""

        def t(a: np.ndarray) -> torch.Tensor:
            return torch.as_tensor(a, dtype=torch.float32, device=device)

        return TorchNormalization(
            self.time_signal,
            self.residual,
            t(self.in_mean),
            t(self.in_std),
            t(self.out_mean),
            t(self.out_std),
        )


_REST = ("x", "y", "z", "qx", "qy", "qz", "qw", "g", "tx", "ty", "tz")


@dataclass
class TorchNormalization:
    """Tensor version of :class:`Normalization` (float32, on one device)."""

    time_signal: bool
    residual: bool
    in_mean: torch.Tensor
    in_std: torch.Tensor
    out_mean: torch.Tensor
    out_std: torch.Tensor

    def inputs(self, features: torch.Tensor) -> torch.Tensor:
        """Standardized network inputs [..., F_in] from features [..., 12]."""
        f = features if self.time_signal else features[..., 1:]
        return (f - self.in_mean) / self.in_std

    def decode_pose(self, current: torch.Tensor, pose_out: torch.Tensor) -> torch.Tensor:
        """Raw next pose [..., 7] (not yet renormalized) from the network's pose outputs."""
        raw = pose_out * self.out_std + self.out_mean
        return current[..., POSE] + raw if self.residual else raw
