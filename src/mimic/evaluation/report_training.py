"""What a run's validation loss history says about the weights it ships, for the reports.

A run folder (``mimic train``) ships the epoch its selection chose (``run.json``
``training.best_epoch``, by default the lowest validation loss) and keeps every epoch's losses in
``loss.csv``. Two things there deserve a line in a report, because a reader of the final numbers
would not guess them: the validation loss rose after the shipped epoch (the net over-fitted, and
training longer only made it worse), or the shipped epoch is not the one of the lowest validation
loss (``--select target_miss`` or ``last`` chose a later or earlier one).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from mimic.errors import DatasetError

#: A rise smaller than this share of the loss is noise, not worth a note.
RISE_TOLERANCE = 0.05


@dataclass(frozen=True)
class LossHistory:
    """The validation losses of a run's epochs and the epoch it ships."""

    name: str
    epochs: list[int]
    val_loss: list[float]  # NaN where an epoch was not validated
    shipped_epoch: int
    selected_by: str


def read_loss_history(run_dir: str | Path, name: str | None = None) -> LossHistory | None:
    """The run's history from ``run.json`` and ``loss.csv`` (``name``: how notes call the run,
    by default its folder's name); None when the run has no validation loss (no validation
    demos) or was written by a mimic without ``best_epoch``."""
    run_dir = Path(run_dir)
    try:
        info = json.loads((run_dir / "run.json").read_text())
        table = pd.read_csv(run_dir / "loss.csv")
    except (OSError, ValueError) as exc:
        raise DatasetError(f"{run_dir}: cannot read the loss history ({exc})") from None
    training = info.get("training", {})
    if "best_epoch" not in training or "val_loss" not in table:
        return None
    val = pd.to_numeric(table["val_loss"], errors="coerce")
    if not val.notna().any():
        return None
    return LossHistory(
        name=name or run_dir.name,
        epochs=[int(e) for e in table["epoch"]],
        val_loss=[float(v) for v in val],
        shipped_epoch=int(training["best_epoch"]),
        selected_by=str(training.get("selected_by", "val_loss")),
    )


def loss_notes(history: LossHistory, tolerance: float = RISE_TOLERANCE) -> list[str]:
    """Sentences for the report: the validation loss rose after the shipped epoch, and/or the
    shipped epoch's validation loss is above the run's lowest (empty when neither holds)."""
    pairs = zip(history.epochs, history.val_loss, strict=True)
    seen = [(e, v) for e, v in pairs if math.isfinite(v)]
    shipped = [v for e, v in seen if e <= history.shipped_epoch]
    if not seen or not shipped:
        return []
    at_ship = shipped[-1]  # the last validated epoch up to the shipped one
    low_epoch, low = min(seen, key=lambda ev: ev[1])
    last_epoch, last = seen[-1]
    notes = []
    if last_epoch > history.shipped_epoch and last > at_ship * (1 + tolerance):
        notes.append(
            f"{history.name}: the validation loss rose after the shipped epoch "
            f"{history.shipped_epoch}, from {at_ship:.4g} to {last:.4g} at epoch {last_epoch} "
            f"(+{100 * (last / at_ship - 1):.0f} %: over-fitting); the weights shipped are "
            f"epoch {history.shipped_epoch}'s, so training longer would not help"
        )
    if at_ship > low * (1 + tolerance):
        notes.append(
            f"{history.name}: ships epoch {history.shipped_epoch} (selected by "
            f"{history.selected_by}), whose validation loss {at_ship:.4g} is above the run's "
            f"lowest, {low:.4g} at epoch {low_epoch}"
        )
    return notes


def run_loss_notes(run_dir: str | Path, name: str | None = None) -> list[str]:
    """:func:`loss_notes` of a run folder (none for a run without a validation loss)."""
    history = read_loss_history(run_dir, name)
    return [] if history is None else loss_notes(history)
