"""Training tensors built from a dataset's demonstrations.

* Transitions (feed-forward models): every pair of consecutive steps ``(f[i], f[i+1])`` of every
  demonstration, to be shuffled.
* Sequences (recurrent models): every demonstration as one sequence of inputs ``f[0..T-2]`` and
  targets ``f[1..T-1]``, zero-padded to the longest one with a mask that marks the real steps, so
  demonstrations of any length are all used (none is cut or dropped).

Targets are the standardized pose values of ``normalization`` and the next release signal g (0/1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import torch

from mimic.features import G
from mimic.policies.normalization import Normalization


@dataclass
class ThrowTargets:
    """Per-sample release data of a training tensor set (``Batchable.throw``).

    Sequences: one row per demonstration, ``step`` the output index r-1 whose prediction is the
    release step r. Transitions: one row per transition, ``valid`` marks the transitions into a
    release step (``step`` unused). ``base`` is the raw feature vector [N, 12] of step r-1,
    ``plane`` the target plane height and ``target`` the target (relative to motion start),
    ``valid`` False where a demonstration has no usable release step (none, or the first).
    """

    base: torch.Tensor
    plane: torch.Tensor
    target: torch.Tensor
    step: torch.Tensor
    valid: torch.Tensor
    drag_k: float
    offset: torch.Tensor
    gravity: float

    def take(self, idx: torch.Tensor) -> ThrowTargets:
        """The rows ``idx``."""
        return replace(
            self,
            base=self.base[idx],
            plane=self.plane[idx],
            target=self.target[idx],
            step=self.step[idx],
            valid=self.valid[idx],
        )

    def to(self, device: torch.device | str) -> ThrowTargets:
        return replace(
            self,
            base=self.base.to(device),
            plane=self.plane.to(device),
            target=self.target.to(device),
            step=self.step.to(device),
            valid=self.valid.to(device),
            offset=self.offset.to(device),
        )

    def input_mask(self, lead: Sequence[int]) -> torch.Tensor:
        """1.0 at the inputs the term predicts the release step from, else 0 (shape ``lead``:
        [N] transitions, [B, T] sequences)."""
        mask = torch.zeros(tuple(lead), dtype=torch.float32, device=self.valid.device)
        if len(lead) == 1:
            return mask.masked_fill(self.valid, 1.0)
        rows = torch.nonzero(self.valid).flatten()
        mask[rows, self.step[rows]] = 1.0
        return mask


@dataclass
class Batchable:
    """Inputs, pose targets, release targets and mask; first axis indexes samples.

    For transitions the shapes are ``[N, F]``, ``[N, 7]``, ``[N]``, ``[N]``; for sequences
    ``[B, T, F]``, ``[B, T, 7]``, ``[B, T]``, ``[B, T]`` with ``lengths`` ``[B]``. ``throw``: the
    release data of the physics loss (one row per sample), None when the term is off.
    """

    inputs: torch.Tensor
    pose: torch.Tensor
    release: torch.Tensor
    mask: torch.Tensor
    lengths: torch.Tensor | None = None
    throw: ThrowTargets | None = None

    def __len__(self) -> int:
        return int(self.inputs.shape[0])

    def to(self, device: torch.device | str) -> Batchable:
        lengths = None if self.lengths is None else self.lengths.to(device)
        throw = None if self.throw is None else self.throw.to(device)
        return Batchable(
            self.inputs.to(device),
            self.pose.to(device),
            self.release.to(device),
            self.mask.to(device),
            lengths,
            throw,
        )

    def take(self, idx: torch.Tensor) -> Batchable:
        """Samples ``idx``; sequences are trimmed to the longest one taken (less padding)."""
        throw = None if self.throw is None else self.throw.take(idx)
        if self.lengths is None:
            return Batchable(
                self.inputs[idx], self.pose[idx], self.release[idx], self.mask[idx], None, throw
            )
        lengths = self.lengths[idx]
        t = int(lengths.max())
        return Batchable(
            self.inputs[idx, :t],
            self.pose[idx, :t],
            self.release[idx, :t],
            self.mask[idx, :t],
            lengths,
            throw,
        )


def _f32(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))


def transitions(sequences: list[np.ndarray], norm: Normalization) -> Batchable:
    """All consecutive-step pairs of ``sequences`` (each [T_i, 12]) as flat tensors."""
    cur = np.concatenate([s[:-1] for s in sequences])
    nxt = np.concatenate([s[1:] for s in sequences])
    return Batchable(
        inputs=_f32(norm.inputs(cur)),
        pose=_f32(norm.pose_targets(cur, nxt)),
        release=_f32(nxt[:, G]),
        mask=torch.ones(len(cur), dtype=torch.float32),
    )


def padded_sequences(sequences: list[np.ndarray], norm: Normalization) -> Batchable:
    """Every demonstration as one padded sequence with a mask of its real steps."""
    lengths = np.array([len(s) - 1 for s in sequences], dtype=np.int64)
    b, t = len(sequences), int(lengths.max())
    x = np.zeros((b, t, norm.n_inputs))
    yp = np.zeros((b, t, 7))
    yg = np.zeros((b, t))
    mask = np.zeros((b, t))
    for i, s in enumerate(sequences):
        n = lengths[i]
        x[i, :n] = norm.inputs(s[:-1])
        yp[i, :n] = norm.pose_targets(s[:-1], s[1:])
        yg[i, :n] = s[1:, G]
        mask[i, :n] = 1.0
    return Batchable(_f32(x), _f32(yp), _f32(yg), _f32(mask), torch.from_numpy(lengths))


def perturb_pose(
    batch: Batchable, norm: Normalization, sigma: float, generator: torch.Generator
) -> Batchable:
    """Input-noise augmentation against compounding rollout errors (DART-style).

    The current pose inputs are displaced by Gaussian noise of ``sigma`` input standard
    deviations; with residual targets the target change is corrected by the same displacement, so
    the network learns to steer back onto the demonstration instead of only continuing it.
    With the physics loss on (``batch.throw``), the inputs its release steps are predicted from
    stay clean (the same random numbers are drawn; see ``physics_loss``).
    """
    dev = batch.inputs.device
    off = 1 if norm.time_signal else 0
    eps = torch.randn(
        (*batch.inputs.shape[:-1], 7), generator=generator, device=dev, dtype=batch.inputs.dtype
    )
    eps *= sigma
    if batch.throw is not None:
        eps *= (1.0 - batch.throw.input_mask(eps.shape[:-1]))[..., None]
    inputs = batch.inputs.clone()
    inputs[..., off : off + 7] += eps
    pose = batch.pose
    if norm.residual:
        in_std = torch.as_tensor(norm.in_std[off : off + 7], dtype=eps.dtype, device=dev)
        out_std = torch.as_tensor(norm.out_std, dtype=eps.dtype, device=dev)
        pose = pose - eps * (in_std / out_std)
    return Batchable(inputs, pose, batch.release, batch.mask, batch.lengths, batch.throw)
