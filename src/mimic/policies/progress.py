"""What training tells its caller after each epoch, so that the caller (``mimic train``'s bar, a
sweep's log, a notebook) presents it and training draws nothing itself."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass(frozen=True)
class EpochProgress:
    """Where a training run stands: ``epoch`` epochs done of ``epochs`` (0: about to start the
    first), the architecture ``model``, the epoch's mean train loss and the latest validation
    loss (NaN before the first validation, and both NaN at epoch 0)."""

    epoch: int
    epochs: int
    model: str
    loss: float
    val_loss: float


#: ``train(..., progress=)``: called with an :class:`EpochProgress` before the first epoch and
#: after each one.
TrainProgress = Callable[[EpochProgress], None]
