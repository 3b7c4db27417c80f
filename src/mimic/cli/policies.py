"""Commands on policies: ``mimic train``, ``mimic rollout`` and ``mimic evaluate``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import typer
from rich.markup import escape as rich_escape

from mimic.cli.arguments import arch_settings, numbers_callback
from mimic.cli.option_keys import _options
from mimic.cli.present import console, err_console, friendly_errors
from mimic.errors import MimicError

commands = typer.Typer(rich_markup_mode=None)


@commands.command("train")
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

    cfg = TrainConfig(**_options(ctx, "train", every=True)[0], arch=arch_settings(arch_options))
    res = train(dataset, cfg, out, overwrite=overwrite, scorer=scorer_for(cfg.select))
    console.print(res.describe(cfg.model))


@commands.command("rollout")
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


@commands.command("evaluate")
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
