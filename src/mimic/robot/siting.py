"""Where to put the robot (``mimic place``): a base position and yaw that make a session throwable.

A throw target is given relative to the human's motion start (the mocap datum of the plans), in
mocap axes; in the robot base frame it is ``p_s + C (t - d)`` with ``p_s`` the start TCP, ``C``
the mocap -> base rotation (``placement.mocap_to_robot_rpy_deg``) and ``d`` the base's
displacement from its default place (``placement.base_offset_m``). This module searches ``d``
(horizontal) and the yaw of ``C`` so that the session's training targets are throwable:

1. **Reach test, vectorized over everything**: release states sampled across the arm's reach
   (:func:`mimic.robot.throw._sample_poses`, every IK branch, the clearance rules), each with the
   linear map ``G`` from a tool velocity to joint-speed ratios (the weighted pseudo-inverse of
   the release planner); for a placement and a target the required speed ``s(e)`` of every
   release point and elevation (the drag table of the planner) gives the ratio
   ``s max_j |G u|_j``; a target is *reachable* when some release state and elevation keep the
   speed margin and the tool-speed limit. A grid of placements, each scored by the share of
   targets reachable, then the mean best ratio (margin), then the distance moved.
2. **Check**: the full planner (:func:`mimic.robot.throw.plan_throw`) on every target with a
   demonstration's own plan aimed at it, for the default placement and the proposed one: the
   share that really plans (wind-up and braking within every limit).

The result is written in robot.toml form (``[placement]`` ``base_offset_m`` and
``mocap_to_robot_rpy_deg``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mimic.dataset import load_dataset, run_dataset_path
from mimic.errors import MimicError, PlanningError
from mimic.features import TARGET
from mimic.plan import plan_from_features
from mimic.robot.ballistics import launch_direction
from mimic.robot.config import RobotConfig
from mimic.robot.release_physics import resolve_physics
from mimic.robot.throw import _sample_poses, _speeds, _state_problems, plan_throw


@dataclass
class PlacementResult:
    """A proposed placement and how much of the session it covers."""

    base_offset_m: tuple[float, float, float]
    yaw_deg: float
    reach_share: float  # training targets the reach test finds throwable
    default_reach_share: float
    planned_share: float | None  # targets the full planner plans (None: not checked)
    default_planned_share: float | None
    n_targets: int
    base_in_mocap: tuple[float, float, float]  # base position relative to the motion start
    refusals: dict[str, int] = field(default_factory=dict)

    def toml(self, config: RobotConfig) -> str:
        """The ``[placement]`` keys of robot.toml."""
        r, p, _ = config.placement.mocap_to_robot_rpy_deg
        d = self.base_offset_m
        return (
            "# proposed by mimic place: the robot base relative to the motion start (mocap axes) "
            f"at ({self.base_in_mocap[0]:+.3f}, {self.base_in_mocap[1]:+.3f}, "
            f"{self.base_in_mocap[2]:+.3f}) m\n"
            "[placement]\n"
            f"base_offset_m = [{d[0]:.3f}, {d[1]:.3f}, {d[2]:.3f}]\n"
            f"mocap_to_robot_rpy_deg = [{r:.1f}, {p:.1f}, {self.yaw_deg:.1f}]\n"
        )


def session_targets(dataset: str | os.PathLike[str]) -> tuple[np.ndarray, list[Any], Path]:
    """Targets [N, 3] (relative to the motion start, mocap axes) and the plans of a dataset's
    kept demonstrations (``dataset``: a dataset folder or a run folder)."""
    p = Path(dataset)
    if (p / "run.json").is_file():
        p = run_dataset_path(p)
    ds = load_dataset(p)
    plans = [plan_from_features(ds.sequence(d.id)) for d in ds.kept()]
    if not plans:
        raise MimicError(f"{p}: no kept demonstrations")
    seqs = [ds.sequence(d.id) for d in ds.kept()]
    targets = np.array([s[0, TARGET] for s in seqs], dtype=np.float64)
    return targets, plans, p


class ReleaseReach:
    """Release states across the reach and their velocity maps (independent of the target)."""

    def __init__(self, config: RobotConfig, n: int = 900) -> None:
        cfg = config.model_copy(deep=True)
        cfg.throw = cfg.throw.model_copy(update={"candidates": 1, "wide_candidates": n})
        poses, _ = _sample_poses(np.array([0.3, 0.0, 0.5]), np.eye(3), cfg)
        poses = poses[2:]  # the wide sample only
        sols, valid = config.arm().ik_all(poses @ np.linalg.inv(config.tool.matrix()))
        pi, bi = np.nonzero(valid)
        q = sols[pi, bi]
        keep = ~_state_problems(q, poses[pi], config)
        self.q = q[keep]
        self.pos = poses[pi[keep], :3, 3]
        jv = config.arm().jacobian(self.q, tool=config.tool.matrix())[:, :3, :]
        w = config.limits.velocity
        a = jv * w
        aat = np.einsum("mij,mkj->mik", a, a)
        # ratio map: qd / w = A^T (A A^T)^-1 v
        self.g = np.einsum("mij,mik->mjk", a, np.linalg.inv(aat + 1e-12 * np.eye(3)))  # [M,6,3]

    def best_ratio(
        self, targets: np.ndarray, config: RobotConfig, k: float, chunk: int = 8
    ) -> np.ndarray:
        """Smallest joint-speed ratio [T] over release states and elevations that throws to each
        target (base frame; inf: none within the tool-speed limit)."""
        tc = config.throw
        lo, hi = np.radians(tc.elevation_deg)
        elev = np.arange(lo, hi + 1e-9, np.radians(tc.elevation_step_deg))
        out = np.full(len(targets), np.inf)
        for t_i, tgt in enumerate(targets):
            speed = _speeds(self.pos, tgt, elev, config, k)  # [M, E]
            m, ne = speed.shape
            u = launch_direction(np.repeat(self.pos, ne, axis=0), tgt, np.tile(elev, m))
            ratio = np.abs(np.einsum("mjk,mek->mej", self.g, u.reshape(m, ne, 3))).max(axis=2)
            r = speed * ratio
            r = np.where(np.isfinite(speed) & (speed <= config.limits.tool_speed), r, np.inf)
            out[t_i] = float(np.min(r)) if r.size else np.inf
        return out


def _with(config: RobotConfig, offset: np.ndarray, yaw: float) -> RobotConfig:
    cfg = config.model_copy(deep=True)
    r, p, _ = cfg.placement.mocap_to_robot_rpy_deg
    cfg.placement = cfg.placement.model_copy(
        update={
            "base_offset_m": tuple(float(x) for x in offset),
            "mocap_to_robot_rpy_deg": (r, p, float(yaw)),
        }
    )
    return cfg


def targets_in_base(targets: np.ndarray, config: RobotConfig) -> np.ndarray:
    """Targets (relative to the motion start, mocap axes) in the base frame (placement.py)."""
    c = config.placement.rotation()
    p_s = config.start_pose()[:3, 3]
    return p_s + c.apply(targets - np.asarray(config.placement.base_offset_m))


def planned_share(
    targets: np.ndarray, plans: list[Any], config: RobotConfig, dataset: Path
) -> tuple[float, dict[str, int]]:
    """Share of ``targets`` the full throw planner plans, each with the plan of the
    demonstration whose target is nearest, aimed at it; and the refusal reasons."""
    own = np.array([p.target for p in plans], dtype=np.float64)
    ok = 0
    why: dict[str, int] = {}
    for t in targets:
        base = plans[int(np.argmin(np.linalg.norm(own - t, axis=1)))]
        plan = type(base)(base.times, base.positions, base.orientations, base.release, t)
        try:
            plan_throw(plan, config, dataset=dataset)
            ok += 1
        except PlanningError as exc:
            key = str(exc).split(":")[0][:60]
            why[key] = why.get(key, 0) + 1
    return ok / max(len(targets), 1), why


def propose_placement(
    dataset: str | os.PathLike[str],
    config: RobotConfig | None = None,
    *,
    n_targets: int = 30,
    check: bool = True,
    offsets_x: np.ndarray | None = None,
    offsets_y: np.ndarray | None = None,
    yaws_deg: np.ndarray | None = None,
) -> PlacementResult:
    """Search the base offset (x, y; mocap axes) and yaw that make the most of the session's
    training targets throwable (module docstring)."""
    config = config or RobotConfig()
    targets, plans, ds_path = session_targets(dataset)
    if len(targets) > n_targets:
        targets = targets[np.linspace(0, len(targets) - 1, n_targets).round().astype(int)]
    k = resolve_physics(config, source=ds_path).drag_k
    reach = ReleaseReach(config)
    d0 = np.asarray(config.placement.base_offset_m, dtype=np.float64)
    yaw0 = float(config.placement.mocap_to_robot_rpy_deg[2])
    # the throw direction in mocap axes (the mean target direction): offsets along it first
    xs = np.linspace(-2.0, 0.6, 14) if offsets_x is None else offsets_x
    ys = np.linspace(-0.45, 0.45, 5) if offsets_y is None else offsets_y
    yaws = yaw0 + np.array([-30.0, 0.0, 30.0]) if yaws_deg is None else yaws_deg
    mean_dir = np.mean(targets[:, :2], axis=0)
    along = mean_dir / max(float(np.linalg.norm(mean_dir)), 1e-9)
    side = np.array([-along[1], along[0]])

    def score(cfg: RobotConfig) -> tuple[float, float]:
        """(share reachable, share reachable with 20% of the allowed joint speeds to spare)."""
        r = reach.best_ratio(targets_in_base(targets, cfg), cfg, k)
        allowed = 1.0 - cfg.throw.speed_margin
        return float(np.mean(r <= allowed)), float(np.mean(r <= 0.8 * allowed))

    # most targets reachable, then most with room to spare, then the least move
    default_share, default_room = score(config)
    best = (default_share, default_room, -0.0, d0, yaw0)
    for yaw in yaws:
        for x in xs:
            for y in ys:
                d = d0.copy()
                d[:2] += -x * along + y * side  # x < 0: toward the targets
                cfg = _with(config, d, float(yaw))
                share, room = score(cfg)
                moved = float(np.linalg.norm(d - d0)) + abs(float(yaw) - yaw0) / 180.0
                cand = (share, room, -moved, d, float(yaw))
                if cand[:3] > best[:3]:
                    best = cand
    share, _, _, d, yaw = best
    chosen = _with(config, d, yaw)
    c = chosen.placement.rotation()
    base = -c.inv().apply(chosen.start_pose()[:3, 3]) + d
    res = PlacementResult(
        base_offset_m=(float(d[0]), float(d[1]), float(d[2])),
        yaw_deg=float(yaw),
        reach_share=share,
        default_reach_share=default_share,
        planned_share=None,
        default_planned_share=None,
        n_targets=len(targets),
        base_in_mocap=(float(base[0]), float(base[1]), float(base[2])),
    )
    if check:
        res.default_planned_share, _ = planned_share(targets, plans, config, ds_path)
        res.planned_share, res.refusals = planned_share(targets, plans, chosen, ds_path)
    return res


def describe_placement(res: PlacementResult) -> list[str]:
    """What ``mimic place`` prints."""
    lines = [
        f"placement: base offset ({res.base_offset_m[0]:+.3f}, {res.base_offset_m[1]:+.3f}, "
        f"{res.base_offset_m[2]:+.3f}) m (mocap axes), yaw {res.yaw_deg:.1f} deg; the base "
        f"stands at ({res.base_in_mocap[0]:+.3f}, {res.base_in_mocap[1]:+.3f}, "
        f"{res.base_in_mocap[2]:+.3f}) m from the motion start (mocap axes)",
        f"training targets throwable by the reach test: {100 * res.reach_share:.0f}% of "
        f"{res.n_targets} (default placement: {100 * res.default_reach_share:.0f}%)",
    ]
    if res.planned_share is not None:
        lines.append(
            f"planned by the full throw planner: {100 * res.planned_share:.0f}% (default "
            f"placement: {100 * (res.default_planned_share or 0.0):.0f}%)"
        )
        for why, n in sorted(res.refusals.items(), key=lambda kv: -kv[1]):
            lines.append(f"  refused {n}: {why}")
    return lines


__all__ = [
    "PlacementResult",
    "ReleaseReach",
    "describe_placement",
    "planned_share",
    "propose_placement",
    "session_targets",
    "targets_in_base",
]
