"""Commands on policies: ``mimic train``, ``mimic rollout`` and ``mimic evaluate``."""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import typer
from rich.markup import escape as rich_escape

from mimic.cli.arguments import arch_settings, numbers_callback
from mimic.cli.present import (
    console,
    count_progress,
    fitted_table,
    friendly_errors,
    say,
    warning,
)
from mimic.cli_options import given_settings, model_options
from mimic.errors import MimicError

if TYPE_CHECKING:
    from mimic.evaluation.config import EvalConfig


#: train's own flags for TrainConfig keys (kept from earlier releases; docs and scripts use them)
TRAIN_FLAGS = {"residual": "--absolute"}


@functools.cache
def train_command() -> Callable[..., None]:
    """``mimic train``: its options are TrainConfig's fields (its module imports no torch)."""
    from mimic.policies.config import TrainConfig

    return friendly_errors(model_options(TrainConfig, flags=TRAIN_FLAGS)(_train))


def _train(
    ctx: typer.Context,
    dataset: Path = typer.Argument(..., help="Dataset folder written by `mimic preprocess`."),
    arch_options: list[str] = typer.Option(
        [],
        "--arch",
        help="An architecture's own setting KEY=VALUE (repeatable), e.g. --arch layers=2 for "
        "the transformer (docs/training.md lists them).",
    ),
    out: Path = typer.Option(..., "--out", help="Run folder to write (weights, run.json, losses)."),
    overwrite: bool = typer.Option(
        False, "--overwrite", help="Replace an existing run folder at OUT (and its evaluation)."
    ),
    **settings: Any,
) -> None:
    """Train a policy on a dataset's train split; validation loss on its val split.

    Writes RUN/weights.safetensors, RUN/run.json, RUN/loss.csv and RUN/loss.png. The options
    are TrainConfig's keys (docs/config.md)."""
    from mimic.cli.present_policies import describe_training, training_bar
    from mimic.evaluation.scoring import scorer_for
    from mimic.policies import TrainConfig, train

    top, _ = given_settings(ctx, TrainConfig)
    cfg = TrainConfig(**top, arch=arch_settings(arch_options))
    with training_bar() as progress:
        scorer = scorer_for(cfg.select)
        res = train(dataset, cfg, out, progress, overwrite=overwrite, scorer=scorer)
    console.print(describe_training(res, cfg.model))


@friendly_errors
def rollout_cmd(
    run: Path = typer.Argument(..., help="Run folder written by `mimic train`."),
    target: tuple[str, str, str] = typer.Option(
        ...,
        "--target",
        metavar="X Y Z",
        callback=numbers_callback("X Y Z", "-1.6 0.1 -1.0"),
        help="Target x y z in metres, relative to the motion start.",
    ),
    start_orientation: tuple[str, str, str, str] | None = typer.Option(
        None,
        "--start-orientation",
        metavar="QX QY QZ QW",
        callback=numbers_callback("QX QY QZ QW", "0 0 0 1"),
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
    from mimic.cli.present_policies import describe_plan
    from mimic.io_utils import check_output_file
    from mimic.plan import write_plan_csv
    from mimic.policies import load
    from mimic.policies.rollout import check_target

    check_output_file(out)
    policy = load(run, precision=precision)
    xyz = cast(tuple[float, float, float], target)  # floats: _numbers_callback converted them
    quat = cast("tuple[float, float, float, float] | None", start_orientation)
    far = check_target(policy, xyz, run, force)
    if far is not None:
        warning(far)
    try:
        plan = policy.plan(xyz, quat, steps)
    except ValueError as exc:  # InputError: a bad target, start orientation or step count
        raise MimicError(f"{run}: {exc}") from None
    write_plan_csv(plan, out)
    say(describe_plan(plan, out))


#: evaluate's own flags for EvalConfig keys (kept from earlier releases; docs and scripts use them)
EVAL_FLAGS = {
    "robot_chain": "--robot",
    "robot.gripper_delay_s": "--gripper-delay",
    "robot.gripper_jitter_s": "--gripper-jitter",
    "robot.max_throws": "--robot-max",
}


@functools.cache
def evaluate_command() -> Callable[..., None]:
    """``mimic evaluate``: its options are EvalConfig's fields (imported here, with the
    evaluation and robot packages)."""
    from mimic.evaluation.config import EvalConfig

    return friendly_errors(model_options(EvalConfig, flags=EVAL_FLAGS)(_evaluate))


def _evaluate(
    ctx: typer.Context,
    run: Path = typer.Argument(..., help="Run folder written by `mimic train`."),
    dataset: Path = typer.Option(..., "--dataset", help="Dataset folder to evaluate on."),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="metrics.json to write (a per-demo CSV <stem>_per_demo.csv goes beside it).",
    ),
    robot_config: Path | None = typer.Option(
        None, "--robot-config", help="--robot: robot config TOML (default: built-in defaults)."
    ),
    config: Path | None = typer.Option(
        None,
        "--config",
        "-c",
        help="Evaluation TOML (split, robot_chain, [robot] of mimic.evaluation.config."
        "EvalConfig); the options given here override it.",
    ),
    **settings: Any,
) -> None:
    """Roll the policy out from every demonstration's start and compare (paper Section 5.5):
    global (Eq. 19), stepwise (Eq. 20) and throw (Eq. 21-25) metrics, plus the robust throw
    metrics (throw_error_robust, target_miss: bottle point, local-polynomial release velocity,
    the session's drag). --robot adds the whole chain (robot_chain): plan every rollout with
    --method throw, throw it in MuJoCo, report the landing miss (metrics.json 'robot'); the
    --gripper-*, --seed, --robot-max and --sim-drag options are its [robot] keys."""
    from mimic.evaluation import evaluate, write_result
    from mimic.evaluation.evaluate import per_demo_path
    from mimic.io_utils import check_output_file

    if out is not None:  # before any rollout: both outputs must be writable files
        check_output_file(out)
        check_output_file(per_demo_path(out))
    cfg = _eval_config(ctx, config, robot_config)
    opts = cfg.robot if cfg.robot_chain else None
    with _chain_progress(opts) as advance:
        res = evaluate(run, dataset, cfg.split, robot=opts, progress=advance)
    _show_evaluation(res, cfg.split)
    if out is not None:
        metrics_path, csv_path = write_result(res, out)
        say(f"-> {metrics_path}, {csv_path}")


def _eval_config(ctx: typer.Context, config: Path | None, robot_config: Path | None) -> EvalConfig:
    """The --config file's EvalConfig (or the defaults) with the options given laid over it;
    --robot-config is the [robot] chain's robot config."""
    from mimic.config import override
    from mimic.evaluation.config import EvalConfig, load_eval_config

    top, sections = given_settings(ctx, EvalConfig)
    chain = sections.get("robot", {})
    if robot_config is not None:
        from mimic.robot import load_robot_config

        chain["config"] = load_robot_config(robot_config)
    return override(load_eval_config(config), top, {"robot": chain})


def _chain_progress(opts: Any) -> contextlib.AbstractContextManager[Any]:
    """The whole chain's bar on stderr (one step per throw); nothing without --robot."""
    if opts is None:
        return contextlib.nullcontext(None)
    what = "rolling out, then planning and throwing"
    return count_progress(what, opts.max_throws, item="threw")


def _show_evaluation(res: Any, split: str) -> None:
    """Warnings, the dataset check, the physics line, the metrics table and the chain's summary."""
    from mimic.cli.present_policies import robot_chain_lines

    for w in res.warnings:  # another dataset than the run's (mimic.evaluation.dataset_check)
        warning(w)
    say(rich_escape(res.info["dataset_check"]))
    physics = res.describe_physics()
    if physics is not None:
        say(physics)
    fitted_table(
        ["metric", "value", "unit"],
        res.metric_rows(),
        title=f"{split} split, {res.n_demos} demos",
        left=(0, 2),
        notes=res.infinite_reasons(),
    )
    if res.robot is not None:
        say(*robot_chain_lines(res.robot.summary))


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "train": train_command,
    "rollout": lambda: rollout_cmd,
    "evaluate": evaluate_command,
}
