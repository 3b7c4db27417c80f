"""Commands for the robot: ``mimic plan`` (a plan CSV -> TRAJ.json, URScript, ROS 2), ``mimic
place`` (where to put the base) and ``mimic sim-throw`` (the throw in MuJoCo). Their settings'
options are the config models' fields: RobotConfig's ``[timing]`` and ``throw.drag_k`` for plan,
SceneConfig's ``[gripper]`` for sim-throw."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import typer

from mimic.cli.arguments import numbers_callback
from mimic.cli.present import friendly_errors, say, say_plain, with_file
from mimic.cli_options import given_settings, model_options
from mimic.errors import MimicError

if TYPE_CHECKING:
    from mimic.robot.config import RobotConfig

#: the RobotConfig keys `mimic plan` takes as options; --method shows no default (see _plan_cmd)
PLAN_KEYS = ("timing.method", "timing.scale_to_fit", "throw.drag_k")


@functools.cache
def plan_command() -> Callable[..., None]:
    """``mimic plan``: its settings' options are RobotConfig fields (imported here, with the
    robot package)."""
    from mimic.robot.config import RobotConfig

    options = model_options(RobotConfig, only=PLAN_KEYS, unset=("timing.method",))
    return friendly_errors(options(_plan_cmd))


def _plan_cmd(
    ctx: typer.Context,
    plan_csv: Path = typer.Argument(
        ..., help="Cartesian plan CSV (from `mimic rollout`, or a demonstration)."
    ),
    config: Path | None = typer.Option(
        None, "--config", help="Robot config TOML (README 'Robot'); default: built-in defaults."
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
    **settings: Any,
) -> None:
    """Plan a UR5e joint trajectory for a Cartesian plan: IK, timing, release trigger, export.

    --method: 'throw' searches the release state whose drag flight lands on the target; the
    paper's 'retime' (TOPP-RA time-optimal, stretched to the demonstrated duration) and 'exact'
    (every waypoint at its own time stamp) copy the human's timing and land short (their
    predicted miss is printed). Left out: the --config file's timing.method when it sets one,
    else 'throw' for a plan with a target and 'retime' for one without. --drag-k (throw.drag_k)
    comes before the config's and the --dataset's drag."""
    from mimic.cli.present_robot import describe_trajectory
    from mimic.plan import read_plan_csv

    cfg, drag_k = _plan_settings(ctx, config)
    _check_plan_outputs(out, urscript_path, ros2_bag, ros2_goal)
    plan = read_plan_csv(plan_csv)
    traj = _plan(plan, plan_csv, cfg, drag_k, dataset)
    _write_plan(traj, cfg, out, urscript_path, ros2_bag, ros2_goal)
    say(*describe_trajectory(traj, plan_csv, len(plan), cfg.limits))
    extras = [p for p in (urscript_path, ros2_goal, ros2_bag) if p is not None]
    say(f"wrote {out}" + "".join(f" and {p}" for p in extras))


def _plan_settings(ctx: typer.Context, config: Path | None) -> tuple[RobotConfig, float | None]:
    """The robot config (--config, else the defaults) with the [timing] options laid over it,
    and --drag-k: given explicitly to the planner, it outranks the config's throw.drag_k."""
    from mimic.config import override
    from mimic.robot import RobotConfig, load_robot_config
    from mimic.robot.describe import check_method

    cfg = load_robot_config(config)
    _, sections = given_settings(ctx, RobotConfig)
    check_method(sections.get("timing", {}).get("method"))
    drag_k = sections.get("throw", {}).get("drag_k")
    return override(cfg, {}, {"timing": sections.get("timing", {})}), drag_k


def _check_plan_outputs(
    out: Path, urscript: Path | None, ros2_bag: Path | None, ros2_goal: Path | None
) -> None:
    """Before any work: every output path must be writable (a bad one fails at once)."""
    from mimic.io_utils import check_output_file
    from mimic.robot.describe import check_outputs

    check_outputs(out, urscript)
    if ros2_goal is not None:
        check_output_file(ros2_goal)
    if ros2_bag is not None and ros2_bag.exists():
        raise MimicError(f"{ros2_bag}: exists; a ROS 2 bag is a new folder (remove it first)")


def _plan(
    plan: Any, plan_csv: Path, cfg: RobotConfig, drag_k: float | None, dataset: Path | None
) -> Any:
    """The checked joint trajectory of ``plan`` by the method in force (the paper's methods
    with their predicted landing); an error as ``FILE: reason``, FILE the plan unless the error
    names its own."""
    from mimic.robot import plan_trajectory
    from mimic.robot.describe import default_method, predict_landing

    method = default_method(None, cfg, plan)
    extra: dict[str, Any] = {"drag_k": drag_k, "dataset": dataset} if method == "throw" else {}
    try:
        traj = plan_trajectory(plan, cfg, method=method, **extra)
        if method != "throw":
            predict_landing(traj, cfg, drag_k=drag_k, dataset=dataset)
    except MimicError as exc:
        raise MimicError(with_file(plan_csv, exc)) from None
    return traj


def _write_plan(
    traj: Any,
    cfg: RobotConfig,
    out: Path,
    urscript: Path | None,
    ros2_bag: Path | None,
    ros2_goal: Path | None,
) -> None:
    """TRAJ.json and the outputs asked for, all or none: TRAJ.json is renamed into place only
    once the others are written."""
    from mimic.io_utils import atomic_path
    from mimic.robot import write_trajectory_json, write_urscript

    with atomic_path(out) as tmp_traj:
        write_trajectory_json(traj, tmp_traj)
        if urscript is not None:
            write_urscript(traj, urscript)
        if ros2_bag is not None or ros2_goal is not None:
            _write_ros2(Path(tmp_traj), cfg, ros2_bag, ros2_goal)


def _write_ros2(traj_json: Path, cfg: RobotConfig, bag: Path | None, goal: Path | None) -> None:
    """The ROS 2 outputs of a written TRAJ.json: the FollowJointTrajectory goal, the bag."""
    import json

    from mimic.io_utils import write_text_atomic
    from mimic.robot.ros2 import goal_yaml, write_trajectory_bag

    data = json.loads(traj_json.read_text())
    if goal is not None:
        write_text_atomic(goal, goal_yaml(data, cfg.controller.gripper_output))
    if bag is not None:
        write_trajectory_bag(data, bag)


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
    say(*describe_placement(res))
    text = res.toml(cfg)
    if out is None:
        say_plain(text)
    else:
        with atomic_path(out) as tmp:
            Path(tmp).write_text(text)
        say(f"wrote {out}")


#: sim-throw's own flags for SceneConfig's [gripper] keys (kept from earlier releases)
THROW_FLAGS = {"gripper.delay_s": "--gripper-delay", "gripper.jitter_s": "--gripper-jitter"}


#: the SceneConfig keys `mimic sim-throw` takes as options
THROW_KEYS = ("gripper.delay_s", "gripper.jitter_s", "gripper.seed")


@functools.cache
def sim_throw_command() -> Callable[..., None]:
    """``mimic sim-throw``: its settings' options are SceneConfig's [gripper] fields."""
    from mimic.robot_sim.config import SceneConfig

    options = model_options(SceneConfig, only=THROW_KEYS, flags=THROW_FLAGS)
    return friendly_errors(options(_sim_throw))


def _sim_throw(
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
    **settings: Any,
) -> None:
    """Throw the bottle in a MuJoCo simulation of the UR5e and report where it lands."""
    from mimic.cli.present_robot import describe_throw
    from mimic.config import override
    from mimic.io_utils import check_output_file, write_json_atomic
    from mimic.robot_sim import load_trajectory, simulate_throw
    from mimic.robot_sim.config import SceneConfig
    from mimic.robot_sim.describe import check_throw_inputs, check_throwable

    top, sections = given_settings(ctx, SceneConfig)
    gripper = override(SceneConfig(), top, sections).gripper
    check_throw_inputs(gripper.delay_s, gripper.jitter_s)
    for path in (out, video):
        if path is not None:
            check_output_file(path)
    tr = load_trajectory(traj)  # checks the file, its stored limits and the UR5e's own
    check_throwable(tr, traj)
    xyz = cast("tuple[float, float, float] | None", target)  # floats: numbers_callback
    result = simulate_throw(tr, target=xyz, video=video, gripper=gripper)
    if out is not None:
        write_json_atomic(out, result.to_dict())
    say(*describe_throw(result))
    if out is not None:
        say(f"result: {out}")
    _refuse_failed(result, traj, out)


def _refuse_failed(result: Any, traj: Path, out: Path | None) -> None:
    """MimicError when the throw is not a valid one (the result is still written: it is what
    happened, kept for inspection)."""
    from mimic.cli.present_robot import throw_failures

    failed = throw_failures(result)
    if failed:
        kept = f"; result written to {out} for inspection" if out is not None else ""
        raise MimicError(f"{traj}: " + " and ".join(failed) + kept)


#: the commands of this group, each built on first use (mimic.cli.load_command)
BUILDERS: dict[str, Callable[[], Callable[..., None]]] = {
    "plan": plan_command,
    "place": lambda: place_cmd,
    "sim-throw": sim_throw_command,
}
