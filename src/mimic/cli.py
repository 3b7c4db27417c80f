"""The ``mimic`` command line: one Typer app; each command parses arguments and calls one library
function. Errors a user can act on (MimicError) are printed as one line with a non-zero exit."""

from __future__ import annotations

import contextlib
import functools
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, TypeVar, cast

import typer
from rich.console import Console
from rich.markup import escape as rich_escape

from mimic import __version__
from mimic.cli_options import given_settings, model_options
from mimic.errors import ConfigError, MimicError
from mimic.mocap_sim.config import SimConfig

app = typer.Typer(
    name="mimic",
    help="Teach a UR5e robot to throw from motion-capture demonstrations.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # click's plain help: whole words at any width, and `[robot]` / `[geometry]` printed as
    # written (rich markup would swallow them as style tags)
    rich_markup_mode=None,
)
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


def friendly_errors(func: F) -> F:
    """Turn a MimicError (and a missing file) into one red line on stderr and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except (MimicError, FileNotFoundError) as exc:
            err_console.print(f"[bold red]error:[/] {one_line(exc)}", highlight=False)
            raise typer.Exit(1) from None
        except Exception as exc:  # a full disk outside an atomic output: still one line
            from mimic.io_utils import disk_error

            reason = disk_error(exc)
            if reason is None:
                raise
            where = getattr(exc, "filename", None)
            err_console.print(
                f"[bold red]error:[/] {one_line(f'{where}: ' if where else '')}cannot write: "
                f"{one_line(reason)} (outputs appear by rename: nothing half-written is in place)",
                highlight=False,
            )
            raise typer.Exit(1) from None

    return wrapper  # type: ignore[return-value]


#: The options of each command that set a config key, by the command's config model (a stage of
#: ``mimic.config.config_models()``): option name -> key ("section.key" in a nested section;
#: "!key": the flag is the key's negation). A given option overrides the config file's value;
#: tests/test_config_models.py checks that every such option's default is the model's.
OPTION_KEYS: dict[str, tuple[str, dict[str, str]]] = {
    "train": (
        "train",
        {
            "model": "model",
            "hidden": "hidden",
            "epochs": "epochs",
            "lr": "lr",
            "batch_size": "batch_size",
            "seed": "seed",
            "no_time_signal": "!time_signal",
            "absolute": "!residual",
            "input_noise": "input_noise",
            "physics_weight": "physics_weight",
            "val_every": "val_every",
            "select": "select",
            "patience": "patience",
            "threads": "threads",
            "device": "device",
            "precision": "precision",
        },
    ),
    "evaluate": (
        "evaluate",
        {
            "split": "split",
            "robot": "robot_chain",
            "gripper_delay": "robot.gripper_delay_s",
            "gripper_jitter": "robot.gripper_jitter_s",
            "seed": "robot.seed",
            "robot_max": "robot.max_throws",
            "sim_drag": "robot.sim_drag",
        },
    ),
    "sim-throw": (
        "scene",
        {
            "gripper_delay": "gripper.delay_s",
            "gripper_jitter": "gripper.jitter_s",
            "seed": "gripper.seed",
        },
    ),
    "plan": ("robot", {"scale_to_fit": "timing.scale_to_fit"}),
}


def _options(
    ctx: typer.Context, command: str, every: bool = False
) -> tuple[dict[str, Any], dict[str, dict[str, Any]]]:
    """The config keys ``command``'s options set (OPTION_KEYS): (top-level keys, {section: keys}).
    Only the options given on the command line (and not None), unless ``every``."""
    given = _given(ctx)
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {}
    for name, key in OPTION_KEYS[command][1].items():
        value = ctx.params[name]
        if not every and (not given(name) or value is None):
            continue
        if key.startswith("!"):
            key, value = key[1:], not value
        section, _, leaf = key.rpartition(".")
        (sections.setdefault(section, {}) if section else top)[leaf] = value
    return top, sections


def _numbers_callback(names: str, example: str) -> Callable[[Any, Any, Any], Any]:
    """A callback for an option of several numbers (``--target X Y Z``): the values arrive as
    strings and become floats here, so that a comma list or a missing number gets a message that
    says how to write them instead of "unable to parse string as a number"."""
    n = len(names.split())

    def parse(ctx: Any, param: Any, value: Any) -> tuple[float, ...] | None:
        if value is None:
            return None
        opt = param.opts[0] if param is not None and param.opts else "option"
        how = f"{opt} takes {n} numbers separated by spaces ({opt} {example})"
        items = [str(v) for v in value]
        commas = [v for v in items if "," in v]
        if commas:
            raise typer.BadParameter(
                f"{how}, not commas: {commas[0]!r} is one argument; "
                f"write {opt} {' '.join(commas[0].replace(',', ' ').split())}"
            )
        options = [v for v in items if v.startswith("--")]
        if options:
            raise typer.BadParameter(
                f"{how}; got {' '.join(items)!r}: {options[0]} was taken as a number "
                f"(fewer than {n} numbers were given)"
            )
        out = []
        for v in items:
            try:
                out.append(float(v))
            except ValueError:
                raise typer.BadParameter(f"{how}; {v!r} is not a number") from None
        return tuple(out)

    return parse


def _given(ctx: typer.Context) -> Callable[[str], bool]:
    """``given(name)``: was option ``name`` given on the command line (not left at its default)?
    A given option overrides the config file; one left alone leaves the file's value."""

    def given(name: str) -> bool:
        source = ctx.get_parameter_source(name)  # click's ParameterSource (typer vendors click)
        return source is not None and getattr(source, "name", "") not in ("DEFAULT", "DEFAULT_MAP")

    return given


def _with_file(path: Path, exc: BaseException) -> str:
    """``exc``'s message as ``FILE: reason``: prefixed with ``path`` unless it already starts
    with a file or folder of its own (``robot.toml: ...``, ``dataset/: ...``)."""
    text = str(exc)
    head, sep, _ = text.partition(": ")
    if sep and (Path(head).exists() or (" " not in head and ("/" in head or Path(head).suffix))):
        return text
    return f"{path}: {text}"


def _marker_sets(specs: list[str] | None) -> dict[str, list[str]] | None:
    """``--bodies NAME=MARKER,MARKER,...`` (repeated) as {name: [marker labels]}; a bad one is a
    usage error that shows the form."""
    if not specs:
        return None
    sets: dict[str, list[str]] = {}
    for spec in specs:
        name, eq, labels = spec.partition("=")
        markers = [m.strip() for m in labels.split(",") if m.strip()]
        if not eq or not name.strip() or len(markers) < 3:
            raise typer.BadParameter(
                f"{spec!r}: write NAME=MARKER,MARKER,MARKER (a body needs three or more markers, "
                "separated by commas, no spaces), e.g. --bodies Tool=T1,T2,T3",
                param_hint="--bodies",
            )
        if name.strip() in sets:
            raise typer.BadParameter(f"body {name.strip()!r} given twice", param_hint="--bodies")
        sets[name.strip()] = markers
    return sets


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


@app.command("inspect", short_help="Summarise recordings: bodies, rates, gaps, NaNs, clock.")
@friendly_errors
def inspect_cmd(
    files: list[Path] = typer.Argument(
        ...,
        help="Recording files: ROS 1 .bag, ROS 2 bag folder/.db3/.mcap, Motive .csv, paper-layout "
        ".csv, Qualisys .tsv, .c3d.",
    ),
    json_out: bool = typer.Option(
        False, "--json", help="Print one JSON document (a list, one entry per file) instead."
    ),
    z_up: bool = typer.Option(
        False, "--z-up", help="Treat Motive CSV exports as Y-up and convert them to z-up."
    ),
    bodies: list[str] | None = typer.Option(
        None,
        "--bodies",
        metavar="NAME=MARKER,MARKER,...",
        help="A rigid body fitted to named markers (C3D, Qualisys 3D TSV), for files whose "
        "markers have no 'Subject:' prefix; repeat for several bodies.",
    ),
) -> None:
    """Summarise recordings: per body/topic the type, samples, rate, duration, largest gap, NaNs.

    A file that cannot be read prints one error line naming it and the reason; the other files
    are still inspected, and the exit code is 1 if any file failed.
    """
    from mimic.recording.inspect import print_summary, summaries_json, summarize_recording

    sets = _marker_sets(bodies)
    results: list[dict[str, Any]] = []
    failed = 0
    for path in files:
        try:
            summary = summarize_recording(path, z_up=z_up, bodies=sets)
        except MimicError as exc:
            failed += 1
            err_console.print(f"[bold red]error:[/] {one_line(exc)}", highlight=False)
            results.append({"path": str(path), "error": str(exc)})
            continue
        results.append(summary)
        if not json_out:
            print_summary(summary, console)
    if json_out:
        typer.echo(summaries_json(results))
    if failed:
        raise typer.Exit(1)


# --- Simulated sessions (mimic.mocap_sim) ------------------------------------------------------


@contextlib.contextmanager
def _demo_progress(total: int, last: str) -> Iterator[Callable[[int, int], None]]:
    """A transient bar on stderr while ``total`` demonstrations are simulated; ``last`` is shown
    once they all are (while the file is written). Yields the ``progress(done, total)`` call."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=err_console,
        transient=True,
    ) as bar:
        task = bar.add_task("simulating demonstrations", total=total)

        def advance(done: int, total: int) -> None:
            bar.update(task, completed=done)
            if done == total:
                bar.update(task, description=last)

        yield advance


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
        from mimic.config import load_toml_model, override
        from mimic.mocap_sim.files import (
            check_output,
            describe_truth,
            session_format,
            write_session,
        )

        top, sections = given_settings(ctx, model)
        cfg = override(load_toml_model(config, model), top, sections)
        check_output(out, force)
        with _demo_progress(cfg.demos, f"writing {session_format(out, cfg)}") as advance:
            truth = write_session(cfg, out, progress=advance)
        console.print(describe_truth(truth, out, cfg), highlight=False, soft_wrap=True)

    return simulate_cmd


app.command("simulate", short_help="Simulate a throwing session (recording + truth file).")(
    simulate_command()
)


# --- Pre-processing (mimic.preprocess) ------------------------------------------------------------


@app.command("preprocess", short_help="Turn recordings into a dataset of demonstrations.")
@friendly_errors
def preprocess_cmd(
    files: list[Path] = typer.Argument(
        ...,
        help="Recordings of one session: .bag, ROS 2 bag folder/.db3/.mcap, Motive .csv, "
        "paper-layout .csv, Qualisys .tsv, .c3d.",
    ),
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
        help="A rigid body fitted to named markers (C3D, Qualisys 3D TSV), for files whose "
        "markers have no 'Subject:' prefix; repeat for several bodies (sets [bodies] markers).",
    ),
) -> None:
    """Turn recordings into a dataset of demonstrations (events, targets, features)."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from mimic.preprocess import load_session_config, preprocess
    from mimic.preprocess.summary import summary_lines, summary_rows, summary_warnings

    cfg = load_session_config(config)
    sets = _marker_sets(bodies)
    if sets is not None:  # the option overrides the config's [bodies] markers
        cfg = cfg.model_copy(update={"bodies": cfg.bodies.model_copy(update={"markers": sets})})
    with Progress(
        TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=err_console
    ) as bar:
        task = bar.add_task("preprocess", total=1.0)

        def progress(desc: str, frac: float) -> None:
            bar.update(task, description=desc, completed=frac)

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
        bar.update(task, description="done", completed=1.0)
    s = result.summary
    for w in summary_warnings(s):
        err_console.print(f"[yellow]warning:[/] {one_line(w)}", highlight=False)
    table = Table(title=f"mimic preprocess -> {out}")
    table.add_column("demonstrations")
    table.add_column("count", justify="right")
    for row in summary_rows(s):
        table.add_row(*row)
    console.print(table)
    dataset_id = None if result.dataset is None else result.dataset.dataset_id
    for line in summary_lines(s, dataset_id, out):
        console.print(line, highlight=False, soft_wrap=True)


# --- Policies (mimic.policies) ----------------------------------------------------------------


def _arch_settings(items: list[str]) -> dict[str, Any]:
    """``--arch KEY=VALUE`` options as a dict (values read as JSON numbers/booleans, else text)."""
    import json

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"--arch {item!r}: expected KEY=VALUE")
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


@app.command("train", short_help="Train a policy (MLP, GRU) on a dataset.")
@friendly_errors
def train_cmd(
    ctx: typer.Context,
    dataset: Path = typer.Argument(..., help="Dataset folder written by `mimic preprocess`."),
    model: str = typer.Option(
        "gru",
        "--model",
        help="Architecture: mlp, gru, transformer, gru-velocity (velocity actions) or lstm.",
    ),
    hidden: int = typer.Option(
        256, "--hidden", help="Hidden width (paper: 128-1024 MLP, 128-512 GRU)."
    ),
    arch_options: list[str] = typer.Option(
        [],
        "--arch",
        help="An architecture's own setting KEY=VALUE (repeatable), e.g. --arch layers=2 for "
        "the transformer (docs/training.md lists them).",
    ),
    epochs: int = typer.Option(200, "--epochs", help="Training epochs."),
    lr: float | None = typer.Option(
        None, "--lr", help="Adam learning rate (default: mlp 1e-4, gru 1e-3)."
    ),
    batch_size: int | None = typer.Option(
        None, "--batch-size", help="Batch size (default: mlp 64 transitions, gru 32 demos)."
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
    input_noise: float = typer.Option(
        0.02,
        "--input-noise",
        help="Gaussian noise on the pose inputs during training, in input standard deviations "
        "(targets corrected, so the policy learns to steer back). 0 = off, as in the paper.",
    ),
    physics_weight: float = typer.Option(
        0.0,
        "--physics-weight",
        help="Weight (1/m) of the physics term: how far each demo's predicted release state "
        "lands from its target (m), flown with the dataset's drag. 0 = off.",
    ),
    val_every: int = typer.Option(5, "--val-every", help="Epochs between validation losses."),
    select: str = typer.Option(
        "val_loss",
        "--select",
        help="Weights the run ships: the validation epoch with the lowest val_loss or "
        "target_miss (m), or the last epoch (last).",
    ),
    patience: int | None = typer.Option(
        None,
        "--patience",
        help="Stop when the selected score has not improved for this many epochs.",
    ),
    threads: int = typer.Option(
        1, "--threads", help="CPU threads for training (1 is fastest for these small models)."
    ),
    device: str = typer.Option("auto", "--device", help="auto (GPU when available), cpu or cuda."),
    precision: str = typer.Option(
        "fp32",
        "--precision",
        help="fp32, bf16 (forward pass in bfloat16; weights, optimizer and loss fp32) or auto "
        "(bf16 where the CPU has bf16 matrix units and batches of 256 or more).",
    ),
    out: Path = typer.Option(..., "--out", help="Run folder to write (weights, run.json, losses)."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing run folder at OUT (and its evaluation)."
    ),
) -> None:
    """Train a policy on a dataset's train split; validation loss on its val split.

    Writes RUN/weights.safetensors, RUN/run.json, RUN/loss.csv and RUN/loss.png.
    """
    from mimic.evaluation.scoring import scorer_for
    from mimic.policies import TrainConfig, train

    cfg = TrainConfig(**_options(ctx, "train", every=True)[0], arch=_arch_settings(arch_options))
    res = train(dataset, cfg, out, overwrite=overwrite, scorer=scorer_for(cfg.select))
    console.print(res.describe(cfg.model))


@app.command("rollout", short_help="Roll a policy out to a target: a Cartesian plan CSV.")
@friendly_errors
def rollout_cmd(
    run: Path = typer.Argument(..., help="Run folder written by `mimic train`."),
    target: tuple[str, str, str] = typer.Option(
        ...,
        "--target",
        metavar="X Y Z",
        callback=_numbers_callback("X Y Z", "-1.6 0.1 -1.0"),
        help="Target x y z in metres, relative to the motion start.",
    ),
    start_orientation: tuple[str, str, str, str] | None = typer.Option(
        None,
        "--start-orientation",
        metavar="QX QY QZ QW",
        callback=_numbers_callback("QX QY QZ QW", "0 0 0 1"),
        help="Start quaternion qx qy qz qw (default: mean start of the training demos).",
    ),
    steps: int | None = typer.Option(
        None,
        "--steps",
        help="Steps to generate, at the training dataset's rate (default: longest demo).",
    ),
    out: Path = typer.Option(..., "--out", help="Plan CSV to write (time, pose, release, target)."),
    precision: str = typer.Option(
        "auto",
        "--precision",
        help="auto (bf16 for batches of 256 or more where the CPU has bf16 matrix units and "
        "the drift check holds, else fp32: a single plan runs fp32), fp32 or bf16 (the "
        "network's products in bfloat16; pose and state fp32).",
    ),
    force: bool = typer.Option(
        False,
        "--force",
        help="Roll out for a target far outside the training targets' range anyway.",
    ),
) -> None:
    """Generate a Cartesian plan for one target by rolling the policy out autoregressively.

    A target outside the range of the training targets (run.json) by more than 5 cm is warned
    about; one more than 0.5 m outside it is refused unless --force."""
    from mimic.io_utils import check_output_file
    from mimic.plan import write_plan_csv
    from mimic.policies import load
    from mimic.policies.rollout import check_target, describe_plan

    check_output_file(out)
    policy = load(run, precision=precision)
    xyz = cast(tuple[float, float, float], target)  # floats: _numbers_callback converted them
    quat = cast("tuple[float, float, float, float] | None", start_orientation)
    warning = check_target(policy, xyz, run, force)
    if warning is not None:
        err_console.print(f"[yellow]warning:[/] {rich_escape(warning)}", highlight=False)
    try:
        plan = policy.plan(xyz, quat, steps)
    except ValueError as exc:  # InputError: a bad target, start orientation or step count
        raise MimicError(f"{run}: {exc}") from None
    write_plan_csv(plan, out)
    console.print(describe_plan(plan, out))


# --- Evaluation, sweeps, reports (mimic.evaluation) -------------------------------------------


@app.command("evaluate", short_help="Metrics of a policy on a dataset split (paper 5.5).")
@friendly_errors
def evaluate_cmd(
    ctx: typer.Context,
    run: Path = typer.Argument(..., help="Run folder written by `mimic train`."),
    dataset: Path = typer.Option(..., "--dataset", help="Dataset folder to evaluate on."),
    split: str = typer.Option(
        "val", "--split", help="Demonstrations to roll out: train, val or all."
    ),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="metrics.json to write (a per-demo CSV <stem>_per_demo.csv goes beside it).",
    ),
    robot: bool = typer.Option(
        False,
        "--robot",
        help="Also run the whole chain: plan every rollout with --method throw (the dataset's "
        "drag and object offset), throw it in MuJoCo, report the landing miss (metrics.json "
        "'robot'). About 1-3 s per throw.",
    ),
    robot_config: Path | None = typer.Option(
        None, "--robot-config", help="--robot: robot config TOML (default: built-in defaults)."
    ),
    robot_max: int | None = typer.Option(
        None, "--robot-max", min=1, help="--robot: throw only the first N demos of the split."
    ),
    gripper_delay: float = typer.Option(
        0.03, "--gripper-delay", help="--robot: gripper opening delay after the trigger (s)."
    ),
    gripper_jitter: float = typer.Option(
        0.0, "--gripper-jitter", help="--robot: standard deviation of the delay (s); 0 = none."
    ),
    seed: int = typer.Option(0, "--seed", help="--robot: seed of the jitter (+ demo index)."),
    sim_drag: str = typer.Option(
        "demo",
        "--sim-drag",
        help="--robot: drag of the MuJoCo bottle: 'demo' (each demo's measured k; the planner "
        "aims with the session's median), 'session' (the planner's k) or 'mujoco' (built-in).",
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        "-c",
        help="Evaluation TOML (split, robot_chain, [robot] of mimic.evaluation.config."
        "EvalConfig); the options given here override it.",
    ),
) -> None:
    """Roll the policy out from every demonstration's start and compare (paper Section 5.5):
    global (Eq. 19), stepwise (Eq. 20) and throw (Eq. 21-25) metrics, plus the robust throw
    metrics (throw_error_robust, target_miss: bottle point, local-polynomial release velocity,
    the session's drag). --robot adds the whole chain: plan, MuJoCo throw, landing miss."""
    import contextlib

    from mimic.config import override
    from mimic.evaluation import evaluate, write_result
    from mimic.evaluation.config import load_eval_config
    from mimic.evaluation.evaluate import per_demo_path
    from mimic.evaluation.robot_chain import format_summary, rich_progress
    from mimic.io_utils import check_output_file
    from mimic.terminal import print_table

    if out is not None:  # before any rollout: both outputs must be writable files
        check_output_file(out)
        check_output_file(per_demo_path(out))
    cfg = load_eval_config(config)
    top, sections = _options(ctx, "evaluate")
    chain = sections.get("robot", {})
    if robot_config is not None:
        from mimic.robot import load_robot_config

        chain["config"] = load_robot_config(robot_config)
    cfg = override(cfg, top, {"robot": chain})
    opts = cfg.robot if cfg.robot_chain else None
    bar: Any = contextlib.nullcontext(None)
    if opts is not None:
        bar = rich_progress(err_console, opts.max_throws)
    with bar as advance:
        res = evaluate(run, dataset, cfg.split, robot=opts, progress=advance)
    for w in res.warnings:  # another dataset than the run's (mimic.evaluation.dataset_check)
        err_console.print(f"[yellow]warning:[/] {rich_escape(w)}", highlight=False, soft_wrap=True)
    console.print(rich_escape(res.info["dataset_check"]), highlight=False, soft_wrap=True)
    physics = res.describe_physics()
    if physics is not None:
        console.print(physics, highlight=False, soft_wrap=True)
    print_table(
        console,
        ["metric", "value", "unit"],
        res.metric_rows(),
        title=f"{cfg.split} split, {res.n_demos} demos",
        left=(0, 2),
        notes=res.infinite_reasons(),
    )
    if res.robot is not None:
        for line in format_summary(res.robot.summary):
            console.print(line, highlight=False, soft_wrap=True)
    if out is not None:
        metrics_path, csv_path = write_result(res, out)
        console.print(f"-> {metrics_path}, {csv_path}")


@app.command("sweep", short_help="Train and evaluate every run of a sweep spec.")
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
    from mimic.evaluation.sweep import plan_sweep, run_sweep
    from mimic.evaluation.sweep.describe import (
        check_settings,
        describe_summary,
        dry_run_line,
        dry_run_rows,
    )

    if dry_run:
        from rich.table import Table

        plan = plan_sweep(spec, out)
        table = Table(title=f"sweep {plan.spec.name}")
        table.add_column("run", no_wrap=True)
        table.add_column("settings that vary", overflow="fold")
        table.add_column("state", no_wrap=True)
        for row in dry_run_rows(plan):
            table.add_row(*row)
        console.print(table)
        console.print(dry_run_line(plan))
        return
    check_settings(spec, plan_sweep(spec, out))  # every run's settings before any work
    summary = run_sweep(
        spec, out, backend=backend, workers=workers, threads=threads, address=address
    )
    for f in summary.failures:
        err_console.print(f"[red]failed[/] {f.get('run_id')}: {f.get('error')}", highlight=False)
    console.print(describe_summary(summary))
    if summary.n_failed:
        raise typer.Exit(1)


@app.command("report", short_help="Comparison figures and index.html of a sweep.")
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
    from mimic.terminal import print_table

    table = load_table(sweep_dir)
    check_results_table(table, sweep_dir)  # one line, before any figure
    index = make_report(sweep_dir, out, metric=metric, overwrite=overwrite if out else None)
    seeds = seed_terminal_table(table)
    if seeds is not None:
        headers, rows, notes = seeds
        print_table(
            console,
            headers,
            rows,
            title="Mean ± sd over seeds per setting (validation)",
            key=2,
            left=(1,),
            notes=[*notes, "A difference smaller than about two sd is within seed noise."],
        )
    console.print(f"report -> {index}")


# --- Robot planning and simulation (mimic.robot, mimic.robot_sim) --------------------------------


@app.command("plan", short_help="Plan a UR joint trajectory for a plan CSV (TRAJ.json).")
@friendly_errors
def plan_cmd(
    plan_csv: Path = typer.Argument(
        ..., help="Cartesian plan CSV (from `mimic rollout`, or a demonstration)."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="Robot config TOML (README 'Robot'); default: built-in defaults."
    ),
    method: str | None = typer.Option(
        None,
        "--method",
        help="Timing: 'throw' (searches the release state whose drag flight lands on the "
        "target; the default for a plan with a target), or the paper's 'retime' (TOPP-RA "
        "time-optimal, stretched to the demonstrated duration) and 'exact' (every waypoint at "
        "its own time stamp), which copy the human's timing and land short (their predicted "
        "miss is printed). Default: the config's timing.method when the config sets it.",
    ),
    scale_to_fit: bool = typer.Option(
        False,
        "--scale-to-fit",
        help="exact: when the demonstrated timing breaks a limit, slow it down uniformly by the "
        "smallest factor that fits instead of refusing.",
    ),
    out: Path = typer.Option(..., "--out", help="Write the joint trajectory here (TRAJ.json)."),
    urscript_path: Path | None = typer.Option(
        None, "--urscript", help="Also write a URScript program (servoj stream) here."
    ),
    ros2_bag: Path | None = typer.Option(
        None,
        "--ros2-bag",
        help="Also write the trajectory as a ROS 2 bag folder (MCAP) of one "
        "trajectory_msgs/msg/JointTrajectory on "
        "/scaled_joint_trajectory_controller/joint_trajectory.",
    ),
    ros2_goal: Path | None = typer.Option(
        None,
        "--ros2-goal",
        help="Also write a control_msgs/action/FollowJointTrajectory goal (YAML) for the UR ROS 2 "
        "driver's scaled_joint_trajectory_controller (the release time as a comment).",
    ),
    dataset: Path | None = typer.Option(
        None,
        "--dataset",
        help="throw: dataset folder, or a policy's run folder (its run.json names the dataset), "
        "whose kept demos give the drag coefficient and the tool-to-object offset.",
    ),
    drag_k: float | None = typer.Option(
        None,
        "--drag-k",
        help="throw: drag coefficient k (1/m) of a = -g e_z - k|v|v (default: the dataset's, "
        "else 0.17).",
    ),
) -> None:
    """Plan a UR5e joint trajectory for a Cartesian plan: IK, timing, release trigger, export."""
    from mimic.io_utils import atomic_path, check_output_file, write_text_atomic
    from mimic.plan import read_plan_csv
    from mimic.robot import (
        load_robot_config,
        plan_trajectory,
        write_trajectory_json,
        write_urscript,
    )
    from mimic.robot.describe import (
        check_method,
        check_outputs,
        default_method,
        describe_trajectory,
        predict_landing,
    )

    cfg = load_robot_config(config)
    check_method(method)
    check_outputs(out, urscript_path)  # before any work: a bad output path fails at once
    if ros2_goal is not None:
        check_output_file(ros2_goal)
    if ros2_bag is not None and ros2_bag.exists():
        raise MimicError(f"{ros2_bag}: exists; a ROS 2 bag is a new folder (remove it first)")
    plan = read_plan_csv(plan_csv)
    method = default_method(method, cfg, plan)
    extra = {}
    if method == "throw":
        extra = {"drag_k": drag_k, "dataset": dataset}
    try:
        traj = plan_trajectory(plan, cfg, method=method, scale_to_fit=scale_to_fit or None, **extra)
        if method != "throw":
            predict_landing(traj, cfg, drag_k=drag_k, dataset=dataset)
    except MimicError as exc:  # `error: FILE: reason`, FILE the plan unless it names its own
        raise MimicError(_with_file(plan_csv, exc)) from None
    # both outputs or neither: TRAJ.json is renamed into place only once the URScript is written
    with atomic_path(out) as tmp_traj:
        write_trajectory_json(traj, tmp_traj)
        if urscript_path is not None:
            write_urscript(traj, urscript_path)
        if ros2_bag is not None or ros2_goal is not None:
            import json

            from mimic.robot.ros2 import goal_yaml, write_trajectory_bag

            data = json.loads(Path(tmp_traj).read_text())
            if ros2_goal is not None:
                write_text_atomic(ros2_goal, goal_yaml(data, cfg.controller.gripper_output))
            if ros2_bag is not None:
                write_trajectory_bag(data, ros2_bag)
    say = functools.partial(console.print, soft_wrap=True, highlight=False)
    for line in describe_trajectory(traj, plan_csv, len(plan), cfg.limits):
        say(line)
    extras = [p for p in (urscript_path, ros2_goal, ros2_bag) if p is not None]
    say(f"wrote {out}" + "".join(f" and {p}" for p in extras))


@app.command("place", short_help="Propose where to put the robot base for a session.")
@friendly_errors
def place_cmd(
    dataset: Path = typer.Argument(
        ..., help="Dataset folder, or a run folder (its run.json names the dataset)."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="Robot config TOML to start from; default: built-in defaults."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="Write the proposed [placement] keys here (robot.toml form)."
    ),
    targets: int = typer.Option(30, "--targets", min=1, help="Training targets to cover."),
    check: bool = typer.Option(
        True, "--check/--no-check", help="Plan every target with the full throw planner too."
    ),
) -> None:
    """Propose where to put the robot base (offset from the motion start, yaw) so that the
    session's training targets are throwable; report the share covered."""
    from mimic.io_utils import atomic_path, check_output_file
    from mimic.robot import load_robot_config
    from mimic.robot.siting import describe_placement, propose_placement

    cfg = load_robot_config(config)
    if out is not None:
        check_output_file(out)
    res = propose_placement(dataset, cfg, n_targets=targets, check=check)
    for line in describe_placement(res):
        console.print(line, soft_wrap=True, highlight=False)
    text = res.toml(cfg)
    if out is None:
        console.print(text, soft_wrap=True, highlight=False, markup=False)
    else:
        with atomic_path(out) as tmp:
            Path(tmp).write_text(text)
        console.print(f"wrote {out}")


@app.command("sim-throw", short_help="Throw the bottle in MuJoCo and report the landing.")
@friendly_errors
def sim_throw(
    ctx: typer.Context,
    traj: Path = typer.Argument(..., help="TRAJ.json written by `mimic plan`."),
    target: tuple[str, str, str] | None = typer.Option(
        None,
        "--target",
        metavar="X Y Z",
        callback=_numbers_callback("X Y Z", "-1.5 0.0 -0.3"),
        help="Target X Y Z in the robot base frame (m); its Z is the target plane. "
        "Default: the trajectory's own target.",
    ),
    video: Path | None = typer.Option(
        None, "--video", help="Render the throw offscreen (MUJOCO_GL=egl) to this .mp4."
    ),
    out: Path | None = typer.Option(None, "--out", help="Write the full result as JSON here."),
    gripper_delay: float = typer.Option(
        0.03, "--gripper-delay", help="Gripper opening delay after the trigger fires (s)."
    ),
    gripper_jitter: float = typer.Option(
        0.005, "--gripper-jitter", help="Standard deviation of the opening delay (s); 0 = none."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the gripper's delay jitter."),
) -> None:
    """Throw the bottle in a MuJoCo simulation of the UR5e and report where it lands."""
    from mimic.io_utils import check_output_file, write_json_atomic
    from mimic.robot_sim import GripperSpec, load_trajectory, simulate_throw
    from mimic.robot_sim.describe import (
        check_throw_inputs,
        check_throwable,
        describe_throw,
        failures,
    )

    check_throw_inputs(gripper_delay, gripper_jitter)
    for path in (out, video):
        if path is not None:
            check_output_file(path)
    tr = load_trajectory(traj)  # checks the file, its stored limits and the UR5e's own
    check_throwable(tr, traj)
    gripper = GripperSpec(**_options(ctx, "sim-throw", every=True)[1]["gripper"])
    xyz = cast("tuple[float, float, float] | None", target)  # floats: _numbers_callback
    result = simulate_throw(tr, target=xyz, video=video, gripper=gripper)
    if out is not None:
        write_json_atomic(out, result.to_dict())
    say = functools.partial(console.print, soft_wrap=True, highlight=False)
    for line in describe_throw(result):
        say(line)
    if out is not None:
        say(f"result: {out}")
    failed = failures(result)
    if failed:  # the result is still written: it is what happened, but not a valid throw
        kept = f"; result written to {out} for inspection" if out is not None else ""
        raise MimicError(f"{traj}: " + " and ".join(failed) + kept)


# --- Exports to other tools (mimic.export) ------------------------------------------------------


@app.command("export", short_help="Write a dataset in another tool's format (LeRobot).")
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


@app.command("view", short_help="Write a recording, dataset or TRAJ.json as a rerun .rrd file.")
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


# --- Whole pipeline (mimic.end_to_end) ----------------------------------------------------------


@app.command(short_help="Run the whole pipeline and write an HTML report.")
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
    from mimic.end_to_end import DemoSettings, check_demo_folder, run_demo

    check_demo_folder(out)
    settings = DemoSettings.quick(seed) if quick else DemoSettings(seed=seed)
    result = run_demo(out, settings, console)
    console.print(f"[bold green]demo finished[/]: open {result.index}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
