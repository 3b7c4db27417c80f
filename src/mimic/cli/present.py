"""What the command line shows: the two consoles, messages (one line each: an error, a warning, a
report line), progress bars on stderr and the tables the commands print. The commands compute
nothing here; the libraries return results and this module renders them. A ``MimicError`` (and a
missing file, a full disk) becomes one red line on stderr and exit code 1
(:func:`friendly_errors`)."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any, TypeVar

import typer
from rich.console import Console
from rich.markup import escape as rich_escape

from mimic.errors import MimicError

console = Console()
#: soft_wrap: a message is never hard-wrapped at 80 columns when stderr is not a terminal
err_console = Console(stderr=True, soft_wrap=True)

F = TypeVar("F", bound=Callable[..., Any])


def one_line(exc: BaseException | str) -> str:
    """A message as one printable line: wrapped library messages joined, control and binary
    bytes escaped (never dumped raw to the terminal), rich markup escaped."""
    text = " ".join(str(exc).split())
    text = "".join(c if c.isprintable() else ascii(c)[1:-1] for c in text)
    return rich_escape(text)


def error(message: BaseException | str) -> None:
    """``error: MESSAGE`` in red on stderr, as one line."""
    err_console.print(f"[bold red]error:[/] {one_line(message)}", highlight=False)


def warning(message: str) -> None:
    """``warning: MESSAGE`` in yellow on stderr, as one line."""
    err_console.print(f"[yellow]warning:[/] {one_line(message)}", highlight=False)


def say(*lines: str) -> None:
    """Report lines on stdout, printed as written (no wrapping, no highlighting)."""
    for line in lines:
        console.print(line, soft_wrap=True, highlight=False)


def say_plain(text: str) -> None:
    """Text on stdout with rich markup off (TOML, whose ``[section]`` is not a style tag)."""
    console.print(text, soft_wrap=True, highlight=False, markup=False)


def with_file(path: Path, exc: BaseException) -> str:
    """``exc``'s message as ``FILE: reason``: prefixed with ``path`` unless it already starts
    with a file or folder of its own (``robot.toml: ...``, ``dataset/: ...``)."""
    text = str(exc)
    head, sep, _ = text.partition(": ")
    if sep and (Path(head).exists() or (" " not in head and ("/" in head or Path(head).suffix))):
        return text
    return f"{path}: {text}"


def _disk_full(exc: Exception) -> bool:
    """Print a full disk outside an atomic output as one line; False when ``exc`` is not one."""
    from mimic.io_utils import disk_error

    reason = disk_error(exc)
    if reason is None:
        return False
    where = getattr(exc, "filename", None)
    err_console.print(
        f"[bold red]error:[/] {one_line(f'{where}: ' if where else '')}cannot write: "
        f"{one_line(reason)} (outputs appear by rename: nothing half-written is in place)",
        highlight=False,
    )
    return True


def friendly_errors(func: F) -> F:
    """Turn a MimicError (and a missing file) into one red line on stderr and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (MimicError, FileNotFoundError) as exc:
            error(exc)
            raise typer.Exit(1) from None
        except Exception as exc:  # a full disk outside an atomic output: still one line
            if not _disk_full(exc):
                raise
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


@contextlib.contextmanager
def count_progress(
    what: str, total: int | None, last: str | None = None, *, item: str | None = None
) -> Iterator[Callable[..., None]]:
    """A transient bar on stderr while ``total`` items are done (None: the first call says);
    ``last`` is shown once they all are (while the output is written). Yields the
    ``progress(done, total, name=None)`` call; with ``item`` the bar shows ``"{item} {name}"``
    (``threw demo_3``) and the time remaining."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn()]
    columns += [TimeElapsedColumn(), *([TimeRemainingColumn()] if item is not None else [])]
    with Progress(*columns, console=err_console, transient=True) as bar:
        task = bar.add_task(what, total=total)

        def advance(done: int, total: int, name: str | None = None) -> None:
            bar.update(task, completed=done, total=total)
            if item is not None and name is not None:
                bar.update(task, description=f"{item} {name}")
            if done == total and last is not None:
                bar.update(task, description=last)

        yield advance


@contextlib.contextmanager
def stage_progress(first: str) -> Iterator[Callable[[str, float], None]]:
    """A bar on stderr that a long job moves with ``progress(stage description, fraction)``;
    it ends at "done". Yields that call."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=err_console
    ) as bar:
        task = bar.add_task(first, total=1.0)

        def progress(desc: str, frac: float) -> None:
            bar.update(task, description=desc, completed=frac)

        yield progress
        bar.update(task, description="done", completed=1.0)


def rich_table(
    title: str, columns: Sequence[tuple[str, dict[str, Any]]], rows: Iterable[Any]
) -> None:
    """A rich table of ``rows`` under ``title``; each column a (header, rich column keywords)."""
    from rich.table import Table

    table = Table(title=title)
    for header, settings in columns:
        table.add_column(header, **settings)
    for row in rows:
        table.add_row(*row)
    console.print(table)


def fitted_table(headers: list[str], rows: Any, **settings: Any) -> None:
    """A table that fits the console (:func:`mimic.terminal.print_table`)."""
    from mimic.terminal import print_table

    print_table(console, headers, rows, **settings)
