"""The settings of a training run, ``TrainConfig``, without the training: importing this module
loads neither torch nor SciPy, so ``mimic train --help`` (whose options are these fields) and
the config reference stay quick. :mod:`mimic.policies.training` re-exports it."""

from __future__ import annotations

from typing import Any

from pydantic import Field, ValidationError

from mimic.config import StrictModel, describe_errors
from mimic.errors import ConfigError

#: The architectures this package registers (``mimic.policies.registry``; named here so that the
#: settings need not import torch; tests/cli/test_present_cli.py checks the two agree).
BUILTIN_ARCHITECTURES = ("mlp", "gru", "lstm", "transformer", "gru-velocity")

#: Bounds checked before anything is allocated: a GRU of hidden width 8192 already has 400 M
#: weights (the paper's widths are 128-1024); 200000 would need hundreds of GB.
MAX_HIDDEN = 8192
MAX_EPOCHS = 1_000_000
MAX_BATCH = 1_000_000
#: ``TrainConfig.select``: which epoch a run ships.
SELECTS = ("val_loss", "target_miss", "last")


class TrainConfig(StrictModel):
    """Hyperparameters of one training run (``None`` -> the architecture's paper default).

    A pydantic model like every stage's config: ``TrainConfig(model="mlp", hidden=64)`` and
    attribute access work as before; unknown keys and wrong types are refused at construction,
    value ranges by :func:`resolve_config` (one ConfigError naming every bad value)."""

    model: str = Field(
        "gru",
        description="Architecture: " + ", ".join(BUILTIN_ARCHITECTURES[:-1]) + " or "
        f"{BUILTIN_ARCHITECTURES[-1]} (or one registered with mimic.policies.register; "
        "docs/training.md).",
    )
    hidden: int = Field(256, description="Hidden width (units; paper: 128-1024 MLP, 128-512 GRU).")
    epochs: int = Field(200, description="Training epochs (passes over the train split).")
    lr: float | None = Field(
        None, description="Adam learning rate (None: the architecture's, mlp 1e-4, gru 1e-3)."
    )
    batch_size: int | None = Field(
        None,
        description="Batch size (None: the architecture's, mlp 64 transitions, gru 32 demos).",
    )
    seed: int = Field(0, description="Seed of the initial weights and the shuffling.")
    time_signal: bool = Field(True, description="Feed the time-signal input (column t).")
    device: str = Field("auto", description="auto (CUDA when available), cpu or cuda.")
    val_every: int = Field(
        5, description="Epochs between validation losses (the last epoch always has one)."
    )
    residual: bool = Field(
        True, description="Predict the pose change (true) or the next pose itself (false)."
    )
    release_weight: float = Field(1.0, description="Weight of the release BCE term in the loss.")
    physics_weight: float = Field(
        0.0,
        description="Weight of the physics term (1/m: the loss gains physics_weight x the mean "
        "horizontal distance, m, from where each demo's predicted release state lands, flown "
        "with the dataset's drag, to its target; 0 = off). See docs/training.md.",
    )
    huber_delta: float = Field(
        1.0, description="Huber loss delta of the pose terms (standardized units)."
    )
    grad_clip: float | None = Field(1.0, description="Max gradient norm (None: no clipping).")
    # why 0.02 is the default: docs/training.md (Training details)
    input_noise: float = Field(
        0.02,
        description="Gaussian pose input noise during training (input std units; 0 = off, as in "
        "the paper).",
    )
    # why 1 is the default: docs/training.md (Speed), measured by benchmarks/bench_policies.py
    threads: int | None = Field(
        1, description="Torch CPU threads while training (None: keep torch's setting)."
    )
    arch: dict[str, bool | int | float | str] = Field(
        default_factory=dict,
        description="The architecture's own settings (its Config model, e.g. transformer "
        "layers and heads; stored with their defaults in run.json hyperparameters.arch). In a "
        "sweep spec: settings named arch.KEY.",
    )
    select: str = Field(
        "val_loss",
        description="Which epoch's weights the run ships: the lowest validation loss "
        "(val_loss), the lowest validation target miss (target_miss, m; a rollout of the val "
        "split at every validation) or the last epoch (last). Candidates are the validation "
        "epochs (every val_every epochs, and the last); without a val split, the last epoch.",
    )
    patience: int | None = Field(
        None,
        description="Early stopping: stop when the selected score has not improved for this "
        "many epochs (checked at validation epochs; None: train every epoch).",
    )
    precision: str = Field(
        "fp32",
        description="fp32, bf16 (forward pass in bfloat16; weights, optimizer and loss fp32) or "
        "auto (bf16 with bf16 matrix units and batches of 256+; see training_precision).",
    )

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**data)
        except ValidationError as exc:  # a user's value (an option, a sweep setting): one line
            raise ConfigError(f"invalid training settings: {describe_errors(exc)}") from None
