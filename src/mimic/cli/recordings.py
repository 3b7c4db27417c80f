"""Commands on recordings: ``mimic inspect`` (summaries), ``mimic simulate`` (a simulated
session, its options SimConfig's fields) and ``mimic preprocess`` (recordings -> dataset)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import typer

from mimic.cli.arguments import BODIES_HELP, marker_sets
from mimic.cli.present import (
    console,
    count_progress,
    error,
    friendly_errors,
    rich_table,
    say,
    stage_progress,
    warning,
)
from mimic.cli_options import given_settings, model_options
from mimic.errors import MimicError
from mimic.mocap_sim.config import SimConfig

_RECORDINGS = (
    "ROS 1 .bag, ROS 2 bag folder/.db3/.mcap, Motive .csv, paper-layout .csv, Qualisys .tsv, .c3d."
)


@friendly_errors
def inspect_cmd(
    files: list[Path] = typer.Argument(..., help=f"Recording files: {_RECORDINGS}"),
    json_out: bool = typer.Option(
        False, "--json", help="Print one JSON document (a list, one entry per file) instead."
    ),
    z_up: bool = typer.Option(
        False, "--z-up", help="Treat Motive CSV exports as Y-up and convert them to z-up."
    ),
    bodies: list[str] | None = typer.Option(
        None, "--bodies", metavar="NAME=MARKER,MARKER,...", help=BODIES_HELP
    ),
) -> None:
    """Summarise recordings: per body/topic the type, samples, rate, duration, largest gap, NaNs.

    A file that cannot be read prints one error line naming it and the reason; the other files
    are still inspected, and the exit code is 1 if any file failed.
    """
    from mimic.recording.inspect import print_summary, summaries_json

    sets = marker_sets(bodies)
    results = []
    for path in files:
        summary = _summary(path, z_up, sets)
        results.append(summary)
        if not json_out and "error" not in summary:
            print_summary(summary, console)
    if json_out:
        typer.echo(summaries_json(results))
    if any("error" in s for s in results):
        raise typer.Exit(1)


def _summary(path: Path, z_up: bool, sets: dict[str, list[str]] | None) -> dict[str, Any]:
    """The file's summary, or ``{"path", "error"}`` when it cannot be read (its error line
    printed at once: a bad file does not stop the others)."""
    from mimic.recording.inspect import summarize_recording

    try:
        return summarize_recording(path, z_up=z_up, bodies=sets)
    except MimicError as exc:
        error(exc)
        return {"path": str(path), "error": str(exc)}


def simulate_command(model: type[SimConfig] = SimConfig) -> Callable[..., None]:
    """The ``mimic simulate`` command of ``model`` (SimConfig, or a subclass with more settings):
    its options are the model's fields (:mod:`mimic.cli_options`), so a setting is one field."""

    @friendly_errors
    @model_options(model)
    def simulate_cmd(
        ctx: typer.Context,
        out: Path = typer.Argument(
            ...,
            help="Recording to write: .bag (ROS 1), a folder or .db3 (ROS 2), .mcap, .csv "
            "(Motive), .c3d (markers).",
        ),
        force: bool = typer.Option(False, "--force", help="Overwrite OUT if it exists."),
        config: Path | None = typer.Option(
            None,
            "--config",
            "-c",
            help="Simulation TOML (the keys of mimic.mocap_sim.config.SimConfig, [geometry]); "
            "the options given here override it.",
        ),
        **settings: Any,
    ) -> None:
        """Simulate a throwing session as a mocap driver records it, plus OUT.truth.json (truth).

        Settings: the defaults, then --family's, then the --config file's keys, then the options
        given here (every option is a key of the --config file: docs/config.md)."""
        from mimic.cli.present_recordings import describe_truth
        from mimic.config import load_toml_model, override
        from mimic.mocap_sim.files import check_output, session_format, write_session

        top, sections = given_settings(ctx, model)
        cfg = override(load_toml_model(config, model), top, sections)
        check_output(out, force)
        last = f"writing {session_format(out, cfg)}"
        with count_progress("simulating demonstrations", cfg.demos, last) as advance:
            truth = write_session(cfg, out, progress=advance)
        say(describe_truth(truth, out, cfg))

    return simulate_cmd


@friendly_errors
def preprocess_cmd(
    files: list[Path] = typer.Argument(..., help=f"Recordings of one session: {_RECORDINGS}"),
    config: Path | None = typer.Option(
        None, "--config", "-c", help="Session TOML (bodies, resample, split, events, target)."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Dataset folder to write."),
    val_fraction: float = typer.Option(
        0.1, "--val-fraction", min=0.0, max=0.99, help="Share of demonstrations for validation."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the train/validation split."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing dataset at OUT."
    ),
    no_figures: bool = typer.Option(
        False, "--no-figures", help="Skip the per-demonstration figures (faster)."
    ),
    bodies: list[str] | None = typer.Option(
        None,
        "--bodies",
        metavar="NAME=MARKER,MARKER,...",
        help=BODIES_HELP[:-1] + " (sets [bodies] markers).",
    ),
) -> None:
    """Turn recordings into a dataset of demonstrations (events, targets, features)."""
    from mimic.preprocess import load_session_config, preprocess

    cfg = load_session_config(config)
    sets = marker_sets(bodies)
    if sets is not None:  # the option overrides the config's [bodies] markers
        cfg = cfg.model_copy(update={"bodies": cfg.bodies.model_copy(update={"markers": sets})})
    with stage_progress("preprocess") as progress:
        result = preprocess(
            files,
            cfg,
            out=out,
            val_fraction=val_fraction,
            seed=seed,
            overwrite=overwrite,
            figures=not no_figures,
            progress=progress,
        )
    _show_preprocessed(result, out)


def _show_preprocessed(result: Any, out: Path) -> None:
    """The warnings, the table of demonstrations and the summary lines of a preprocess run."""
    from mimic.cli.present_recordings import summary_lines, summary_rows, summary_warnings

    s = result.summary
    for w in summary_warnings(s):
        warning(w)
    columns = [("demonstrations", {}), ("count", {"justify": "right"})]
    rich_table(f"mimic preprocess -> {out}", columns, summary_rows(s))
    dataset_id = None if result.dataset is None else result.dataset.dataset_id
    say(*summary_lines(s, dataset_id, out))


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "inspect": lambda: inspect_cmd,
    "simulate": simulate_command,
    "preprocess": lambda: preprocess_cmd,
}
