"""``run_sweep``: plan the spec, make its datasets, run the pending training tasks on a backend,
write the results table, and say what happened (``SweepSummary``)."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mimic.errors import ConfigError, DatasetError, MimicError
from mimic.evaluation.sweep import backends
from mimic.evaluation.sweep.execute import failure
from mimic.evaluation.sweep.records import RunRecord
from mimic.evaluation.sweep.results import results_table, write_setting_table, write_table
from mimic.evaluation.sweep.schedule import make_tasks, plan_sweep, prepare_dataset

#: ``run_sweep(..., progress=)``: (runs finished, runs to run, the record of the one just
#: finished; None before the first).
SweepProgress = Callable[[int, int, RunRecord | None], None]


@dataclass
class SweepSummary:
    """What a sweep did: counts, the results table and where it was written."""

    n_runs: int
    n_tasks: int  # training tasks the pending runs formed (epoch-prefix sharing)
    n_skipped: int
    n_trained: int
    n_failed: int
    failures: list[RunRecord]
    table: pd.DataFrame
    parquet: Path
    csv: Path
    seconds: float


def run_sweep(
    spec_path: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    backend: str = "local",
    workers: int | None = None,
    threads: int | None = None,
    address: str | None = None,
    progress: SweepProgress | bool | None = None,
) -> SweepSummary:
    """Train and evaluate every incomplete run of the spec, then write the results table.

    The pending runs are grouped into training tasks (runs that differ only in epochs share one,
    see the package doc), longest first. ``backend`` "local" runs the tasks on a process pool of
    ``workers`` processes (in this process when 1); "ray" submits the same tasks to
    ``ray.init(address=address)`` (a local Ray instance when no address is given and RAY_ADDRESS
    is unset). Failed runs are reported and the rest go on.

    ``progress(done, total, record)`` is told of each finished run (and ``(0, total, None)``
    before the first), for the caller to present (``mimic sweep``: the CLI's bar); a bool (the
    earlier ``progress=False``) means no callback.
    """
    tell = progress if callable(progress) else None
    if backend not in backends.BACKENDS:
        raise ConfigError(f"backend must be one of {', '.join(backends.BACKENDS)}, not {backend!r}")
    started = time.perf_counter()
    plan = plan_sweep(spec_path, out)
    plan.write()
    pending = plan.pending()
    workers, threads = backends.plan_resources(workers, threads)
    tasks = make_tasks(plan, threads, pending)
    workers = min(workers, max(1, len(tasks)))
    results: list[RunRecord] = []
    broken: dict[str, str] = {}  # dataset -> why it cannot be made (its runs fail, others go on)
    for name in sorted({r.dataset for r in pending}):
        try:
            prepare_dataset(plan.spec, name, plan.spec_path.parent, plan.out)
        except MimicError as exc:
            broken[name] = str(exc)
    for t in tasks:
        if t["dataset"] in broken:
            results.extend(failure(r, DatasetError(broken[t["dataset"]])) for r in t["runs"])
    todo = sorted((t for t in tasks if t["dataset"] not in broken), key=lambda t: -t["cost"])
    interrupted = False
    if todo:
        runner = backends.BACKENDS[backend]
        n_runs = sum(len(t["runs"]) for t in todo)
        n_before = len(results)  # the failed runs of broken datasets are not the runner's
        if tell is not None:
            tell(0, n_runs, None)

        def done(task_results: list[RunRecord]) -> None:
            for res in task_results:
                results.append(res)
                if tell is not None:
                    tell(len(results) - n_before, n_runs, res)

        try:
            with _sigterm_as_interrupt():
                runner(todo, workers, threads, address, done)
        except KeyboardInterrupt:  # Ctrl-C, SIGTERM: queued runs dropped, finished tabled
            interrupted = True
    failures = [r for r in results if r.get("status") != "ok"]
    table = results_table(plan)
    parquet, csv = write_table(table, plan.out)
    write_setting_table(table, plan.out)
    if interrupted:
        complete = len(plan.runs) - len(plan.pending())
        raise MimicError(
            f"{plan.out}: sweep interrupted with {complete} of {len(plan.runs)} runs complete "
            f"({csv.name} holds them); run the same command again to resume"
        )
    return SweepSummary(
        n_runs=len(plan.runs),
        n_tasks=len(tasks),
        n_skipped=len(plan.runs) - len(pending) + sum(1 for r in results if r.get("skipped")),
        n_trained=sum(1 for r in results if r.get("status") == "ok" and not r.get("skipped")),
        n_failed=len(failures),
        failures=failures,
        table=table,
        parquet=parquet,
        csv=csv,
        seconds=time.perf_counter() - started,
    )


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (``kill``, a batch system's time limit) ends the sweep as Ctrl-C does: the
    queued runs are dropped and the results table of the finished ones is still written."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
