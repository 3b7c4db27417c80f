"""The whole chain as a metric (``mimic evaluate --robot``): for each
demonstration of the split, the policy's rollout to that demo's target (the same batched rollout as
the policy metrics) becomes a Cartesian plan, the throw-aware planner (``mimic plan --method
throw``, :func:`mimic.robot.throw.plan_throw`) turns it into a UR5e trajectory with the dataset's
drag and tool-to-object offset, and MuJoCo throws it (:func:`mimic.robot_sim.simulate_throw`,
the default 30 ms gripper delay that the planner compensates, no jitter unless asked). The landing
miss is the horizontal distance from where the bottle's centre crossed the target plane to the
commanded target (the demo's measured target, placed in the robot frame by the planner).

The simulated bottle (``sim_drag``): ``"demo"`` (default) flies MuJoCo's bottle with the drag
coefficient pre-processing measured for that very demonstration (``dataset.json``
``drag_k``; the session's median where a demo has none), while the planner aims with the
session's median: the throw-to-throw spread of a real bottle is part of the miss. ``"session"``
flies the planner's own k (the miss is then the planner, the arm's tracking and the gripper alone);
``"mujoco"`` the simulator's built-in empty PET bottle (k = 0.170 1/m), whatever the dataset says.

A throw that cannot be planned (:class:`~mimic.errors.MimicError` from the planner) is counted and
named, never raised: ``refusals`` counts short, number-free reasons (:func:`refusal_reason`); the
per-demo table keeps the full message. A planned throw that does not reach the plane (the trigger
never fires, the bottle hits the floor) counts in ``outcomes`` and has an infinite miss; the miss
statistics are over the throws that landed on the plane.

Cost: about 1-3 s per throw on this machine, nearly all of it in the planner's release search
(a refused plan tries every candidate release pose before giving up); MuJoCo takes ~0.2 s.
"""

from __future__ import annotations

import os
import re
import time
from collections import Counter
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from mimic.errors import MimicError
from mimic.evaluation.config import RobotChainOptions

#: Keys of ``metrics.json["robot"]`` (``RobotChainResult.summary``), in this order.
ROBOT_KEYS: tuple[str, ...] = (
    "method",
    "n_demos",
    "n_planned",
    "planned_share",
    "n_landed",
    "landed_share",
    "miss_median",
    "miss_worst",
    "miss_mean",
    "predicted_miss_median",
    "refusals",
    "outcomes",
    "seconds_per_throw",
    "plan_seconds_per_throw",
    "sim_seconds_per_throw",
    "gripper_delay_s",
    "gripper_jitter_s",
    "drag_k",
    "drag_source",
    "sim_drag",
    "sim_drag_k_median",
)

#: Progress callback: (throws done, throws in all, demo id just thrown).
Progress = Callable[[int, int, str], None]


@dataclass
class RobotChainResult:
    """``summary`` has exactly ROBOT_KEYS (misses in m, NaN when no throw landed); ``per_demo``
    one row per demo of the split (columns ``robot_*``; demos past ``max_throws`` are
    ``skipped``)."""

    summary: dict[str, Any]
    per_demo: pd.DataFrame
    seconds: float = 0.0
    throws: list[Any] = field(default_factory=list, repr=False)


_REASONS: tuple[tuple[str, str], ...] = (
    (r"needs the plan's target", "no target in the plan"),
    (r"never exceeds", "release output never exceeds the threshold"),
    (r"straight below", "target straight below the release point"),
    (r"no release pose within .* is reachable", "no reachable release pose"),
    (r"no release pose in the arm's reach", "no reachable release pose"),
    (r"^out of reach", "target out of reach"),
    (r"fastest releases would reach it", "no release at an allowed elevation"),
    (r"of (its |the joint-)speed limits?", "target too far for the joint-speed limits"),
    (r"no release trigger state", "no unambiguous release trigger state"),
)
_DETAIL: tuple[tuple[str, str], ...] = (
    (r"self-collision", "self-collision"),
    (r"of the table|the table", "table clearance"),
    (r"tool speed", "tool speed"),
    (r"joint limit|limit|outside", "joint limits"),
)


def refusal_reason(message: str) -> str:
    """A short, number-free label of a planner refusal, for counting: e.g. "no reachable release
    pose", "run-up or braking: self-collision". Messages it does not know lose their numbers."""
    m = re.search(r"most often: (.*)\)\s*$", message)
    if m is not None:  # every release candidate refused by its run-up or braking
        detail = m.group(1)
        for pat, label in _DETAIL:
            if re.search(pat, detail):
                return f"run-up or braking: {label}"
        return "run-up or braking: " + _strip_numbers(detail)
    for pat, label in _REASONS:
        if re.search(pat, message):
            return label
    m = re.match(r"(backswing|wind-up|run-up|braking): (.*)", message)
    if m is not None:
        for pat, label in _DETAIL:
            if re.search(pat, m.group(2)):
                return f"{m.group(1)}: {label}"
    if re.match(r"(waypoint|sample) \d+", message):  # placement / inverse kinematics
        return "backswing: " + _strip_numbers(message.split(": ", 1)[-1])
    return _strip_numbers(message)


def _strip_numbers(text: str) -> str:
    text = re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", text)
    text = re.sub(r"\s+", " ", text).strip()
    return text if len(text) <= 100 else text[:99] + "…"


def robot_chain(
    rollouts: Sequence[np.ndarray],
    demo_ids: Sequence[str],
    dataset_path: str | os.PathLike[str],
    dt: float,
    options: RobotChainOptions | None = None,
    progress: Progress | None = None,
    demo_k: Mapping[str, float] | None = None,
) -> RobotChainResult:
    """Plan (``--method throw``, physics from ``dataset_path``) and throw in MuJoCo each rollout
    (feature sequences [T, 12] at step ``dt``, one per demo of ``demo_ids``); see the module
    docstring and ``ROBOT_KEYS``. ``demo_k``: each demo's measured drag coefficient (1/m) for
    ``sim_drag="demo"`` (a missing demo flies the planner's k)."""
    from mimic.physics import Bottle
    from mimic.plan import plan_from_features
    from mimic.robot import RobotConfig, plan_trajectory
    from mimic.robot_sim import GripperSpec, simulate_throw

    started = time.perf_counter()
    opts = options or RobotChainOptions()
    config = opts.config if opts.config is not None else RobotConfig()
    n = len(rollouts)
    todo = n if opts.max_throws is None else max(0, min(n, int(opts.max_throws)))
    rows: list[dict[str, Any]] = []
    throws: list[Any] = []
    physics: dict[str, Any] = {}
    for i, (demo_id, feats) in enumerate(zip(demo_ids, rollouts, strict=True)):
        row = _empty_row(str(demo_id))
        if i >= todo:
            row["robot_status"] = "skipped"
            rows.append(row)
            continue
        t0 = time.perf_counter()
        plan = plan_from_features(feats, dt=dt)
        try:
            traj = plan_trajectory(plan, config, method="throw", dataset=dataset_path)
        except MimicError as exc:
            _refused(row, str(exc), robot_plan_s=time.perf_counter() - t0)
            rows.append(row)
            if progress is not None:
                progress(i + 1, todo, str(demo_id))
            continue
        t1 = time.perf_counter()
        s = traj.summary
        physics = {"drag_k": s.get("drag_k"), "drag_source": s.get("drag_source")}
        target = np.asarray(traj.target, dtype=np.float64)
        pred = np.asarray(s["predicted_landing"], dtype=np.float64)
        gripper = GripperSpec(
            delay_s=opts.gripper_delay_s, jitter_s=opts.gripper_jitter_s, seed=opts.seed + i
        )
        bottle = Bottle()
        if opts.sim_drag != "mujoco":
            k_sim = float(s["drag_k"])
            if opts.sim_drag == "demo" and demo_k is not None and demo_k.get(demo_id) is not None:
                k_sim = float(demo_k[demo_id])
            bottle = bottle_with_k(bottle, k_sim)
        try:
            res = simulate_throw(traj.to_json(), gripper=gripper, bottle=bottle)
        except MimicError as exc:  # a trajectory the simulator refuses: named like a refusal
            _refused(
                row,
                f"simulation: {exc}",
                robot_plan_s=t1 - t0,
                robot_sim_s=time.perf_counter() - t1,
            )
            rows.append(row)
            if progress is not None:
                progress(i + 1, todo, str(demo_id))
            continue
        t2 = time.perf_counter()
        miss = res.miss_distance if res.outcome == "plane" else None  # None: it did not land
        land = res.landing_point or [np.nan] * 3
        row.update(
            robot_status=res.outcome,
            robot_planned=True,
            robot_target_x=target[0],
            robot_target_y=target[1],
            robot_target_z=target[2],
            robot_landing_x=land[0],
            robot_landing_y=land[1],
            robot_miss=float("inf") if miss is None else float(miss),
            robot_predicted_miss=float(np.hypot(*(pred[:2] - target[:2]))),
            robot_plan_k=float(s["drag_k"]),
            robot_sim_k=float(bottle.drag_k),
            robot_release_speed=float(s.get("release_speed", np.nan)),
            robot_duration=float(traj.duration),
            robot_torque_saturated_steps=int(res.torque_saturated_steps),
            robot_plan_s=t1 - t0,
            robot_sim_s=t2 - t1,
        )
        rows.append(row)
        throws.append(res)
        if progress is not None:
            progress(i + 1, todo, str(demo_id))
    per_demo = pd.DataFrame(rows)
    seconds = time.perf_counter() - started
    summary = _summary(per_demo, todo, opts, physics)
    return RobotChainResult(summary=summary, per_demo=per_demo, seconds=seconds, throws=throws)


def bottle_with_k(bottle: Any, k: float) -> Any:
    """``bottle`` (a :class:`mimic.physics.Bottle`) with drag k (1/m; 0: no drag)."""
    return bottle.with_drag_k(k)


def _empty_row(demo_id: str) -> dict[str, Any]:
    nan = float("nan")
    return {
        "demo": demo_id,
        "robot_status": "",
        "robot_planned": False,
        "robot_reason": "",
        "robot_message": "",
        "robot_target_x": nan,
        "robot_target_y": nan,
        "robot_target_z": nan,
        "robot_landing_x": nan,
        "robot_landing_y": nan,
        "robot_miss": nan,
        "robot_predicted_miss": nan,
        "robot_plan_k": nan,
        "robot_sim_k": nan,
        "robot_release_speed": nan,
        "robot_duration": nan,
        "robot_torque_saturated_steps": 0,
        "robot_plan_s": nan,
        "robot_sim_s": nan,
    }


def _summary(
    per_demo: pd.DataFrame,
    todo: int,
    opts: RobotChainOptions,
    physics: dict[str, Any],
) -> dict[str, Any]:
    thrown = per_demo[per_demo["robot_status"] != "skipped"]
    planned = thrown[thrown["robot_planned"].astype(bool)]
    miss = planned["robot_miss"].to_numpy(dtype=np.float64)
    landed = miss[np.isfinite(miss)]
    pred = planned["robot_predicted_miss"].to_numpy(dtype=np.float64)
    sim_k = planned["robot_sim_k"].to_numpy(dtype=np.float64)
    refusals = Counter(thrown.loc[thrown["robot_status"] == "refused", "robot_reason"])
    outcomes = Counter(planned["robot_status"])
    secs = (thrown["robot_plan_s"].fillna(0) + thrown["robot_sim_s"].fillna(0)).to_numpy()

    def mean(values: Any) -> float:
        v = np.asarray(values, dtype=np.float64)
        v = v[np.isfinite(v)]
        return float(v.mean()) if len(v) else float("nan")

    nan = float("nan")
    k = physics.get("drag_k")
    summary = {
        "method": "throw",
        "n_demos": int(todo),
        "n_planned": len(planned),
        "planned_share": len(planned) / todo if todo else nan,
        "n_landed": len(landed),
        "landed_share": len(landed) / todo if todo else nan,
        "miss_median": float(np.median(landed)) if len(landed) else nan,
        "miss_worst": float(landed.max()) if len(landed) else nan,
        "miss_mean": float(landed.mean()) if len(landed) else nan,
        "predicted_miss_median": float(np.median(pred)) if len(pred) else nan,
        "refusals": dict(refusals.most_common()),
        "outcomes": dict(outcomes.most_common()),
        "seconds_per_throw": mean(secs),
        "plan_seconds_per_throw": mean(thrown["robot_plan_s"]),
        "sim_seconds_per_throw": mean(thrown["robot_sim_s"]),
        "gripper_delay_s": float(opts.gripper_delay_s),
        "gripper_jitter_s": float(opts.gripper_jitter_s),
        "drag_k": None if k is None else float(k),
        "drag_source": physics.get("drag_source"),
        "sim_drag": opts.sim_drag,
        "sim_drag_k_median": float(np.median(sim_k)) if len(sim_k) else nan,
    }
    return {key: summary[key] for key in ROBOT_KEYS}


def _refused(row: dict[str, Any], message: str, **seconds: float) -> None:
    """Mark a per-demo row refused: its short reason label, the full message, the seconds spent."""
    row.update(
        robot_status="refused",
        robot_reason=refusal_reason(message),
        robot_message=message,
        **seconds,
    )
