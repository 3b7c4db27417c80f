"""The ``mimic`` command line: one Typer app; each command parses arguments and calls one library
function. Errors a user can act on (MimicError) are printed as one line with a non-zero exit."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console

from mimic import __version__
from mimic.errors import MimicError

app = typer.Typer(
    name="mimic",
    help="Teach a UR5e robot to throw from motion-capture demonstrations.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
console = Console()
err_console = Console(stderr=True)

F = TypeVar("F", bound=Callable[..., Any])


def friendly_errors(func: F) -> F:
    """Turn a MimicError (and a missing file) into one red line on stderr and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (MimicError, FileNotFoundError) as exc:
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


def _version_callback(value: bool) -> None:
    if value:
        console.print(f"mimic {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version."
    ),
) -> None:
    """Teach a UR5e robot to throw from motion-capture demonstrations."""


# --- Recordings (mimic.recording) -------------------------------------------------------------


@app.command("inspect")
@friendly_errors
def inspect_cmd(
    files: list[Path] = typer.Argument(
        ..., help="Recording files: ROS 1 .bag, ROS 2 bag folder/.db3/.mcap, Motive .csv, .c3d."
    ),
    json_out: bool = typer.Option(
        False, "--json", help="Print one JSON document (a list, one entry per file) instead."
    ),
    z_up: bool = typer.Option(
        False, "--z-up", help="Treat Motive CSV exports as Y-up and convert them to z-up."
    ),
) -> None:
    """Summarise recordings: per body/topic the type, samples, rate, duration, largest gap, NaNs.

    A file that cannot be read prints one error line and the others are still inspected; the exit
    code is 1 if any file failed.
    """
    import json

    from mimic.io_utils import _finite
    from mimic.recording.inspect import print_summary, summarize_recording

    results: list[dict[str, Any]] = []
    failed = 0
    for path in files:
        try:
            summary = summarize_recording(path, z_up=z_up)
        except MimicError as exc:
            failed += 1
            err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
            results.append({"path": str(path), "error": str(exc)})
            continue
        results.append(summary)
        if not json_out:
            print_summary(summary, console)
    if json_out:
        typer.echo(json.dumps(_finite(results), indent=2))
    if failed:
        raise typer.Exit(1)


# --- Simulated sessions (mimic.simulate) ------------------------------------------------------

# --- Pre-processing (mimic.demos) -------------------------------------------------------------

# --- Policies (mimic.policies) ----------------------------------------------------------------


@app.command("train")
@friendly_errors
def train_cmd(
    dataset: Path = typer.Argument(..., help="Dataset folder written by `mimic preprocess`."),
    model: str = typer.Option("gru", "--model", help="Architecture: mlp, gru (or lstm)."),
    hidden: int = typer.Option(256, "--hidden", help="Hidden width (paper: 128-1024 MLP, 128-512 GRU)."),
    epochs: int = typer.Option(200, "--epochs", help="Training epochs."),
    lr: float | None = typer.Option(
        None, "--lr", help="Adam learning rate [default: mlp 1e-4, gru 1e-3]."
    ),
    batch_size: int | None = typer.Option(
        None, "--batch-size", help="Batch size [default: mlp 64 transitions, gru 32 demos]."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the initial weights and the shuffling."),
    no_time_signal: bool = typer.Option(
        False, "--no-time-signal", help="Train without the time-signal input (column t)."
    ),
    absolute: bool = typer.Option(
        False,
        "--absolute",
        help="Predict the next pose itself instead of the step-to-step change (residual).",
    ),
    val_every: int = typer.Option(5, "--val-every", help="Epochs between validation losses."),
    threads: int | None = typer.Option(
        None, "--threads", help="CPU threads for training [default: torch's setting]."
    ),
    device: str = typer.Option("auto", "--device", help="auto (GPU when available), cpu or cuda."),
    out: Path = typer.Option(..., "--out", help="Run folder to write (weights, run.json, losses)."),
) -> None:
    """Train a policy on a dataset's train split; validation loss on its val split.

    Writes RUN/weights.safetensors, RUN/run.json, RUN/loss.csv and RUN/loss.png.
    """
    from mimic.policies import TrainConfig, train

    cfg = TrainConfig(
        model=model,
        hidden=hidden,
        epochs=epochs,
        lr=lr,
        batch_size=batch_size,
        seed=seed,
        time_signal=not no_time_signal,
        residual=not absolute,
        device=device,
        val_every=val_every,
        threads=threads,
    )
    res = train(dataset, cfg, out)
    val = "-" if res.final_val_loss is None else f"{res.final_val_loss:.4g}"
    console.print(
        f"trained {model} in {res.train_seconds:.1f} s: train loss {res.final_train_loss:.4g}, "
        f"val loss {val} -> {res.run_dir}"
    )


@app.command("rollout")
@friendly_errors
def rollout_cmd(
    run: Path = typer.Argument(..., help="Run folder written by `mimic train`."),
    target: tuple[float, float, float] = typer.Option(
        ..., "--target", help="Target x y z in metres, relative to the motion start."
    ),
    start_orientation: tuple[float, float, float, float] | None = typer.Option(
        None,
        "--start-orientation",
        help="Start quaternion qx qy qz qw [default: mean start of the training demos].",
    ),
    steps: int | None = typer.Option(
        None, "--steps", help="Steps to generate at 100 Hz [default: longest training demo]."
    ),
    out: Path = typer.Option(..., "--out", help="Plan CSV to write (time, pose, release, target)."),
) -> None:
    """Generate a Cartesian plan for one target by rolling the policy out autoregressively."""
    from mimic.plan import write_plan_csv
    from mimic.policies import load

    policy = load(run)
    try:
        plan = policy.plan(target, start_orientation, steps)
    except ValueError as exc:
        raise MimicError(f"{run}: {exc}") from None
    write_plan_csv(plan, out)
    k = plan.release_index()
    rel = "never released" if k is None else f"release at {plan.times[k]:.2f} s (step {k})"
    console.print(f"{len(plan)} waypoints, {rel} -> {out}")


# --- Evaluation, sweeps, reports (mimic.evaluation) -------------------------------------------

# --- Robot planning and simulation (mimic.robot, mimic.sim) -----------------------------------

# --- Whole pipeline (mimic.pipeline) ----------------------------------------------------------


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
