"""Commands for the robot: ``mimic plan``, ``mimic place`` and ``mimic sim-throw``."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import cast

import typer

from mimic.cli.arguments import numbers_callback
from mimic.cli.option_keys import _options
from mimic.cli.present import console, friendly_errors, with_file
from mimic.errors import MimicError

commands = typer.Typer(rich_markup_mode=None)


@commands.command("plan")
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
        raise MimicError(with_file(plan_csv, exc)) from None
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


@commands.command("place")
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


@commands.command("sim-throw")
@friendly_errors
def sim_throw(
    ctx: typer.Context,
    traj: Path = typer.Argument(..., help="TRAJ.json written by `mimic plan`."),
    target: tuple[str, str, str] | None = typer.Option(
        None,
        "--target",
        metavar="X Y Z",
        callback=numbers_callback("X Y Z", "-1.5 0.0 -0.3"),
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
