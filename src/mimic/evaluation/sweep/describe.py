"""What ``mimic sweep`` and ``mimic report`` check and compute before any work: the settings that
vary between a plan's runs, every run's training settings, a results table's columns. The dry run
and the closing line are rendered by ``mimic.cli.present_sweeps``."""

from __future__ import annotations

import os
from typing import Any

from mimic.errors import MimicError


def varying_settings(plan: Any) -> list[str]:
    """The setting names whose value differs between the plan's runs, in the runs' order."""
    return [
        k for k in plan.runs[0].settings if len({repr(r.settings.get(k)) for r in plan.runs}) > 1
    ]


def check_settings(spec: str | os.PathLike[str], plan: Any) -> None:
    """Every run's training settings checked before any work: MimicError naming the spec and
    the run at fault."""
    from mimic.policies.training import config_from_settings

    for r in plan.runs:
        try:
            config_from_settings(r.settings)
        except MimicError as exc:
            raise MimicError(f"{spec}: run {r.run_id}: {exc}") from None


def check_results_table(table: Any, source: object) -> None:
    """MimicError unless ``table`` is a sweep's results table (run_id, model and metric
    columns): a wrong file is one clear line, before any figure is drawn."""
    metrics = [c for c in table.columns if str(c).startswith(("train_", "val_", "all_"))]
    lacks = [c for c in ("run_id", "model") if c not in table.columns]
    if lacks or not metrics:
        what = f"columns {lacks}" if lacks else "metric columns (train_*, val_*)"
        raise MimicError(f"{source}: not a mimic sweep results table (no {what})")
