"""The physics-consistent loss term: the release state a policy predicts must imply its target.

The step-wise Huber loss scores every step alike, so a policy can copy the motion within
millimetres and still release a few tenths of a metre per second too slow, which lands
decimetres short. This term (``TrainConfig.physics_weight``) scores what the throw does instead.
At each demonstration's release step r (its first step with g > 0.5), teacher-forced:

1. the network's output at step r-1 becomes the predicted step-r features through the
   architecture's own sampling (``PolicyNet.next_features``: velocity actions integrate as in a
   rollout);
2. the bottle point ``b = p + R(q) o`` (``o``: the session's object offset, the effector point
   without one) at step r-1 (the input the step was predicted from) and at the predicted step r
   give the release state a rollout would have: position ``(b_{r-1} + b_r) / 2`` at the instant
   r - 1/2 (a 0/1 signal releases somewhere within that step; the robust metric takes the same
   instant) and velocity ``(b_r - b_{r-1}) / dt`` at the dataset's rate;
3. ``flight_torch.land_on_plane`` flies it with the session's drag and gravity to the target
   plane (``mimic.throw_physics``: the numbers ``target_miss`` flies rollouts with), and the term
   is the mean horizontal distance from the landing point to the demonstration's target, in
   metres (smoothed within ``SMOOTH_M`` so its gradient is defined at zero).

A flight that does not come down through the plane within the flight's time limit adds nothing.
Feed-forward policies train on shuffled transitions: a batch's term is the mean over the release
transitions it holds (none: 0). While the term is on, the input-noise augmentation leaves the
release step's input clean: the term's velocity is a one-step difference, and the noise (mm)
divided by the step (10 ms) would be metres per second of velocity error.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from mimic.features import POS, QUAT, TARGET, G, release_index
from mimic.policies.data import ThrowTargets
from mimic.policies.flight_torch import land_on_plane
from mimic.policies.registry import PolicyNet, StepContext
from mimic.policies.velocity import quat_conj, quat_mul
from mimic.throw_physics import ThrowPhysics

#: Below this horizontal miss (m) the distance is smoothed, sqrt(d^2 + s^2): a defined gradient.
SMOOTH_M = 1e-3
#: RK4 step of the loss's flight (s): a flight of 0.5-1 s is 50-100 steps; the crossing's linear
#: interpolation is off by about |a| h^2 / 8 = 0.1 mm.
FLIGHT_STEP_S = 0.01
#: Flights longer than this (s) add nothing (they do not come down through the plane in time).
FLIGHT_MAX_S = 3.0


def throw_targets(
    sequences: Sequence[np.ndarray],
    planes: Sequence[float],
    physics: ThrowPhysics,
    per_transition: bool,
) -> ThrowTargets:
    """The ``ThrowTargets`` of ``sequences`` (each [T_i, 12]) with their plane heights, flown
    with the session's drag, object offset and gravity of ``physics``; ``per_transition``: one
    row per transition (feed-forward training), else one per demonstration."""
    base, plane, target, step, valid = [], [], [], [], []
    for seq, h in zip(sequences, planes, strict=True):
        r = release_index(seq[:, G])
        ok = r is not None and 1 <= r <= len(seq) - 1
        if per_transition:
            n = len(seq) - 1
            base.append(seq[:-1])
            mark = np.zeros(n, dtype=bool)
            if ok:
                mark[int(r) - 1] = True  # type: ignore[arg-type]
            valid.append(mark)
            plane.append(np.full(n, h))
            target.append(np.repeat(seq[:1, TARGET], n, axis=0))
            step.append(np.zeros(n, dtype=np.int64))
        else:
            j = int(r) - 1 if ok else 0  # type: ignore[arg-type]
            base.append(seq[j : j + 1])
            valid.append(np.array([ok]))
            plane.append(np.array([h]))
            target.append(seq[:1, TARGET])
            step.append(np.array([j], dtype=np.int64))
    off = np.zeros(3) if physics.object_offset is None else np.asarray(physics.object_offset)

    def f32(parts: list[np.ndarray]) -> torch.Tensor:
        return torch.from_numpy(np.concatenate(parts).astype(np.float32))

    return ThrowTargets(
        base=f32(base),
        plane=f32(plane),
        target=f32(target),
        step=torch.from_numpy(np.concatenate(step)),
        valid=torch.from_numpy(np.concatenate(valid)),
        drag_k=float(physics.drag_k),
        offset=torch.tensor(off, dtype=torch.float32),
        gravity=float(physics.gravity),
    )


def bottle_point(features: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    """The held object's point ``p + R(q) o`` [N, 3] of feature rows [N, 12]."""
    q = features[:, QUAT]
    o = torch.cat([offset.expand(len(q), 3), torch.zeros_like(q[:, :1])], dim=1)
    return features[:, POS] + quat_mul(quat_mul(q, o), quat_conj(q))[:, :3]


def release_miss(
    net: PolicyNet, y: torch.Tensor, throw: ThrowTargets, ctx: StepContext
) -> tuple[torch.Tensor, int]:
    """(mean horizontal landing miss in m, number of flights) of the release states implied by
    the outputs ``y`` ([N, 8] transitions or [B, T, 8] sequences) — see the module doc. The
    mean is a 0 tensor connected to ``y`` when no row has a release step."""
    rows = torch.nonzero(throw.valid).flatten()
    if rows.numel() == 0:
        return y.sum() * 0.0, 0
    y_r = y[rows] if y.dim() == 2 else y[rows, throw.step[rows]]
    base = throw.base[rows]
    nxt = net.next_features(base, y_r, ctx)
    b0, b1 = bottle_point(base, throw.offset), bottle_point(nxt, throw.offset)
    land = land_on_plane(
        0.5 * (b0 + b1),
        (b1 - b0) / ctx.dt,
        throw.drag_k,
        throw.plane[rows],
        gravity=throw.gravity,
        h=FLIGHT_STEP_S,
        max_time=FLIGHT_MAX_S,
    )
    ok = torch.isfinite(land).all(dim=1)
    miss_xy = torch.where(ok[:, None], land[:, :2], throw.target[rows, :2]) - throw.target[rows, :2]
    dist = torch.sqrt((miss_xy**2).sum(dim=1) + SMOOTH_M**2) - SMOOTH_M
    return (dist * ok).sum() / ok.sum().clamp_min(1), int(ok.sum())
