"""Policies (paper Section 5.3): MLP and GRU architectures, training, checkpoints and rollout.

>>> from mimic.policies import TrainConfig, train, load
>>> result = train("dataset/", TrainConfig(model="gru", hidden=256, epochs=200), "runs/gru")
>>> policy = load("runs/gru")
>>> traj = policy.rollout(initial, steps=150)   # [B, 151, 12]
"""

from __future__ import annotations

from mimic.policies.registry import ARCHITECTURES, PolicyNet, discover_builtin, register
from mimic.policies.rollout import Policy, load
from mimic.policies.training import TrainConfig, TrainResult, train

discover_builtin()

__all__ = [
    "ARCHITECTURES",
    "Policy",
    "PolicyNet",
    "TrainConfig",
    "TrainResult",
    "load",
    "register",
    "train",
]
