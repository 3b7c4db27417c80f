"""What ``mimic sweep`` prints: the bar of finished runs, the dry run (each run, the settings that
vary, its state, how many training tasks the runs form) and the closing summary line, rendered
from the sweep plan and the sweep summary the libraries return."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from mimic.evaluation.sweep.describe import varying_settings

if TYPE_CHECKING:
    from mimic.evaluation.sweep.records import RunRecord
    from mimic.evaluation.sweep.run import SweepProgress


@contextlib.contextmanager
def sweep_bar(name: str) -> Iterator[SweepProgress]:
    """A rich bar of sweep ``name``'s finished runs (the last one's id and state beside it),
    kept on the terminal at the end; started by the first call of the callback it yields
    (``run_sweep`` calls it before the first run, only when there are runs to run)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    bar = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        "{task.fields[last]}",
    )
    task: list[Any] = []

    def on_run(done: int, total: int, record: RunRecord | None) -> None:
        if not task:
            bar.start()
            task.append(bar.add_task(f"sweep {name}", total=total, last=""))
        if record is not None:
            state = "ok" if record.get("status") == "ok" else "FAILED"
            bar.update(task[0], completed=done, last=f"{record.get('run_id')} {state}")

    try:
        yield on_run
    finally:
        if task:
            bar.stop()


def dry_run_rows(plan: Any) -> list[tuple[str, str, str]]:
    """(run id, ``key=value`` of the settings that vary, state) per run of a sweep plan; the
    state says whether the run is complete, trains (with its snapshot count) or is a snapshot
    of a longer run."""
    varying = varying_settings(plan)
    trains = {g[-1].run_id: len(g) - 1 for g in plan.training_tasks()}  # run -> its snapshots
    rows = []
    for r in plan.runs:
        if plan.is_complete(r):
            state = "complete"
        elif r.run_id in trains:
            state = f"to run (+{trains[r.run_id]} snapshots)" if trains[r.run_id] else "to run"
        else:
            state = "to run (snapshot)"
        rows.append((r.run_id, " ".join(f"{k}={r.settings[k]}" for k in varying), state))
    return rows


def dry_run_line(plan: Any) -> str:
    """How many runs are to run or complete, in how many training tasks."""
    n_done = sum(plan.is_complete(r) for r in plan.runs)
    return (
        f"{len(plan.runs)} runs ({len(plan.runs) - n_done} to run, {n_done} complete) in "
        f"{len(plan.training_tasks())} training tasks (runs that differ only in epochs train "
        "once, with snapshots)"
    )


def describe_summary(summary: Any) -> str:
    """The line ``mimic sweep`` closes with: runs trained, skipped, failed, time, table."""
    return (
        f"{summary.n_runs} runs: {summary.n_trained} trained, {summary.n_skipped} already "
        f"complete, {summary.n_failed} failed in {summary.seconds:.1f} s -> {summary.parquet}"
    )
