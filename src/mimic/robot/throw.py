"""Throw-aware execution (``mimic plan --method throw``): the bottle lands on the commanded target.

``retime`` and ``exact`` copy the human's tool path and timing; a UR5e cannot follow it fast
enough, so their bottle lands short. A throw needs only the right release *position and velocity*,
not the human's tool rotation. This planner keeps what the policy learned and lets physics set the
rest:

1. **Keep** the plan's start pose, its backswing (waypoints from the start to the point farthest
   back along the throw direction before release, timed with TOPP-RA as ``retime`` does, ending
   at rest), its release region (the bottle's release point: the plan's release waypoint plus the
   tool-to-object offset measured in the demonstrations) and, where the arm can, its release time.
2. **Search the release state** among poses within ``throw.search_radius_m`` of that point and
   ``throw.tilt_max_deg`` of the plan's release orientation (the plan's pose first, then a seeded
   random sample), on the approach's IK branch, with every limit and clearance of a real arm
   kept. For each candidate and each launch elevation in ``throw.elevation_deg`` the drag
   ballistics (:mod:`mimic.robot.ballistics`, the model and ``k`` of pre-processing) give the
   speed that lands on the target; the **velocity LP** bounds how fast the TCP can move along
   that direction within the joint-speed limits. Candidates are tried nearest first.
3. **Solve the release joint velocity** ``qd`` with ``J_v(q) qd = v_release`` and the smallest
   largest joint-speed ratio (an LP, HiGHS); it must leave ``throw.speed_margin``.
4. **Run-up and braking** with ruckig (jerk-limited, time-optimal or no faster than the plan's
   backswing -> release time): from rest at the end of the backswing to (q_rel, qd_rel) with zero
   acceleration (a late or early release then sees the same velocity), then to rest.
5. **Check densely** (1 kHz plus the segment ends): joint positions/speeds/accelerations, the
   table, self-collision of the link capsules and the tool speed (:mod:`mimic.robot.collision`).
   A candidate that breaks one is skipped; when none is left the plan is refused, naming why.
6. **Trigger**: the gripper needs ``throw.gripper_delay_s`` to open, so the trigger fires that much
   before the release; its joint state is chosen so that the *measured* joints first come within
   ``release.tolerance_rad`` of it exactly then (the URScript compares
   ``get_actual_joint_positions()``).

The LP. With ``J_v`` the TCP's linear Jacobian and ``w`` the joint-speed limits, the fastest TCP
velocity along a unit direction ``u`` with the other components free is the LP
``max u^T J_v qd  s.t. |qd_j| <= w_j``, solved in closed form by ``qd_j = w_j sign((J_v^T u)_j)``:
``S_ub(u) = sum_j w_j |(J_v^T u)_j|``. It bounds the speed exactly along ``u``
(``max s s.t. J_v qd = s u``), which is the reciprocal of the min-max ratio LP of step 3; the
bound ranks candidates, the exact LP decides.
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.interpolate import RegularGridInterpolator
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from mimic.errors import PlanningError
from mimic.plan import CartesianPlan
from mimic.robot import ur5e
from mimic.robot.ballistics import fly_to_plane, launch_direction, release_velocity, required_speed
from mimic.robot.collision import (
    ClearanceReport,
    check_clearance,
    clearance_problem,
    clearance_report,
    clearances,
)
from mimic.robot.config import RobotConfig
from mimic.robot.ik_path import JointPath, solve_path
from mimic.robot.line_profile import (
    line_limits,
    line_limits_batch,
    ramp_distance,
    rest_to_rest,
    through,
)
from mimic.robot.placement import PlacedPlan, place_plan
from mimic.robot.release_physics import resolve_physics
from mimic.robot.timing import (
    LimitExceeded,
    LimitReport,
    TimedTrajectory,
    check_trajectory,
    dense_times,
    retime,
)
from mimic.robot.trajectory import JointTrajectory
from mimic.robot.trigger import ReleaseTrigger, first_sample_within, tool_velocity
from mimic.throw_physics import ThrowPhysics

#: Cost of tilting the tool at release, in metres of release offset per radian of tilt.
TILT_COST_M_PER_RAD = 0.1
#: Cost of a release on another IK branch than the backswing's (m of release offset).
BRANCH_COST_M = 0.1
#: Candidates the exact velocity LP is solved for when the pseudo-inverse is too slow for them.
LP_CANDIDATES = 24
#: Cost of the reposition to the release, in m of release offset per rad of the largest joint move.
MOVE_COST_M_PER_RAD = 0.03
#: Rate of the exported points (Hz): the streaming controller interpolates them (cubic Hermite).
POINT_RATE_HZ = 250.0


# --- The velocity LPs ---------------------------------------------------------------------------


def max_speed_bound(jv: np.ndarray, u: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Closed-form optimum of ``max u^T J_v qd s.t. |qd_j| <= vmax_j``: ``sum_j vmax_j
    |(J_v^T u)_j|``, for ``jv`` [B, 3, 6] and ``u`` [B, 3] (or single [3, 6], [3])."""
    g = np.einsum("...ij,...i->...j", jv, u)
    return np.sum(np.abs(g) * vmax, axis=-1)


def max_speed_lp(jv: np.ndarray, u: np.ndarray, vmax: np.ndarray) -> float:
    """The bound LP solved by linprog (for tests): ``max u^T J_v qd, |qd_j| <= vmax_j``."""
    res = linprog(-(jv.T @ u), bounds=list(zip(-vmax, vmax, strict=True)), method="highs")
    if not res.success:
        raise PlanningError(f"velocity LP failed: {res.message}")
    return float(-res.fun)


def max_speed_exact(jv: np.ndarray, u: np.ndarray, vmax: np.ndarray) -> float:
    """Fastest TCP speed exactly along ``u``: ``max s s.t. J_v qd = s u, |qd_j| <= vmax_j``."""
    c = np.zeros(7)
    c[6] = -1.0
    a_eq = np.column_stack([jv, -u])
    bounds = [*zip(-vmax, vmax, strict=True), (0, None)]
    res = linprog(c, A_eq=a_eq, b_eq=np.zeros(3), bounds=bounds, method="highs")
    if not res.success:
        raise PlanningError(f"velocity LP failed: {res.message}")
    return float(res.x[6])


def min_ratio_velocity(
    jv: np.ndarray, v: np.ndarray, vmax: np.ndarray, least_motion: bool = True
) -> tuple[np.ndarray, float]:
    """Joint velocity with ``J_v qd = v`` and the smallest ``max_j |qd_j| / vmax_j`` (LP over
    ``(qd, r)``: min r s.t. J_v qd = v, -r vmax <= qd <= r vmax). Returns (qd [6], r); r = inf
    when ``v`` is not in the range of ``J_v``."""
    n = jv.shape[1]
    c = np.zeros(n + 1)
    c[n] = 1.0
    eye = np.eye(n)
    a_ub = np.vstack([np.column_stack([eye, -vmax]), np.column_stack([-eye, -vmax])])
    res = linprog(
        c,
        A_ub=a_ub,
        b_ub=np.zeros(2 * n),
        A_eq=np.column_stack([jv, np.zeros(3)]),
        b_eq=v,
        bounds=[(None, None)] * n + [(0, None)],
        method="highs",
    )
    if not res.success:
        return np.zeros(n), float("inf")
    r = float(res.x[n])
    if not least_motion:
        return res.x[:n], r
    # second stage: among the min-max solutions the one with the least total joint motion
    # (sum |qd_j| / vmax_j), so joints that do not move the TCP (the last wrist) stay still
    ws = vmax * r * (1 + 1e-9) + 1e-12
    res2 = linprog(
        np.concatenate([1 / vmax, 1 / vmax]),
        A_eq=np.column_stack([jv, -jv]),
        b_eq=v,
        bounds=[(0, w) for w in ws] * 2,
        method="highs",
    )
    if res2.success:
        return res2.x[:n] - res2.x[n:], r
    return res.x[:n], r


# --- Trajectory pieces --------------------------------------------------------------------------


class _Piecewise:
    """A joint trajectory made of consecutive pieces, each evaluated on its own clock."""

    def __init__(self) -> None:
        self.starts: list[float] = []
        self.pieces: list[Any] = []  # callables (t [M], order) -> [M, 6]
        self.duration = 0.0

    def add(self, duration: float, func: Any) -> None:
        self.starts.append(self.duration)
        self.pieces.append(func)
        self.duration += duration

    @property
    def knots(self) -> np.ndarray:
        return np.array([*self.starts, self.duration])

    def __call__(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=np.float64)), 0.0, self.duration)
        idx = np.clip(np.searchsorted(self.starts, t, side="right") - 1, 0, len(self.pieces) - 1)
        out = np.empty((len(t), 6))
        for i, func in enumerate(self.pieces):
            m = idx == i
            if m.any():
                out[m] = func(t[m] - self.starts[i], order)
        return out


def _hold(q: np.ndarray) -> Any:
    def evaluate(t: np.ndarray, order: int = 0) -> np.ndarray:
        return np.tile(q if order == 0 else np.zeros(6), (len(t), 1))

    return evaluate


def _ruckig(
    q0: np.ndarray,
    v0: np.ndarray,
    a0: np.ndarray,
    config: RobotConfig,
    q1: np.ndarray | None = None,
    v1: np.ndarray | None = None,
    min_duration: float | None = None,
    phase: bool = False,
) -> Any:
    """Jerk-limited time-optimal trajectory (ruckig) to (q1, v1, 0); q1 None: velocity control to
    v1 (default rest); ``phase``: phase synchronization (a straight line in joint space when start
    and target states are collinear). Returns the ruckig Trajectory; raises PlanningError with
    ruckig's result."""
    from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

    inp = InputParameter(6)
    inp.current_position = list(q0)
    inp.current_velocity = list(v0)
    inp.current_acceleration = list(a0)
    inp.max_velocity = list(config.limits.velocity * 0.999)
    inp.max_acceleration = list(config.limits.acceleration * 0.999)
    inp.max_jerk = list(config.throw.jerk)
    inp.target_velocity = list(np.zeros(6) if v1 is None else v1)
    inp.target_acceleration = [0.0] * 6
    if q1 is None:
        inp.control_interface = ControlInterface.Velocity
    else:
        inp.target_position = list(q1)
    if min_duration is not None and min_duration > 0:
        inp.minimum_duration = float(min_duration)
    if phase:
        inp.synchronization = Synchronization.Phase
    traj = Trajectory(6)
    result = Ruckig(6).calculate(inp, traj)
    if result not in (Result.Working, Result.Finished):
        raise PlanningError(f"ruckig found no trajectory ({result})")
    return traj


# --- The planner --------------------------------------------------------------------------------


@dataclass
class ReleaseCandidate:
    """A release pose the search considers."""

    q: np.ndarray  # [6] joints
    position: np.ndarray  # [3] TCP (the bottle), base frame
    offset: float  # m from the plan's release point
    tilt: float  # rad from the plan's release orientation
    cost: float


def _sample_poses(
    centre: np.ndarray, rot: np.ndarray, config: RobotConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate TCP poses: the centre itself, then ``throw.candidates`` uniform in the search
    ball with tool rotations uniform in the tilt cone (rotation axis at random), then
    ``throw.wide_candidates`` anywhere in the arm's reach with any tool orientation (positions
    uniform in the shell ``0.3 m .. workspace.max_reach_m`` around the shoulder, above the table).
    Returns the poses [N, 4, 4] and the tilt of each from ``rot`` (rad)."""
    tc = config.throw
    rng = np.random.default_rng(tc.seed)
    n = tc.candidates
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    r = tc.search_radius_m * rng.random(n) ** (1 / 3)
    pos = np.vstack([centre, centre + d * r[:, None]])
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    ang = np.radians(tc.tilt_max_deg) * rng.random(n) ** (1 / 3)
    rots = Rotation.from_rotvec(axis * ang[:, None]) * Rotation.from_matrix(rot)
    mats = [rot[None], rots.as_matrix()]
    tilts = [np.zeros(1), ang]
    m = tc.wide_candidates
    if m > 0:
        shoulder = np.array([0.0, 0.0, config.arm().dh_d[0]])
        lo_r, hi_r = 0.3, config.workspace.max_reach_m
        dirs = rng.normal(size=(4 * m, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        rad = (lo_r**3 + (hi_r**3 - lo_r**3) * rng.random(4 * m)) ** (1 / 3)
        wide = shoulder + dirs * rad[:, None]
        ws = config.workspace
        keep = np.all((wide >= ws.min_xyz) & (wide <= ws.max_xyz), axis=1)
        keep &= wide[:, 2] > config.collision.table_z + 0.1
        wide = wide[keep][:m]
        wr = Rotation.random(len(wide), random_state=rng)
        pos = np.vstack([pos, wide])
        mats.append(wr.as_matrix())
        tilts.append((wr * Rotation.from_matrix(rot).inv()).magnitude())
    allm = np.concatenate(mats)
    poses = np.zeros((len(pos), 4, 4))
    poses[:, :3, :3] = allm
    poses[:, :3, 3] = pos
    poses[:, 3, 3] = 1.0
    return poses, np.concatenate(tilts)


def _state_problems(
    q: np.ndarray, poses: np.ndarray, config: RobotConfig, clearance: bool = True
) -> np.ndarray:
    """True where a candidate joint state breaks the workspace, singularity, joint-limit or
    (``clearance``) clearance rules."""
    ws = config.workspace
    p = poses[:, :3, 3]
    bad = np.any((p < ws.min_xyz) | (p > ws.max_xyz), axis=1)
    meas = config.arm().singularity_measures(q)
    bad |= meas["wrist"] < 2 * ws.wrist_min
    bad |= meas["elbow"] < 2 * ws.elbow_min
    bad |= meas["shoulder"] < 2 * ws.shoulder_min_m
    lo, hi = config.limits.lower, config.limits.upper
    bad |= np.any((q < lo) | (q > hi), axis=1)
    ok = np.flatnonzero(~bad)
    if clearance and len(ok):
        table, self_d = clearances(q[ok], config)
        bad[ok] |= table < config.collision.table_clearance_m
        bad[ok] |= self_d < config.collision.self_clearance_m
    return bad


@dataclass
class ThrowPlan:
    """The pieces of a throw, for the JointTrajectory's summary."""

    evaluate: _Piecewise
    approach: TimedTrajectory | None
    approach_path: JointPath
    backswing: int
    release_waypoint: int
    release_time: float
    q_release: np.ndarray
    qd_release: np.ndarray
    v_release: np.ndarray
    elevation: float
    candidate: ReleaseCandidate
    ratio: float
    runup_duration: float
    brake_duration: float
    demo_runup: float
    attempts: int
    notes: list[str]
    target: np.ndarray  # [3] base frame: the placed plan's target the throw aims at
    start_q: np.ndarray  # [6] where the trajectory starts (the start pose)
    limits: LimitReport  # dense joint speed / acceleration peaks
    branch: int  # IK branch of the release state
    clearance: ClearanceReport  # dense table / self-collision / tool-speed extremes


def _approach(
    placed: PlacedPlan, b: int, config: RobotConfig
) -> tuple[JointPath, TimedTrajectory | None]:
    """IK of the backswing (waypoints 0..b) and its TOPP-RA timing (None: it does not move)."""
    n = max(b, 1) + 1
    sub = PlacedPlan(
        times=placed.times[:n],
        poses=placed.poses[:n],
        release=np.zeros(n),
        target=placed.target,
    )
    path = solve_path(sub, config)
    moves = np.abs(np.diff(path.q, axis=0)).max() > 1e-4 if n > 1 else False
    if b < 3 or not moves:
        return path, None
    return path, retime(path, config)


def _start_path(config: RobotConfig, placed: PlacedPlan) -> JointPath:
    """The start pose alone as a path (the backswing dropped)."""
    q0 = config.start_joints()
    arm = config.arm()
    meas = arm.singularity_measures(q0)
    sols, valid = arm.ik_all(arm.fk(q0))
    dist = np.abs(ur5e.wrap(sols - q0)).max(axis=1)
    branch = int(np.argmin(np.where(valid, dist, np.inf)))
    return JointPath(
        times=placed.times[:1],
        q=q0[None].copy(),
        branch=branch,
        singularity={k: float(v) for k, v in meas.items()},
    )


@lru_cache(maxsize=8)
def _speed_table(
    k: float, gravity: float, elevations: tuple[float, ...], h: float
) -> RegularGridInterpolator:
    """Launch speed (m/s) that lands a drag flight on a point ``distance`` away horizontally and
    ``drop`` below, per elevation: :func:`~mimic.robot.ballistics.required_speed` on a grid
    (0.2-12 m x 0.02-3 m, geometric), interpolated linearly (ranking only: the chosen release is
    re-solved exactly). NaN where no speed lands there. Cached per drag and gravity."""
    dist = np.geomspace(0.2, 12.0, 30)
    drop = np.geomspace(0.02, 3.0, 16)
    e = np.asarray(elevations)
    ee, dd, zz = np.meshgrid(e, dist, drop, indexing="ij")
    p0 = np.column_stack([-dd.ravel(), np.zeros(dd.size), zz.ravel()])
    speed = required_speed(p0, np.zeros(3), ee.ravel(), k, gravity, h)
    grid = speed.reshape(ee.shape)
    return RegularGridInterpolator(
        (np.arange(len(e), dtype=np.float64), np.log(dist), np.log(drop)),
        grid,
        bounds_error=False,
        fill_value=np.nan,
    )


def _speeds(pos: np.ndarray, target: np.ndarray, elev: np.ndarray, config: RobotConfig, k: float):
    """Required launch speeds [M, E] from release points ``pos`` [M, 3] at elevations ``elev``."""
    tc = config.throw
    table = _speed_table(float(k), float(tc.gravity), tuple(float(x) for x in elev), 0.01)
    dist = np.hypot(*(target[:2] - pos[:, :2]).T)
    drop = pos[:, 2] - target[2]
    m, ne = len(pos), len(elev)
    with np.errstate(divide="ignore", invalid="ignore"):
        pts = np.column_stack(
            [
                np.tile(np.arange(ne, dtype=np.float64), m),
                np.repeat(np.log(np.maximum(dist, 1e-9)), ne),
                np.repeat(np.log(np.where(drop > 0, drop, 1e-9)), ne),
            ]
        )
    return table(pts).reshape(m, ne)


def _weighted_velocity(jv: np.ndarray, v: np.ndarray, vmax: np.ndarray) -> np.ndarray:
    """Joint velocities [..., 6] with ``J_v qd = v`` and the least ``sum (qd_j / vmax_j)^2``
    (weighted pseudo-inverse; feasible for the min-max LP, an upper bound of its optimum)."""
    a = jv * vmax  # [..., 3, 6] in units of the speed limits
    aat = np.einsum("...ij,...kj->...ik", a, a)
    lam = np.linalg.solve(aat + 1e-12 * np.eye(3), v[..., None])[..., 0]
    return np.einsum("...ij,...i->...j", a, lam) * vmax


def _nullspace_variants(
    jv: np.ndarray,
    qd: np.ndarray,
    vmax: np.ndarray,
    allowed: float,
    rng: np.random.Generator,
    n: int,
) -> np.ndarray:
    """``n`` release joint velocities [M, n, 6] with the same tool velocity as ``qd`` [M, 6]
    (``qd + N z``, ``N`` the null space of ``J_v``), as far along random ``z`` as the speed
    margin allows (alternative run-up and braking directions)."""
    m = len(qd)
    a = jv * vmax
    _, _, vt = np.linalg.svd(a)  # [M, 6, 6]
    null = vt[:, 3:, :]  # [M, 3, 6] rows span the null space (scaled units)
    y = qd / vmax
    z = rng.normal(size=(m, n, 3))
    z /= np.linalg.norm(z, axis=2, keepdims=True)
    c = np.einsum("mnk,mkj->mnj", z, null)  # [M, n, 6] directions in scaled units
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(
            c > 1e-12,
            (allowed - y[:, None]) / c,
            np.where(c < -1e-12, (-allowed - y[:, None]) / c, np.inf),
        )
    alpha = np.clip(np.min(room, axis=2), 0.0, None)  # [M, n]
    frac = np.linspace(0.4, 0.95, n)[None]
    return (y[:, None] + (frac * alpha)[..., None] * c) * vmax


def _line_samples(
    q_b: np.ndarray, q_rel: np.ndarray, qd: np.ndarray, config: RobotConfig, n: int = 17
) -> tuple[np.ndarray, np.ndarray]:
    """Joint states [M, n + 8, 6] along each throw line (wind-up to stop through ``q_rel`` [M, 6]
    along ``qd`` [M, 6]) and the reposition from ``q_b`` to its wind-up; and the wind-up states."""
    speed = np.linalg.norm(qd, axis=1)
    e = qd / np.maximum(speed, 1e-12)[:, None]
    lim = line_limits_batch(e, np.full(6, np.inf), config.limits.acceleration, config.throw.jerk)
    d = ramp_distance(speed, lim[:, 1], lim[:, 2])
    s = np.linspace(-1.0, 1.0, n)
    line = q_rel[:, None] + (d[:, None, None] * s[None, :, None]) * e[:, None]
    q_w = q_rel - d[:, None] * e
    f = np.linspace(0.0, 1.0, 10)[1:-1]
    rep = q_b + f[None, :, None] * (q_w - q_b)[:, None]
    return np.concatenate([line, rep], axis=1), q_w


def _screen(samples: np.ndarray, config: RobotConfig) -> tuple[np.ndarray, list[str]]:
    """Which candidate lines [M, S, 6] keep the joint limits and clearances at every sample, and
    why each failing one fails (the first broken rule)."""
    m, s_, _ = samples.shape
    flat = samples.reshape(-1, 6)
    lo, hi = config.limits.lower, config.limits.upper
    lim_bad = np.any((flat < lo) | (flat > hi), axis=1).reshape(m, s_).any(axis=1)
    table, self_d = clearances(flat, config)
    col = config.collision
    t_bad = np.asarray(table < col.table_clearance_m).reshape(m, s_).any(axis=1)
    s_bad = np.asarray(self_d < col.self_clearance_m).reshape(m, s_).any(axis=1)
    why: list[str] = np.where(
        lim_bad,
        "breaks a joint limit",
        np.where(t_bad, "hits the table", np.where(s_bad, "self-collision", "")),
    ).tolist()
    return ~(lim_bad | t_bad | s_bad), why


#: Release candidates screened together (one batch of clearance and throw-line checks).
SEARCH_CHUNK = 48


@dataclass
class _Aim:
    """Where the throw starts from in the plan: its release waypoint, the bottle's release point
    (``centre``, with the demonstrations' object offset) and orientation, and the backswing."""

    release_waypoint: int
    target: np.ndarray  # [3] base frame
    centre: np.ndarray  # [3] the plan's release point of the bottle
    rotation: np.ndarray  # [3, 3] the plan's tool orientation at release
    backswing: int  # the waypoint farthest back along the throw direction before release


@dataclass
class _Backswing:
    """The motion before the wind-up: the plan's backswing when the arm can follow it, else the
    start pose alone."""

    path: JointPath
    approach: TimedTrajectory | None
    q_start: np.ndarray  # [6] where the trajectory starts
    q_end: np.ndarray  # [6] where the wind-up starts from
    demo_runup: float  # s, the plan's time from the backswing (or start) to its release
    notes: list[str]


@dataclass
class _Candidates:
    """Release joint states on every IK branch near and away from the plan's release, ranked by
    ``cost``: ``q`` [M, 6], their TCP positions [M, 3], tool tilt, offset from the plan's release
    point and IK branch."""

    q: np.ndarray
    pos: np.ndarray
    tilt: np.ndarray
    offset: np.ndarray
    branch: np.ndarray
    cost: np.ndarray


@dataclass
class _Speeds:
    """Per candidate and launch elevation: the joint velocity that gives the landing speed and
    its largest joint-speed ratio; per candidate the best elevation and whether it is fast
    enough within ``allowed`` (1 - the speed margin)."""

    elev: np.ndarray  # [E] rad
    jv: np.ndarray  # [M, 3, 6] translational Jacobians
    vmax: np.ndarray  # [6] rad/s
    bound: np.ndarray  # [M, E] fastest tool speed along the launch direction (closed-form bound)
    qd: np.ndarray  # [M, E, 6]
    ratio: np.ndarray  # [M, E]
    best: np.ndarray  # [M] elevation index
    feasible: np.ndarray  # [M] bool
    allowed: float


@dataclass
class _Lines:
    """The throw lines (wind-up, release, braking) of a batch of candidates ``idx``, one per
    release joint velocity (``per`` of them per candidate: the pseudo-inverse's and null-space
    variants), with which pass the screen and why the others fail."""

    idx: np.ndarray
    qd: np.ndarray  # [len(idx) * per, 6]
    per: int
    ok: np.ndarray
    why: list[str]


@dataclass
class _Release:
    """A release that builds into a throw within every limit."""

    index: int  # candidate
    elevation: int  # index into _Speeds.elev
    candidate: ReleaseCandidate
    built: _Built
    qd: np.ndarray  # [6] rad/s
    v: np.ndarray  # [3] m/s tool velocity
    ratio: float


def _aim(
    plan: CartesianPlan, placed: PlacedPlan, config: RobotConfig, physics: ThrowPhysics
) -> _Aim:
    """The plan's release waypoint, the bottle's release point, and the backswing waypoint."""
    if placed.target is None:
        raise PlanningError("--method throw needs the plan's target (the tx, ty, tz columns)")
    r = plan.release_index(config.release.threshold)
    if r is None:
        raise PlanningError(
            f"the release output never exceeds {config.release.threshold}: nothing to throw"
        )
    target = placed.target
    centre = placed.poses[r, :3, 3].copy()
    if physics.object_offset is not None:
        quat = np.asarray(plan.orientations[r], dtype=np.float64)
        world = Rotation.from_quat(quat / np.linalg.norm(quat)).apply(physics.object_offset)
        centre = centre + config.placement.rotation().apply(world)
    d_h = target[:2] - centre[:2]
    if np.linalg.norm(d_h) < 1e-6:
        raise PlanningError("the target lies straight below the release point")
    d_h /= np.linalg.norm(d_h)
    along = (placed.poses[: r + 1, :2, 3] - centre[:2]) @ d_h
    return _Aim(r, target, centre, placed.poses[r, :3, :3], int(np.argmin(along)))


def _backswing(placed: PlacedPlan, aim: _Aim, config: RobotConfig) -> _Backswing:
    """The plan's backswing when the arm can follow it within every limit; else the throw starts
    from the start pose and the wind-up replaces it."""
    notes: list[str] = []
    try:
        path, approach = _approach(placed, aim.backswing, config)
        if approach is not None:
            t_a = np.union1d(dense_times(approach.duration, config.limits.check_rate_hz), [0.0])
            check_clearance(t_a, approach.evaluate(t_a, 0), approach.evaluate(t_a, 1), config)
    except PlanningError as exc:
        notes.append(f"the plan's backswing is not followed ({exc}); the wind-up replaces it")
        path, approach = _start_path(config, placed), None
    q_end = path.q[-1] if approach is not None else path.q[0]
    since = placed.times[aim.backswing if approach is not None else 0]
    demo_runup = float(placed.times[aim.release_waypoint] - since)
    return _Backswing(path, approach, path.q[0].copy(), q_end, demo_runup, notes)


def _release_candidates(aim: _Aim, swing: _Backswing, config: RobotConfig) -> _Candidates:
    """Candidate release poses on every IK branch, continuous with the end of the backswing,
    that keep the joint limits and singularity margins; nearest to the plan's release first, a
    branch change or a long reposition costing a little."""
    poses, tilt_all = _sample_poses(aim.centre, aim.rotation, config)
    flange = poses @ np.linalg.inv(config.tool.matrix())
    sols, valid = config.arm().ik_all(flange)
    pi, bi = np.nonzero(valid)
    q = sols[pi, bi]
    q = q + 2 * np.pi * np.round((swing.q_end - q) / (2 * np.pi))
    keep = ~_state_problems(q, poses[pi], config, clearance=False)
    if not keep.any():
        raise PlanningError(
            "no release pose in the arm's reach keeps the joint limits, singularity margins "
            "and clearances (searched near the plan's release and across the workspace)"
        )
    q, pi, bi = q[keep], pi[keep], bi[keep]
    pos = poses[pi, :3, 3]
    tilt = tilt_all[pi]
    offset = np.linalg.norm(pos - aim.centre, axis=1)
    cost = (
        offset
        + TILT_COST_M_PER_RAD * tilt
        + BRANCH_COST_M * ~(bi == swing.path.branch)
        + MOVE_COST_M_PER_RAD * np.abs(q - swing.q_end).max(axis=1)
    )
    return _Candidates(q, pos, tilt, offset, bi, cost)


def _release_speeds(
    cands: _Candidates, target: np.ndarray, config: RobotConfig, physics: ThrowPhysics
) -> _Speeds:
    """The required speed for every candidate x elevation (interpolated table), the fastest the
    joints allow (closed-form bound) and a feasible joint velocity (weighted pseudo-inverse);
    where the bound allows what the pseudo-inverse does not, the exact min-max LP decides (the
    fastest releases: far targets), for the candidates the bound ranks best."""
    tc = config.throw
    lo, hi = np.radians(tc.elevation_deg)
    elev = np.arange(lo, hi + 1e-9, np.radians(tc.elevation_step_deg))
    if len(elev) == 0:
        elev = np.array([lo])
    pos = cands.pos
    speed = _speeds(pos, target, elev, config, physics.drag_k)  # [m, ne]
    p_rep = np.repeat(pos, len(elev), axis=0)
    u = launch_direction(p_rep, target, np.tile(elev, len(pos))).reshape(len(pos), len(elev), 3)
    jv = config.arm().jacobian(cands.q, tool=config.tool.matrix())[:, :3, :]  # [m, 3, 6]
    vmax = config.limits.velocity
    bound = max_speed_bound(jv[:, None], u, vmax)  # [m, ne]
    allowed = 1.0 - tc.speed_margin
    finite = np.isfinite(speed)
    v_all = np.where(finite, speed, 0.0)[..., None] * u
    qd_w = _weighted_velocity(jv[:, None], v_all, vmax)  # [m, ne, 6]
    tool_ok = np.where(finite, speed, np.inf) <= config.limits.tool_speed
    ratio_w = np.where(finite & tool_ok, np.abs(qd_w / vmax).max(axis=2), np.inf)
    ratio_lb = np.where(finite & tool_ok, speed / np.maximum(bound, 1e-12), np.inf)
    maybe = np.flatnonzero((ratio_lb.min(axis=1) <= allowed) & (ratio_w.min(axis=1) > allowed))
    if np.sum(ratio_w.min(axis=1) <= allowed) >= LP_CANDIDATES:
        maybe = maybe[:0]  # enough candidates without it
    for i in maybe[np.argsort(ratio_lb[maybe].min(axis=1))][:LP_CANDIDATES]:
        for j in np.argsort(ratio_lb[i])[:2]:
            qd_lp, rr = min_ratio_velocity(jv[i], v_all[i, j], vmax, least_motion=False)
            if rr <= allowed and rr < ratio_w[i, j]:
                qd_w[i, j], ratio_w[i, j] = qd_lp, rr
    best = np.argmin(ratio_w, axis=1)
    feasible = ratio_w[np.arange(len(cands.q)), best] <= allowed
    return _Speeds(elev, jv, vmax, bound, qd_w, ratio_w, best, feasible, allowed)


def _clear_release_states(idx: np.ndarray, cands: _Candidates, config: RobotConfig) -> np.ndarray:
    """The candidates of ``idx`` whose release state itself clears the table and the arm."""
    table, self_d = clearances(cands.q[idx], config)
    col = config.collision
    return idx[(table >= col.table_clearance_m) & (self_d >= col.self_clearance_m)]


def _throw_lines(
    idx: np.ndarray,
    cands: _Candidates,
    speeds: _Speeds,
    q_end: np.ndarray,
    config: RobotConfig,
    rng: np.random.Generator,
) -> _Lines:
    """The throw lines of candidates ``idx``, one per release joint velocity (the
    pseudo-inverse's and its null-space variants), screened for joint limits and clearances."""
    qd0 = speeds.qd[idx, speeds.best[idx]]
    variants = _nullspace_variants(
        speeds.jv[idx], qd0, speeds.vmax, speeds.allowed, rng, config.throw.braking_variants
    )
    qds = np.concatenate([qd0[:, None], variants], axis=1)  # [c, 1 + nv, 6]
    per = qds.shape[1]
    qd_flat = qds.reshape(-1, 6)
    samples, _ = _line_samples(q_end, np.repeat(cands.q[idx], per, axis=0), qd_flat, config)
    ok, why = _screen(samples, config)
    return _Lines(idx, qd_flat, per, ok, why)


def _try_release(
    flat: int,
    lines: _Lines,
    aim: _Aim,
    swing: _Backswing,
    cands: _Candidates,
    speeds: _Speeds,
    config: RobotConfig,
    physics: ThrowPhysics,
) -> _Release | str:
    """Line ``flat`` of ``lines`` built into a throw: the exact release velocity with the same
    null-space choice, then wind-up, run-up and braking; the reason as text when it fails."""
    tc = config.throw
    i = int(lines.idx[flat // lines.per])
    j = int(speeds.best[i])
    pos = cands.pos[i]
    v_rel = release_velocity(
        pos, aim.target, float(speeds.elev[j]), physics.drag_k, tc.gravity, tc.flight_step_s
    )
    if v_rel is None:
        return "no ballistic solution"
    jv, vmax, qd = speeds.jv[i], speeds.vmax, lines.qd[flat]
    qd_fix = qd + _weighted_velocity(jv, v_rel - jv @ qd, vmax)
    rr = float(np.abs(qd_fix / vmax).max())
    if rr > speeds.allowed + 1e-6:
        return "joint speeds at release beyond the margin"
    cand = ReleaseCandidate(
        cands.q[i], pos, float(cands.offset[i]), float(cands.tilt[i]), float(cands.cost[i])
    )
    try:
        built = _build(swing.q_end, swing.approach, cand, qd_fix, config)
    except PlanningError as exc:
        return str(exc)
    return _Release(i, j, cand, built, qd_fix, v_rel, rr)


def _throw_plan(
    rel: _Release, aim: _Aim, swing: _Backswing, cands: _Candidates, speeds: _Speeds, tries: int
) -> ThrowPlan:
    """The ThrowPlan of the release that built, after ``tries`` candidates."""
    return ThrowPlan(
        evaluate=rel.built.evaluate,
        approach=swing.approach,
        approach_path=swing.path,
        backswing=aim.backswing,
        release_waypoint=aim.release_waypoint,
        release_time=rel.built.release_time,
        q_release=cands.q[rel.index],
        qd_release=rel.qd,
        v_release=rel.v,
        elevation=float(speeds.elev[rel.elevation]),
        candidate=rel.candidate,
        ratio=rel.ratio,
        runup_duration=rel.built.runup,
        brake_duration=rel.built.brake,
        demo_runup=swing.demo_runup,
        attempts=tries,
        notes=swing.notes,
        target=aim.target,
        start_q=swing.q_start,
        limits=rel.built.limits,
        branch=int(cands.branch[rel.index]),
        clearance=rel.built.clearance,
    )


def _search(
    aim: _Aim,
    swing: _Backswing,
    cands: _Candidates,
    speeds: _Speeds,
    config: RobotConfig,
    physics: ThrowPhysics,
) -> ThrowPlan:
    """The cheapest fast-enough candidate whose throw builds within every limit, tried in cost
    order in batches; PlanningError with the most common reason when none does."""
    tc = config.throw
    feasible = speeds.feasible
    order = np.flatnonzero(feasible)[np.argsort(cands.cost[feasible], kind="stable")]
    rng = np.random.default_rng(tc.seed + 1)
    reasons: list[str] = []
    attempts = 0
    for start in range(0, min(len(order), tc.max_candidates), SEARCH_CHUNK):
        idx = _clear_release_states(order[start : start + SEARCH_CHUNK], cands, config)
        if not len(idx):
            reasons.append("release state too close to the table or the arm")
            continue
        lines = _throw_lines(idx, cands, speeds, swing.q_end, config, rng)
        reasons += [w for w in lines.why if w]
        for flat in np.flatnonzero(lines.ok):
            if attempts >= tc.max_attempts:
                break
            attempts += 1
            got = _try_release(int(flat), lines, aim, swing, cands, speeds, config, physics)
            if isinstance(got, str):
                reasons.append(got)
                continue
            if attempts > 1 or start > 0:
                swing.notes.append(
                    f"release candidate {start + flat // lines.per + 1} by cost (offset, tilt, "
                    "branch change) was the first whose wind-up, run-up and braking keep every "
                    "limit"
                )
            return _throw_plan(got, aim, swing, cands, speeds, attempts)
        if attempts >= tc.max_attempts:
            break
    common = Counter(reasons).most_common(1)[0][0] if reasons else "none tried"
    raise PlanningError(
        f"no throw within the limits: {int(feasible.sum())} release poses are fast enough for the "
        f"target, but every wind-up, run-up or braking tried ({min(len(order), tc.max_candidates)}"
        f" poses x {tc.braking_variants + 1} braking directions) breaks a limit (most often: "
        f"{common})"
    )


def plan_throw_motion(
    plan: CartesianPlan, config: RobotConfig, physics: ThrowPhysics
) -> tuple[ThrowPlan, PlacedPlan]:
    """Search the release state and build approach + run-up + braking (module docstring): aim
    from the plan, its backswing, release candidates across the reach, their release speeds,
    then the cheapest one whose throw keeps every limit."""
    placed = place_plan(plan, config)
    aim = _aim(plan, placed, config, physics)
    swing = _backswing(placed, aim, config)
    cands = _release_candidates(aim, swing, config)
    speeds = _release_speeds(cands, aim.target, config, physics)
    if not speeds.feasible.any():
        raise PlanningError(
            _out_of_reach(cands.pos, speeds.bound, speeds.elev, aim.target, config, physics)
        )
    return _search(aim, swing, cands, speeds, config, physics), placed


def _out_of_reach(
    pos: np.ndarray,
    bound: np.ndarray,
    elev: np.ndarray,
    target: np.ndarray,
    config: RobotConfig,
    physics: ThrowPhysics,
) -> str:
    """Refusal text for a target no release state reaches: how far the farthest throw toward it
    lands (each candidate's fastest release toward the target within the joint-speed margin and
    the tool-speed limit, flown with the drag model) and what would make it reachable."""
    tc = config.throw
    allowed = 1.0 - tc.speed_margin
    s_max = np.minimum(bound * allowed, config.limits.tool_speed)  # [m, ne]
    top = np.argsort(-s_max.max(axis=1))[:50]
    m, ne = len(top), len(elev)
    p0 = np.repeat(pos[top], ne, axis=0)
    e = np.tile(elev, m)
    u = launch_direction(p0, target, e)
    state = np.column_stack([p0, s_max[top].reshape(-1, 1) * u])
    land, _ = fly_to_plane(state, physics.drag_k, float(target[2]), tc.gravity, 0.01)
    reach = np.hypot(*(land[:, :2] - p0[:, :2]).T)
    need = np.hypot(*(target[:2] - p0[:, :2]).T)
    gap = np.where(np.isfinite(reach), need - reach, np.inf)
    k = int(np.argmin(gap))
    if not np.isfinite(gap[k]):
        return (
            "out of reach: no release point the arm reaches lies above the target with a "
            "ballistic flight to it (the target must be below the release)"
        )
    if gap[k] <= 0:
        return (
            "no release state throws to the target within every limit: the fastest releases "
            f"would reach it ({-gap[k]:.2f} m to spare) but not with the velocity the drag "
            "flight needs at an elevation the search allows (throw.elevation_deg)"
        )
    return (
        f"out of reach: the farthest throw the {config.arm().name.upper()} can make toward the "
        f"target (joints within {100 * allowed:.0f}% of their speed limits, tool <= "
        f"{config.limits.tool_speed:.1f} m/s, "
        f"drag k = {physics.drag_k:.3f} 1/m) lands {reach[k]:.2f} m from its release at "
        f"{np.degrees(e[k]):.0f} deg elevation; the target is {need[k]:.2f} m away: {gap[k]:.2f} m "
        f"too far. Move the robot base {gap[k] + 0.05:.2f} m toward the target (mimic place) or "
        "aim closer"
    )


def runup_distance(qd: np.ndarray, config: RobotConfig) -> float:
    """Length (joint-space, rad) of the shortest straight run-up from rest to ``qd`` (zero final
    acceleration) under the per-joint acceleration and jerk limits: along the unit direction
    ``e = qd / |qd|`` the scalar limits are ``a = min_j a_j / |e_j|``, ``j = min_j j_j / |e_j|``;
    a time-optimal ramp to speed ``v`` lasts ``v / a + a / j`` (or ``2 sqrt(v / j)`` when ``a`` is
    not reached) and, symmetric, covers ``v T / 2``. Braking from ``qd`` to rest needs the same."""
    v = float(np.linalg.norm(qd))
    if v < 1e-12:
        return 0.0
    lim = line_limits(qd / v, np.full(6, np.inf), config.limits.acceleration, config.throw.jerk)
    return float(ramp_distance(v, lim.a, lim.j))


@dataclass
class _Built:
    evaluate: _Piecewise
    runup: float  # s, reposition + ramp to the release
    brake: float  # s
    release_time: float  # s from the trajectory start
    limits: LimitReport
    clearance: ClearanceReport


def _build(
    q_b: np.ndarray,
    approach: TimedTrajectory | None,
    cand: ReleaseCandidate,
    qd: np.ndarray,
    config: RobotConfig,
) -> _Built:
    """Approach, then the throw as one straight line in joint space through the release state:
    reposition (rest to rest, :func:`~mimic.robot.line_profile.rest_to_rest`) from the end of
    the backswing to the wind-up state, run-up along the line to (q_rel, qd) with zero
    acceleration and braking along it to rest (:func:`~mimic.robot.line_profile.through`), all
    jerk-limited, then checked densely. Returns the evaluator, run-up (reposition + ramp) and
    braking durations and the release time."""
    lim = config.limits
    throw_line, t_up = through(cand.q, qd, lim.acceleration, config.throw.jerk)
    q_w = throw_line(np.array([0.0]))[0]
    move = rest_to_rest(q_b, q_w, lim.velocity, lim.acceleration, config.throw.jerk)
    ev = _Piecewise()
    if approach is not None:
        ev.add(approach.duration, approach.evaluate)
    t_b = ev.duration
    if move.duration > 1e-6:
        ev.add(move.duration, move)
    t_rel = ev.duration + t_up
    ev.add(throw_line.duration, throw_line)
    q_end = throw_line(np.array([throw_line.duration]))[0]
    ev.add(0.05, _hold(q_end))  # settle: the stream ends at rest
    try:
        limits = check_trajectory(ev, ev.duration, config, ev.knots)
    except LimitExceeded as exc:
        raise PlanningError(str(exc)) from None
    t = np.union1d(dense_times(ev.duration, config.limits.check_rate_hz), ev.knots)
    qs = ev(t, 0)
    # (no singularity check on the run-up and braking: they are planned in joint space, with no
    # inverse kinematics to blow up; the release state itself keeps the singularity margins)
    rep = clearance_report(t, qs, ev(t, 1), config)
    why = clearance_problem(rep, config)
    if why is not None:
        when = {"table": rep.table_time, "self": rep.self_time}.get(
            "table" if "table" in why else "self" if "self" in why else "", rep.tool_speed_time
        )
        phase = (
            "backswing"
            if when < t_b
            else "wind-up"
            if when < t_b + move.duration
            else "run-up"
            if when < t_rel
            else "braking"
        )
        raise PlanningError(f"{phase}: {why}")
    return _Built(ev, move.duration + t_up, throw_line.duration - t_up, t_rel, limits, rep)


def throw_trigger(
    evaluate: Any,
    duration: float,
    t_release: float,
    waypoint: int,
    config: RobotConfig,
) -> ReleaseTrigger:
    """Trigger state whose tolerance box the joints first enter ``gripper_delay_s`` before the
    planned release (so the gripper is open at ``t_release``); the tolerance is halved until no
    earlier part of the trajectory enters that box."""
    delay = config.throw.gripper_delay_s
    t_cmd = max(t_release - delay, 0.0)
    tol = config.release.tolerance_rad
    tool = config.tool.matrix()
    t_all = dense_times(duration, 2000.0)
    q_all = evaluate(t_all, 0)
    step = 5e-5
    for _ in range(8):
        lo_t = max(t_cmd - 0.3, 0.0)
        t = np.arange(lo_t, min(t_cmd + 0.3, duration), step)
        qq = evaluate(t, 0)
        k_cmd = int(np.searchsorted(t, t_cmd))
        lo, hi = k_cmd, len(t) - 1
        if (e := first_sample_within(qq, qq[hi], tol)) is not None and e >= k_cmd:
            while hi - lo > 1:  # the first-entry index grows with the trigger index
                mid = (lo + hi) // 2
                e = first_sample_within(qq, qq[mid], tol)
                if e is not None and e >= k_cmd:
                    hi = mid
                else:
                    lo = mid
            q_trig = qq[hi]
            first = first_sample_within(q_all, q_trig, tol)
            if first is not None and t_all[first] >= t_cmd - 2e-3:
                e = first_sample_within(qq, q_trig, tol)
                t_fire = float(t[e])
                break
        tol *= 0.5
    else:
        raise PlanningError("no release trigger state is reached only at the release")
    both = np.array([t_fire, t_release])
    qs, qds = evaluate(both, 0), evaluate(both, 1)
    v = tool_velocity(qs, qds, tool, config.arm())
    return ReleaseTrigger(
        waypoint=waypoint,
        positions=q_trig,
        tolerance=tol,
        waypoint_time=t_release,
        time=t_fire,
        tool_position=config.arm().fk(qs[1], tool=tool)[:3, 3],
        tool_velocity=v[1],
        waypoint_tool_velocity=v[1],
        max_joint_error=float(np.abs(qs[0] - q_trig).max()),
        gripper_delay=t_release - t_fire,
    )


def _point_times(ev: _Piecewise, trigger: ReleaseTrigger) -> np.ndarray:
    """The exported points' times: POINT_RATE_HZ, every knot of the pieces and the trigger
    instant (points closer than 1 us merged)."""
    n = max(int(np.ceil(ev.duration * POINT_RATE_HZ - 1e-9)), 1)
    times = np.union1d(np.linspace(0.0, ev.duration, n + 1), [*ev.knots, trigger.time])
    return times[np.concatenate([[True], np.diff(times) > 1e-6])]


def _throw_notes(tp: ThrowPlan) -> list[str]:
    """The search's notes, the backswing's, and a run-up longer than the plan's."""
    notes = list(tp.notes)
    if tp.approach is not None:
        notes += [f"backswing: {n_}" for n_ in tp.approach.notes]
    late = tp.runup_duration - tp.demo_runup
    if late > 1e-3:
        notes.append(
            f"run-up {tp.runup_duration:.3f} s: {late:.3f} s longer than the plan's backswing -> "
            "release (the fastest the acceleration and jerk limits allow)"
        )
    return notes


def _predicted_landing(
    trigger: ReleaseTrigger, tp: ThrowPlan, physics: ThrowPhysics, config: RobotConfig
) -> tuple[np.ndarray, float]:
    """Where the planned release lands (fine RK4 of the same drag model) and its flight time."""
    state = np.concatenate([trigger.tool_position, trigger.tool_velocity])[None]
    landing, flight = fly_to_plane(
        state,
        physics.drag_k,
        float(tp.target[2]),
        config.throw.gravity,
        0.5 * config.throw.flight_step_s,
    )
    return landing[0], float(flight[0])


def _throw_summary(
    tp: ThrowPlan,
    placed: PlacedPlan,
    trigger: ReleaseTrigger,
    physics: ThrowPhysics,
    config: RobotConfig,
) -> dict[str, Any]:
    """The TRAJ.json ``summary`` of a throw: timing, limits, the release and its physics."""
    ev, report, cand = tp.evaluate, tp.limits, tp.candidate
    landing, flight = _predicted_landing(trigger, tp, physics, config)
    return {
        "duration": ev.duration,
        "demonstrated_duration": float(placed.times[-1]),
        "time_optimal_duration": None,
        "time_scale": 1.0,
        "peak_velocity": report.peak_velocity.tolist(),
        "velocity_limit": config.limits.velocity.tolist(),
        "peak_velocity_ratio": report.velocity_ratio,
        "peak_acceleration": report.peak_acceleration.tolist(),
        "acceleration_limit": config.limits.acceleration.tolist(),
        "peak_acceleration_ratio": report.acceleration_ratio,
        "ik_branch": tp.approach_path.branch,
        "waypoints": int(len(tp.approach_path.q)),
        "release_time": trigger.open_time,
        "release_speed": float(np.linalg.norm(trigger.tool_velocity)),
        "release_elevation_deg": float(np.degrees(tp.elevation)),
        "release_offset_m": cand.offset,
        "release_tilt_deg": float(np.degrees(cand.tilt)),
        "release_joint_speed_ratio": tp.ratio,
        "plan_release_time": float(placed.times[tp.release_waypoint]),
        "backswing_waypoint": tp.backswing,
        "approach_duration": tp.approach.duration if tp.approach is not None else 0.0,
        "backswing_followed": tp.approach is not None,
        "release_ik_branch": int(tp.branch),
        "runup_duration": tp.runup_duration,
        "brake_duration": tp.brake_duration,
        "candidates_tried": tp.attempts,
        "drag_k": physics.drag_k,
        "drag_source": physics.drag_source,
        "object_offset": None if physics.object_offset is None else physics.object_offset.tolist(),
        "object_offset_source": physics.offset_source,
        "predicted_landing": landing.tolist(),
        "predicted_flight_time": flight,
        "gripper_delay": trigger.gripper_delay,
        **tp.clearance.to_json(),
    }


def _throw_waypoints(tp: ThrowPlan) -> tuple[np.ndarray, np.ndarray]:
    """When each waypoint is reached and its joint state: the backswing's (or the start), then
    the release."""
    times = np.concatenate(
        [tp.approach.waypoint_times if tp.approach is not None else [0.0], [tp.release_time]]
    )
    path_q = tp.approach_path.q if tp.approach is not None else tp.approach_path.q[:1]
    return times, np.vstack([path_q, tp.q_release])


def plan_throw(
    plan: CartesianPlan,
    config: RobotConfig | None = None,
    *,
    drag_k: float | None = None,
    object_offset: np.ndarray | None = None,
    dataset: str | os.PathLike[str] | None = None,
) -> JointTrajectory:
    """``mimic plan --method throw``: a checked JointTrajectory whose bottle lands on the target.

    ``drag_k`` (1/m) overrides the drag coefficient, ``object_offset`` [3] (m, effector frame)
    the bottle's offset from the tracked tool; ``dataset`` (a dataset or run folder) supplies both
    from the demonstrations (see :func:`mimic.robot.release_physics.resolve_physics`).
    """
    config = config or RobotConfig()
    physics = resolve_physics(config, drag_k, object_offset, dataset)
    tp, placed = plan_throw_motion(plan, config, physics)
    ev = tp.evaluate
    trigger = throw_trigger(ev, ev.duration, tp.release_time, tp.release_waypoint, config)
    times = _point_times(ev, trigger)
    wp_t, wp_q = _throw_waypoints(tp)
    return JointTrajectory(
        joint_names=config.arm().joint_names,
        times=times,
        positions=ev(times, 0),
        velocities=ev(times, 1),
        accelerations=ev(times, 2),
        duration=ev.duration,
        timing="throw",
        release=trigger,
        target=placed.target,
        config=config,
        waypoint_times=wp_t,
        waypoint_positions=wp_q,
        report=tp.limits,
        notes=_throw_notes(tp),
        summary=_throw_summary(tp, placed, trigger, physics, config),
        evaluate=ev,
    )
