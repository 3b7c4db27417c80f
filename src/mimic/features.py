"""The policy feature vector (paper Eq. 16) and its column order, shared by every stage."""

from __future__ import annotations

#: Per-step features, in this order: time signal, effector position relative to motion start,
#: orientation quaternion (x, y, z, w), release signal, target relative to motion start.
FEATURES: tuple[str, ...] = ("t", "x", "y", "z", "qx", "qy", "qz", "qw", "g", "tx", "ty", "tz")
#: What a policy predicts for the next step.
OUTPUTS: tuple[str, ...] = ("x", "y", "z", "qx", "qy", "qz", "qw", "g")
RATE_HZ = 100.0
DT = 1.0 / RATE_HZ

IDX = {name: i for i, name in enumerate(FEATURES)}
POS = slice(IDX["x"], IDX["z"] + 1)
QUAT = slice(IDX["qx"], IDX["qw"] + 1)
G = IDX["g"]
TARGET = slice(IDX["tx"], IDX["tz"] + 1)
