"""What ``mimic train``, ``mimic rollout`` and ``mimic evaluate --robot`` print, rendered from
what the libraries return: the training bar (a :data:`mimic.policies.progress.TrainProgress`
callback that ``train`` calls once per epoch), the trained run's line, the plan's line and the
robot chain's summary lines."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any

from mimic.features import RELEASE_THRESHOLD
from mimic.plan import CartesianPlan
from mimic.policies.progress import EpochProgress, TrainProgress


@contextlib.contextmanager
def training_bar() -> Iterator[TrainProgress]:
    """A rich bar of the epochs (model, epochs done of all, the last train and validation
    losses, elapsed and remaining time), kept on the terminal when training ends; started by
    the first call of the callback it yields (training calls it at epoch 0, before the first
    epoch), so a run refused before training shows no bar."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    bar = Progress(
        TextColumn("[bold]training {task.fields[model]}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("loss {task.fields[loss]}  val {task.fields[val]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        transient=False,
    )
    task: list[Any] = []

    def on_epoch(p: EpochProgress) -> None:
        if not task:
            bar.start()
            task.append(bar.add_task("train", total=p.epochs, model=p.model, loss="-", val="-"))
        if p.epoch == 0:
            return
        val = "-" if math.isnan(p.val_loss) else f"{p.val_loss:.4g}"
        bar.update(task[0], completed=p.epoch, loss=f"{p.loss:.4g}", val=val)

    try:
        yield on_epoch
    finally:
        if task:
            bar.stop()


def describe_training(result: Any, model: str) -> str:
    """The line ``mimic train`` prints of a TrainResult: time, final losses, where it went."""
    r = result
    val = "-" if r.final_val_loss is None else f"{r.final_val_loss:.4g}"
    best = "" if r.best_score is None else f" (score {r.best_score:.4g})"
    return (
        f"trained {model} in {r.train_seconds:.1f} s ({r.epochs} epochs): train loss "
        f"{r.final_train_loss:.4g}, val loss {val}; ships epoch {r.best_epoch}{best} "
        f"-> {r.run_dir}"
    )


def describe_plan(plan: CartesianPlan, out: object) -> str:
    """The line ``mimic rollout`` prints: waypoints, the release and where the plan went."""
    k = plan.release_index()
    above = f"release output above {RELEASE_THRESHOLD:g}"
    rel = (
        f"never released (no {above})"
        if k is None
        else f"release at {plan.times[k]:.2f} s (step {k}, first {above})"
    )
    return f"{len(plan)} waypoints, {rel} -> {out}"


def robot_chain_lines(summary: dict[str, Any]) -> list[str]:
    """Lines that ``mimic evaluate --robot`` prints."""
    s = summary
    lines = [
        f"robot (plan --method throw, MuJoCo, gripper delay {1000 * s['gripper_delay_s']:.0f} ms"
        + (f" +- {1000 * s['gripper_jitter_s']:.0f} ms" if s["gripper_jitter_s"] else ", no jitter")
        + f"): {s['n_planned']}/{s['n_demos']} planned, {s['n_landed']} landed on the plane"
    ]
    k_sim = s["sim_drag_k_median"]
    lines.append(
        f"drag: planner k {s['drag_k'] or 0:.3f} 1/m ({s['drag_source']}); MuJoCo bottle "
        + {"demo": "each demo's own measured k", "session": "the planner's k"}.get(
            s["sim_drag"], "built-in"
        )
        + ("" if k_sim != k_sim else f" (median {k_sim:.3f} 1/m)")
    )
    if s["n_landed"]:
        lines.append(
            f"landing miss vs the commanded target: median {100 * s['miss_median']:.1f} cm, "
            f"worst {100 * s['miss_worst']:.1f} cm, mean {100 * s['miss_mean']:.1f} cm "
            f"(planner's drag model: median {100 * s['predicted_miss_median']:.1f} cm)"
        )
    for reason, count in s["refusals"].items():
        lines.append(f"refused x{count}: {reason}")
    for outcome, count in s["outcomes"].items():
        if outcome != "plane":
            lines.append(f"planned but {outcome} x{count}")
    lines.append(
        f"{s['seconds_per_throw']:.2f} s per throw (plan {s['plan_seconds_per_throw']:.2f} s, "
        f"MuJoCo {s['sim_seconds_per_throw']:.2f} s)"
    )
    return lines
