"""The ``mimic`` command line: one Typer app whose commands live in one module per command group
(``recordings``, ``policies``, ``sweeps``, ``robot``, ``export``, ``demo``); what they show is
rendered by :mod:`mimic.cli.present`. A command is built only when it runs or shows its help
(its module's ``BUILDERS`` entry; a command whose options come from a config model imports the
model then), so ``mimic --help`` imports no command module and one command's help only what
that command needs: :data:`COMMANDS` names each command's module and its one-line help."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator, Mapping
from typing import Any

import typer
import typer.main
from typer import _click as click
from typer.core import TyperGroup

from mimic import __version__
from mimic.cli.present import console, err_console, friendly_errors, one_line

#: command -> (module under mimic.cli, one-line help), in the order ``mimic --help`` lists them
COMMANDS: dict[str, tuple[str, str]] = {
    "inspect": ("recordings", "Summarise recordings: bodies, rates, gaps, NaNs, clock."),
    "simulate": ("recordings", "Simulate a throwing session (recording + truth file)."),
    "preprocess": ("recordings", "Turn recordings into a dataset of demonstrations."),
    "train": ("policies", "Train a policy (MLP, GRU) on a dataset."),
    "rollout": ("policies", "Roll a policy out to a target: a Cartesian plan CSV."),
    "evaluate": ("policies", "Metrics of a policy on a dataset split (paper 5.5)."),
    "sweep": ("sweeps", "Train and evaluate every run of a sweep spec."),
    "report": ("sweeps", "Comparison figures and index.html of a sweep."),
    "plan": ("robot", "Plan a UR joint trajectory for a plan CSV (TRAJ.json)."),
    "place": ("robot", "Propose where to put the robot base for a session."),
    "sim-throw": ("robot", "Throw the bottle in MuJoCo and report the landing."),
    "export": ("export", "Write a dataset in another tool's format (LeRobot)."),
    "view": ("export", "Write a recording, dataset or TRAJ.json as a rerun .rrd file."),
    "demo": ("demo", "Run the whole pipeline and write an HTML report."),
}


def load_command(name: str) -> click.Command:
    """The click command ``name``, built from its group module's builder (imported now)."""
    module = importlib.import_module(f"mimic.cli.{COMMANDS[name][0]}")
    one = typer.Typer(rich_markup_mode=None)
    one.command(name)(module.BUILDERS[name]())
    command = typer.main.get_group(one).commands[name]
    command.short_help = COMMANDS[name][1]
    return command


class _LazyCommands(Mapping[str, click.Command]):
    """The app's commands by name; each built on first use (:func:`load_command`)."""

    def __init__(self) -> None:
        self._built: dict[str, click.Command] = {}

    def __getitem__(self, name: str) -> click.Command:
        if name not in COMMANDS:
            raise KeyError(name)
        if name not in self._built:
            self._built[name] = load_command(name)
        return self._built[name]

    def __iter__(self) -> Iterator[str]:
        return iter(COMMANDS)

    def __len__(self) -> int:
        return len(COMMANDS)


class LazyGroup(TyperGroup):
    """Typer's group with :class:`_LazyCommands`: the command list comes from :data:`COMMANDS`
    without importing any command's module."""

    def __init__(self, **attrs: Any) -> None:
        super().__init__(**attrs)
        self.commands = _LazyCommands()  # type: ignore[assignment]

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The ``Commands:`` section from :data:`COMMANDS` (no module imported)."""
        rows = [(name, help_text) for name, (_, help_text) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


app = typer.Typer(
    name="mimic",
    cls=LazyGroup,
    help="Teach a UR5e robot to throw from motion-capture demonstrations.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # click's plain help: whole words at any width, and `[robot]` / `[geometry]` printed as
    # written (rich markup would swallow them as style tags)
    rich_markup_mode=None,
)


def _version_callback(value: bool) -> None:
    if value:
        print(f"mimic {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version."
    ),
) -> None:
    """Teach a UR5e robot to throw from motion-capture demonstrations."""


__all__ = ["COMMANDS", "app", "console", "err_console", "friendly_errors", "one_line"]


def __getattr__(name: str) -> Any:
    """``simulate_command`` (tests build the command of a SimConfig subclass with it), imported
    on use like every command group."""
    if name == "simulate_command":
        return importlib.import_module("mimic.cli.recordings").simulate_command
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
