"""The ``mimic`` command line: one Typer app; each command parses arguments and calls one library
function. Errors a user can act on (MimicError) are printed as one line with a non-zero exit."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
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

# --- Simulated sessions (mimic.simulate) ------------------------------------------------------

# --- Pre-processing (mimic.demos) -------------------------------------------------------------

# --- Policies (mimic.policies) ----------------------------------------------------------------

# --- Evaluation, sweeps, reports (mimic.evaluation) -------------------------------------------

# --- Robot planning and simulation (mimic.robot, mimic.sim) -----------------------------------

# --- Whole pipeline (mimic.pipeline) ----------------------------------------------------------


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
