"""Where a policy runs and in which precision: the device a name stands for and whether bf16
matrix products pay on it.

Both the rollout (``Policy.set_precision``) and training (``TrainConfig.precision``) decide with
these helpers, so they sit in a module of their own below both: neither imports the other for
them.
"""

from __future__ import annotations

import torch

from mimic.errors import ConfigError

#: "auto" uses bf16 for batches of at least this many trajectories (rollout) or rows (training):
#: below it the casts cost about what the products save (docs/training.md, Precision, has the
#: measurements and the benchmark command).
BF16_MIN_BATCH = 256


def pick_device(name: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU; ``cuda`` without a GPU is a ConfigError."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda requested but no CUDA GPU is available")
    return torch.device(name)


def bf16_matmul_available(device: torch.device) -> bool:
    """Whether bf16 matrix products are native on ``device``: CUDA with bf16 support, or a
    CPU whose oneDNN has bf16 kernels (AVX-512 BF16 or AMX)."""
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False
