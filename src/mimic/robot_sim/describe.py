"""The checks ``mimic sim-throw`` makes before simulating: the gripper's timing and a release
trigger to throw with. What it reports is rendered by ``mimic.cli.present_robot``."""

from __future__ import annotations

from mimic.robot.traj_json import TrajFile


def check_throw_inputs(delay_s: float, jitter_s: float) -> None:
    """MimicError unless the gripper's opening delay and jitter lie in [0, 1] s."""
    from mimic.errors import MimicError

    if not (0 <= delay_s <= 1.0 and 0 <= jitter_s <= 1.0):
        raise MimicError("--gripper-delay and --gripper-jitter must lie in [0, 1] s")


def check_throwable(trajectory: TrajFile, source: object) -> None:
    """MimicError when a loaded trajectory has no release trigger: nothing to throw."""
    from mimic.errors import MimicError

    if trajectory.release.positions is None:
        raise MimicError(f"{source}: has no release trigger (release is empty): nothing to throw")
