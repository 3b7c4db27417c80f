"""Commands on sweeps: ``mimic sweep`` (train and evaluate a grid) and ``mimic report``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from mimic.cli.present import console, err_console, fitted_table, friendly_errors, rich_table


@friendly_errors
def sweep_cmd(
    spec: Path = typer.Argument(..., help="Sweep spec TOML (datasets + grids of settings)."),
    out: Path = typer.Option(..., "--out", help="Sweep folder (runs, results.parquet/.csv)."),
    backend: str = typer.Option("local", "--backend", help="local (process pool) or ray."),
    workers: int | None = typer.Option(
        None, "--workers", help="Parallel runs (default: one per CPU core)."
    ),
    threads: int | None = typer.Option(
        None, "--threads", help="Torch threads per run (default: cores / workers)."
    ),
    address: str | None = typer.Option(
        None, "--address", help="Ray cluster address (default: RAY_ADDRESS, else a local Ray)."
    ),
    dry_run: bool = typer.Option(
        False,
        "--dry-run",
        help="Print the runs, their count and the training tasks they form; train nothing.",
    ),
) -> None:
    """Train and evaluate every run of a spec (train and val split); resumes: complete runs
    (those with a result.json) are skipped. Writes OUT/results.parquet and OUT/results.csv."""
    from mimic.cli.present_sweeps import describe_summary, dry_run_line, dry_run_rows, sweep_bar
    from mimic.evaluation.sweep import plan_sweep, run_sweep
    from mimic.evaluation.sweep.describe import check_settings

    plan = plan_sweep(spec, out)
    if dry_run:
        columns: list[tuple[str, dict[str, Any]]] = [
            ("run", {"no_wrap": True}),
            ("settings that vary", {"overflow": "fold"}),
            ("state", {"no_wrap": True}),
        ]
        rich_table(f"sweep {plan.spec.name}", columns, dry_run_rows(plan))
        console.print(dry_run_line(plan))
        return
    check_settings(spec, plan)  # every run's settings before any work
    with sweep_bar(plan.spec.name) as progress:
        summary = run_sweep(
            spec,
            out,
            backend=backend,
            workers=workers,
            threads=threads,
            address=address,
            progress=progress,
        )
    for f in summary.failures:
        err_console.print(f"[red]failed[/] {f.get('run_id')}: {f.get('error')}", highlight=False)
    console.print(describe_summary(summary))
    if summary.n_failed:
        raise typer.Exit(1)


@friendly_errors
def report_cmd(
    sweep_dir: Path = typer.Argument(..., help="Sweep folder (or a results .parquet/.csv)."),
    out: Path | None = typer.Option(None, "--out", help="Report folder (default: DIR/report)."),
    metric: str = typer.Option(
        "target_miss",
        "--metric",
        help="Throw metric of Figures 7-8 and the best runs: target_miss, throw_error_robust or "
        "throw_error (the paper's).",
    ),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing report at --out (DIR/report is replaced)."
    ),
) -> None:
    """Comparison figures (paper Figures 6, 7, 8), the share of always-releasing models per
    architecture, and an index.html with the figures and the results table."""
    from mimic.evaluation.report import make_report, seed_terminal_table
    from mimic.evaluation.sweep import load_table
    from mimic.evaluation.sweep.describe import check_results_table

    table = load_table(sweep_dir)
    check_results_table(table, sweep_dir)  # one line, before any figure
    index = make_report(sweep_dir, out, metric=metric, overwrite=overwrite if out else None)
    seeds = seed_terminal_table(table)
    if seeds is not None:
        headers, rows, notes = seeds
        fitted_table(
            headers,
            rows,
            title="Mean ± sd over seeds per setting (validation)",
            key=2,
            left=(1,),
            notes=[*notes, "A difference smaller than about two sd is within seed noise."],
        )
    for note in _best_run_loss_notes(sweep_dir, index):
        console.print(f"note: {note}", markup=False, highlight=False)
    console.print(f"report -> {index}")


def _best_run_loss_notes(sweep_dir: Path, index: Path) -> list[str]:
    """The page's notes of a validation loss that rose after the shipped epoch, for the
    terminal too (read back from the report's best_runs.csv)."""
    import pandas as pd

    from mimic.evaluation.report import best_run_notes

    best = index.parent / "best_runs.csv"
    return best_run_notes(Path(sweep_dir), pd.read_csv(best)) if best.is_file() else []


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "sweep": lambda: sweep_cmd,
    "report": lambda: report_cmd,
}
