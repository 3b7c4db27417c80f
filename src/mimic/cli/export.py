"""Commands that write other tools' formats: ``mimic export`` (LeRobot), ``mimic view`` (rerun)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import typer

from mimic.cli.present import console, friendly_errors


@friendly_errors
def export_cmd(
    dataset: Path = typer.Argument(..., help="Dataset folder (from `mimic preprocess`)."),
    fmt: str = typer.Option(
        "lerobot",
        "--format",
        help="lerobot: a LeRobot dataset (v2.1: parquet episodes + meta/info.json, episodes, "
        "stats), one episode per kept demonstration.",
    ),
    out: Path = typer.Option(..., "--out", help="Folder to write (a new one, or --overwrite)."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing export at --out (mimic's own only)."
    ),
) -> None:
    """Write the kept demonstrations of a dataset as a LeRobot dataset: observation.state (x, y,
    z, quaternion, release), action (the next step's), observation.target, fps = the dataset's
    rate, train and val as episode ranges."""
    from mimic.errors import InputError
    from mimic.export import export_lerobot

    if fmt != "lerobot":
        raise InputError(f"--format {fmt!r}: the formats are: lerobot")
    done = export_lerobot(dataset, out, overwrite=overwrite)
    console.print(
        f"wrote {done.path}: {done.n_episodes} episodes, {done.n_frames} frames at {done.fps} fps "
        f"(splits {', '.join(f'{k} {v}' for k, v in done.splits.items())})",
        soft_wrap=True,
        highlight=False,
    )


@friendly_errors
def view_cmd(
    source: Path = typer.Argument(
        ..., help="A recording file, a dataset folder or a TRAJ.json (told apart by content)."
    ),
    out: Path = typer.Option(..., "--out", help="The rerun file to write (FILE.rrd)."),
) -> None:
    """Log bodies and their trails, demonstrations with their events and targets, or the planned
    arm (FK), its release and the bottle's flight, on one timeline, to a rerun file (open it with
    `rerun FILE.rrd`; needs the extra: .venv/bin/python -m pip install -e '.[rerun]')."""
    from mimic.export.rrd import write_rrd

    done = write_rrd(source, out)
    console.print(
        f"wrote {done.path}: {done.kind}, {len(done.entities)} entities over "
        f"{done.duration_s:.2f} s (open it with: rerun {done.path})",
        soft_wrap=True,
        highlight=False,
    )


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "export": lambda: export_cmd,
    "view": lambda: view_cmd,
}
