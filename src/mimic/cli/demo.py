"""``mimic demo``: the whole pipeline in one command, and its HTML report."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import typer

from mimic.cli.present import console, friendly_errors


@friendly_errors
def demo(
    out: Path = typer.Option(
        Path("demo-out"), "--out", help="Folder for everything the demo makes."
    ),
    quick: bool = typer.Option(
        False, "--quick", help="Smaller sessions and fewer epochs (about 50 s on 2 cores)."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the simulated sessions and the training."),
) -> None:
    """Run the whole pipeline: simulate, pre-process, train, evaluate, plan, throw, report."""
    from mimic.cli.present_policies import training_bar
    from mimic.end_to_end import DemoSettings, check_demo_folder, run_demo

    check_demo_folder(out)
    settings = DemoSettings.quick(seed) if quick else DemoSettings(seed=seed)
    result = run_demo(out, settings, console, train_progress=training_bar)
    console.print(f"[bold green]demo finished[/]: open {result.index}")


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "demo": lambda: demo,
}
