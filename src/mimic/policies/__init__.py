"""Policies (paper Section 5.3): MLP and GRU architectures, training, checkpoints and rollout.

>>> from mimic.policies import TrainConfig, train, load
>>> result = train("dataset/", TrainConfig(model="gru", hidden=256, epochs=200), "runs/gru")
>>> policy = load("runs/gru")
>>> traj = policy.rollout(initial, steps=150)   # [B, 151, 12]

The names below load their module on first use (PEP 562), so that importing the settings
(:mod:`mimic.policies.config`, which ``mimic train --help`` does to build its options) does not
load torch; the first name that needs the networks registers the built-in architectures.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from mimic.lazy import lazy_getattr

#: public name -> the module that defines it
_EXPORTS = {
    "ARCHITECTURES": "mimic.policies.registry",
    "PolicyNet": "mimic.policies.registry",
    "register": "mimic.policies.registry",
    "Policy": "mimic.policies.rollout",
    "load": "mimic.policies.rollout",
    "TrainConfig": "mimic.policies.config",
    "TrainResult": "mimic.policies.training",
    "train": "mimic.policies.training",
    "EpochProgress": "mimic.policies.progress",
    "TrainProgress": "mimic.policies.progress",
}

#: names that need no network, so loading them registers no architecture (and imports no torch)
_SETTINGS_ONLY = frozenset({"TrainConfig", "EpochProgress", "TrainProgress"})

if TYPE_CHECKING:
    from mimic.policies.config import TrainConfig
    from mimic.policies.progress import EpochProgress, TrainProgress
    from mimic.policies.registry import ARCHITECTURES, PolicyNet, register
    from mimic.policies.rollout import Policy, load
    from mimic.policies.training import TrainResult, train


def _register_builtins(name: str) -> None:
    """Register the built-in architectures before loading a name (as importing the package did
    before, so a user's ``register`` adds to them); settings-only names need none."""
    if name not in _SETTINGS_ONLY:
        importlib.import_module("mimic.policies.registry").discover_builtin()


__getattr__ = lazy_getattr(__name__, _EXPORTS, _register_builtins)


__all__ = [
    "ARCHITECTURES",
    "EpochProgress",
    "Policy",
    "PolicyNet",
    "TrainConfig",
    "TrainProgress",
    "TrainResult",
    "load",
    "register",
    "train",
]
