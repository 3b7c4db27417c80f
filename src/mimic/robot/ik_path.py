"""Joint path through a placed plan: closed-form IK on ONE branch, continuous along the path.

The branch (shoulder left/right, wrist sign, elbow up/down) is the one of the start joint
configuration; a branch can only change by passing through a singularity, and singular waypoints
are refused, so the path never jumps between branches. Each joint is unwrapped by multiples of
2 pi to stay continuous with the previous waypoint (the UR joints turn +-2 pi).

Every refusal is a :class:`~mimic.errors.PlanningError` naming the first offending waypoint, its
time and the reason: outside the workspace box, out of reach, no IK solution, near a wrist /
elbow / shoulder singularity, a joint limit, or a jump between waypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.errors import PlanningError
from mimic.robot import ur5e
from mimic.robot.config import RobotConfig
from mimic.robot.placement import PlacedPlan

_TWO_PI = 2 * np.pi


@dataclass
class JointPath:
    """Joint configurations of every waypoint of a placed plan."""

    times: np.ndarray  # [N] s (the plan's own timing)
    q: np.ndarray  # [N, 6] rad, continuous
    branch: int  # IK branch index (see ur5e.ik_all)
    singularity: dict[str, float]  # smallest wrist / elbow / shoulder measure along the path


def _where(placed: PlacedPlan, i: int) -> str:
    return f"waypoint {i} (t = {placed.times[i]:.2f} s)"


def _unwrap_near(q: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``q + 2 pi k`` (per joint) closest to ``ref``."""
    return q + _TWO_PI * np.round((ref - q) / _TWO_PI)


def check_workspace(placed: PlacedPlan, config: RobotConfig) -> None:
    """Refuse a plan whose TCP leaves the box or whose wrist centre is out of reach."""
    ws = config.workspace
    p = placed.poses[:, :3, 3]
    lo, hi = np.asarray(ws.min_xyz), np.asarray(ws.max_xyz)
    out = (p < lo) | (p > hi)
    if out.any():
        i = int(np.flatnonzero(out.any(axis=1))[0])
        axis = int(np.flatnonzero(out[i])[0])
        name = "xyz"[axis]
        side = "below" if p[i, axis] < lo[axis] else "above"
        bound = lo[axis] if side == "below" else hi[axis]
        raise PlanningError(
            f"{_where(placed, i)}: leaves the workspace: tool {name} = {p[i, axis]:.3f} m is "
            f"{side} the limit {bound:.3f} m (tool at {np.round(p[i], 3).tolist()})"
        )
    flange = placed.poses @ np.linalg.inv(config.tool.matrix())
    wrist = flange[:, :3, 3] - ur5e.DH_D[5] * flange[:, :3, 2]
    shoulder = np.array([0.0, 0.0, ur5e.DH_D[0]])
    reach = np.linalg.norm(wrist - shoulder, axis=1)
    far = reach > ws.max_reach
    if far.any():
        i = int(np.flatnonzero(far)[0])
        raise PlanningError(
            f"{_where(placed, i)}: out of reach: wrist centre {reach[i]:.3f} m from the shoulder "
            f"(limit {ws.max_reach:.3f} m; tool at {np.round(placed.poses[i, :3, 3], 3).tolist()})"
        )


def solve_path(placed: PlacedPlan, config: RobotConfig) -> JointPath:
    """IK of every waypoint on the start branch, continuous, checked (see module docstring)."""
    check_workspace(placed, config)
    ws = config.workspace
    flange = placed.poses @ np.linalg.inv(config.tool.matrix())
    sols, valid = ur5e.ik_all(flange)  # [N, 8, 6], [N, 8]
    start = config.start_joints()
    if not valid[0].any():
        raise PlanningError(f"{_where(placed, 0)}: no IK solution for the start pose")
    d0 = np.abs(ur5e.wrap(sols[0] - start)).max(axis=1)
    d0[~valid[0]] = np.inf
    branch = int(np.argmin(d0))
    if not valid[:, branch].all():
        i = int(np.flatnonzero(~valid[:, branch])[0])
        other = " (other branches exist: the path would have to jump)" if valid[i].any() else ""
        raise PlanningError(f"{_where(placed, i)}: no IK solution on the start branch{other}")
    q = sols[:, branch].copy()

    meas = ur5e.singularity_measures(q)
    for name, thr in (
        ("wrist", ws.wrist_min),
        ("elbow", ws.elbow_min),
        ("shoulder", ws.shoulder_min),
    ):
        bad = meas[name] < thr
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            what = {"wrist": "|sin q5|", "elbow": "|sin q3|", "shoulder": "shoulder distance"}[name]
            raise PlanningError(
                f"{_where(placed, i)}: passes a {name} singularity ({what} = "
                f"{meas[name][i]:.3f} < {thr:.3f})"
            )

    # Continuity: unwrap every waypoint near the previous one, the first near the start joints.
    q[0] = _unwrap_near(q[0], start)
    steps = ur5e.wrap(np.diff(q, axis=0))
    q[1:] = q[0] + np.cumsum(steps, axis=0)
    jump = np.abs(steps).max(axis=1)
    if (jump > ws.max_joint_step).any():
        i = int(np.flatnonzero(jump > ws.max_joint_step)[0]) + 1
        j = int(np.argmax(np.abs(steps[i - 1])))
        raise PlanningError(
            f"{_where(placed, i)}: joint {ur5e.JOINT_NAMES[j]} jumps {np.degrees(jump[i - 1]):.1f} "
            f"deg from the previous waypoint (limit {np.degrees(ws.max_joint_step):.1f} deg)"
        )
    check_joint_limits(q, config, lambda i: _where(placed, i))
    return JointPath(
        times=placed.times.copy(),
        q=q,
        branch=branch,
        singularity={k: float(v.min()) for k, v in meas.items()},
    )


def check_joint_limits(q: np.ndarray, config: RobotConfig, where=None) -> None:
    """Refuse joint positions outside the configured limits; names sample and joint."""
    lo, hi = config.limits.lower, config.limits.upper
    bad = (q < lo - 1e-12) | (q > hi + 1e-12)
    if bad.any():
        i = int(np.flatnonzero(bad.any(axis=1))[0])
        j = int(np.flatnonzero(bad[i])[0])
        bound = lo[j] if q[i, j] < lo[j] else hi[j]
        label = where(i) if where else f"sample {i}"
        raise PlanningError(
            f"{label}: breaks a joint limit: {ur5e.JOINT_NAMES[j]} at "
            f"{np.degrees(q[i, j]):.1f} deg beyond {np.degrees(bound):.1f} deg"
        )
