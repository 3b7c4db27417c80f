"""Evaluate a policy on a dataset split (paper Section 5.5): roll it out from every demonstration's
initial state for as many steps as the demonstration has (Eq. 17–18) and compare (Eq. 19–25).

All demonstrations of the split run as one batch: the rollout is as long as the longest
demonstration and each trajectory is then cut to its own demonstration's length, so the cost is
one batched rollout instead of one per demonstration.

Two horizons. The paper's metrics (similarity, stepwise errors, ``release_rate``,
``throw_error``, ``throw_error_robust``) judge each rollout over its demonstration's length, as
Eq. 17-18 define it. ``target_miss``, ``release_rate_plan`` and the robot chain judge the throw
the robot would make: each rollout over its *plan horizon*, the longer of its demonstration's
length and the steps ``mimic plan`` rolls a policy out for (run.json
``rollout_defaults.steps``: the longest training demonstration). A human's backswing takes a
duration no initial state tells (0.35-0.75 s in the simulator), so a rollout that throws a little
later than its short demonstration, after that recording ends, is a throw the paper's horizon
counts as never released while a plan throws it.
"""

from __future__ import annotations

import os
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd

from mimic.dataset import Dataset, DemoInfo, load_dataset
from mimic.errors import DatasetError, MimicError
from mimic.evaluation.ballistics import (
    RELEASE_FIT_DEGREE,
    RELEASE_WINDOW,
    ROTATION_FIT_DEGREE,
    robust_landing,
    trajectory_landing,
)
from mimic.evaluation.dataset_check import DatasetCheck, check_run_dataset
from mimic.evaluation.metrics import (
    METRIC_KEYS,
    METRIC_UNITS,
    StepErrors,
    global_metrics,
    stepwise_metrics,
)
from mimic.features import FEATURES, RELEASE_THRESHOLD, TARGET, G, release_index
from mimic.io_utils import atomic_path, write_json_atomic
from mimic.physics import GRAVITY
from mimic.throw_physics import ThrowPhysics, plane_height, throw_physics


class RolloutPolicy(Protocol):
    """What evaluation needs from a policy (``mimic.policies.load`` returns one)."""

    def rollout(self, initial: np.ndarray, steps: int) -> np.ndarray: ...


@dataclass
class EvalResult:
    """Metrics of one policy on one split.

    ``metrics`` has exactly METRIC_KEYS (the INFINITE_WHEN_UNRELEASED ones are ``inf`` when some
    rollout never releases; written as null in JSON); ``per_demo`` has one row per demonstration;
    ``info`` names the dataset, what was checked of it against the run (``dataset_check``,
    :mod:`mimic.evaluation.dataset_check`) and the physics of the robust throw metrics;
    ``robot`` is the whole chain's ``RobotChainResult`` (``mimic evaluate --robot``), else None.
    """

    metrics: dict[str, float]
    per_demo: pd.DataFrame
    split: str = "val"
    n_demos: int = 0
    seconds: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    #: ``mimic evaluate --robot``: the whole chain (``mimic.evaluation.robot_chain``), else None.
    robot: Any = None
    #: What the caller should warn about: a dataset other than the run's (``dataset_check``).
    warnings: list[str] = field(default_factory=list)

    def describe_physics(self) -> str | None:
        """The line on the physics the robust throw metrics fly the rollouts with (None: none
        recorded): drag k, the object point, where they came from, gravity."""
        phys = self.info.get("throw_physics", {})
        if not phys:
            return None
        off = phys.get("object_offset_rollout")
        off_txt = (
            "effector point"
            if off is None
            else "object offset " + ", ".join(f"{100 * v:.1f}" for v in off) + " cm"
        )
        return (
            f"robust throw metrics: rollouts fly with k {phys['drag_k_rollout']:.3f} 1/m, "
            f"{off_txt} ({phys['source']}), g {phys['gravity']:g} m/s^2"
        )

    def metric_rows(self) -> list[tuple[str, str, str]]:
        """(metric, value as printed, unit) for every metric, in METRIC_KEYS order."""
        return [
            (key, f"{value:.6g}", METRIC_UNITS.get(key, "")) for key, value in self.metrics.items()
        ]

    def infinite_reasons(self) -> list[str]:
        """One line per metric that is ``inf``: why (how many rollouts never released or never
        reached the target plane) and which finite metric to read instead."""
        lines = []
        pd_ = self.per_demo
        n = len(pd_)
        for key, value in self.metrics.items():
            if not (isinstance(value, float) and np.isinf(value)):
                continue
            flag = "released_plan" if key == "target_miss" else "released"  # its horizon
            never = int((~pd_[flag].astype(bool)).sum()) if flag in pd_ else 0
            col = pd_[key].to_numpy(dtype=np.float64) if key in pd_ else np.array([])
            bad = int(np.isinf(col).sum())
            released_key = {
                "throw_error": "throw_error_released",
                "target_miss": "target_miss_released",
            }.get(key)
            verb = "never releases" if never == 1 else "never release"
            why = f"{bad} of {n} rollouts {'has' if bad == 1 else 'have'} no landing"
            if never:
                one = never == 1
                if flag == "released_plan":
                    within = "its plan horizon" if one else "their plan horizons"
                else:
                    within = "its demo's length" if one else "their demos' lengths"
                why += f" ({never} {verb} within {within}: the release output stays below 0.5"
                why += (
                    "; the others' flight never descends to the target plane)"
                    if bad > never
                    else ")"
                )
            else:
                why += " (the flight never descends to the target plane)"
            tail = (
                f"; {released_key} is the mean over those that land"
                if released_key
                else "; the per-demo CSV has each rollout's value"
            )
            lines.append(f"{key} is inf: {why}, and a mean over them is infinite{tail}")
        return lines


def batched_rollout(
    policy: RolloutPolicy, sequences: Sequence[np.ndarray], min_steps: int = 0
) -> list[np.ndarray]:
    """Roll out from each sequence's initial state in one batch, padded to the longest sequence;
    return one trajectory per sequence cut to the longer of that sequence's length and
    ``min_steps`` + 1 rows (0: its own length)."""
    if not sequences:
        return []
    lengths = [len(s) for s in sequences]
    if min(lengths) < 1:
        raise DatasetError("a demonstration has no steps")
    initial = np.stack([np.asarray(s[0], dtype=np.float64) for s in sequences])
    steps = max(max(lengths) - 1, min_steps)
    out = np.asarray(policy.rollout(initial, steps), dtype=np.float64)
    expected = (len(sequences), steps + 1, len(FEATURES))
    if out.shape != expected:
        raise MimicError(f"policy rollout returned shape {out.shape}, expected {expected}")
    return [out[i, : max(n, min_steps + 1)] for i, n in enumerate(lengths)]


def plan_steps(policy: RolloutPolicy) -> int:
    """The steps ``mimic plan`` rolls ``policy`` out for (run.json ``rollout_defaults.steps``,
    the longest training demonstration); 0 for a policy that records none."""
    info = getattr(policy, "info", None)
    try:
        return max(0, int(info["rollout_defaults"]["steps"]))  # type: ignore[index]
    except (TypeError, KeyError, ValueError):
        return 0


def evaluate(
    policy: RolloutPolicy | str | os.PathLike[str],
    dataset: Dataset | str | os.PathLike[str],
    split: str = "val",
    *,
    gravity: float = GRAVITY,
    threshold: float = RELEASE_THRESHOLD,
    robot: Any = None,
    progress: Any = None,
) -> EvalResult:
    """Evaluate ``policy`` (a loaded policy or a run folder) on ``split`` ("train", "val", "all")
    of ``dataset`` (loaded or a folder). See the module docstring and ``METRIC_KEYS``.

    Throw metrics, paper (Eq. 21–25, ``gravity``): ``throw_error`` is the mean landing distance
    over all demos, ``inf`` if any rollout never releases (or its throw never reaches the plane);
    ``release_rate`` the share of rollouts that release within their demonstration's length;
    ``throw_error_released`` the mean over those that do (NaN if none does). A demo whose own
    release never reaches the plane has no landing point and is left out of the throw means.
    A trajectory releases at its first step with ``g > threshold``
    (:func:`mimic.features.release_index`), for every metric alike.

    Robust (``mimic.evaluation.ballistics.robust_landing``, physics of ``throw_physics``):
    ``throw_error_robust`` the same mean with both landings robust; ``target_miss`` the mean
    horizontal distance from the rollout's robust landing to the demo's measured target (the
    target the rollout was commanded), ``inf`` as above, ``target_miss_released`` over the
    rollouts that release; ``target_miss_demo`` the same distance for the demonstration itself
    (the metric's floor: how far the robust landing of a perfect copy lands from the target).

    The whole chain (``robot``: a ``mimic.evaluation.robot_chain.RobotChainOptions``, or True for
    its defaults; None: skipped): each rollout is planned with ``--method throw`` and thrown in
    MuJoCo (``robot_chain``); ``result.robot`` holds it, its ``robot_*`` columns join
    ``per_demo``, and ``write_result`` writes its summary under ``metrics.json["robot"]``.
    ``progress(done, total, demo_id)`` is called after each throw.
    """
    started = time.perf_counter()
    policy, dataset, demos, used = _inputs(policy, dataset, split)
    seqs = [dataset.sequence(d.id) for d in demos]
    planes = [plane_height(dataset, d) for d in demos]
    physics = throw_physics(dataset)
    throws = batched_rollout(policy, seqs, plan_steps(policy))  # over each plan horizon
    rollouts = [t[: len(s)] for t, s in zip(throws, seqs, strict=True)]  # the paper's horizon

    metrics: dict[str, float] = {}
    metrics.update(global_metrics(seqs, rollouts))
    stepwise, per_demo_errors = stepwise_metrics(seqs, rollouts, threshold)
    metrics.update(stepwise)
    rows = [
        _demo_row(demo, seq, roll, throw, plane, errs, physics, gravity, threshold)
        for demo, seq, roll, throw, plane, errs in zip(
            demos, seqs, rollouts, throws, planes, per_demo_errors, strict=True
        )
    ]
    per_demo = pd.DataFrame(rows)
    metrics.update(_throw_summary(per_demo))
    metrics = {k: float(metrics[k]) for k in METRIC_KEYS}
    chain = None
    if robot is not None and robot is not False:
        chain = _robot_chain(policy, dataset, demos, throws, robot, physics, progress)
        per_demo = per_demo.merge(chain.per_demo, on="demo", how="left", validate="one_to_one")
    return EvalResult(
        metrics=metrics,
        per_demo=per_demo,
        split=split,
        n_demos=len(demos),
        seconds=time.perf_counter() - started,
        info=_info(dataset, used, physics),
        robot=chain,
        warnings=used.warnings,
    )


def _inputs(
    policy: RolloutPolicy | str | os.PathLike[str],
    dataset: Dataset | str | os.PathLike[str],
    split: str,
) -> tuple[RolloutPolicy, Dataset, list[DemoInfo], DatasetCheck]:
    """The loaded policy and dataset, the split's kept demos and the dataset check against the
    run's run.json (MimicError for an unknown split, DatasetError for an empty one)."""
    run = "the run"
    if isinstance(policy, (str, os.PathLike)):
        from mimic.policies import load

        run = str(policy)
        policy = load(policy)
    if not isinstance(dataset, Dataset):
        dataset = load_dataset(dataset)
    if split not in ("train", "val", "all"):
        raise MimicError(f"split must be train, val or all, not {split!r}")
    demos = dataset.kept(split)
    if not demos:
        raise DatasetError(f"{dataset.path}: no kept demonstrations in split {split!r}")
    used = check_run_dataset(getattr(policy, "info", None), dataset, split, run)
    return policy, dataset, demos, used


def _demo_row(
    demo: DemoInfo,
    seq: np.ndarray,
    roll: np.ndarray,
    throw: np.ndarray,
    plane: float,
    errs: StepErrors,
    physics: ThrowPhysics,
    gravity: float,
    threshold: float,
) -> dict[str, Any]:
    """One demo's row of ``per_demo``: its stepwise errors, release steps, the paper's landings
    (``gravity``) and the robust ones (``physics``), and the distances the throw metrics mean.
    ``roll`` is the rollout over the demo's length, ``throw`` the same rollout over its plan
    horizon (module doc): ``target_miss`` and ``released_plan`` are judged on ``throw``."""
    g_r = physics.gravity
    r_demo, land_demo = trajectory_landing(seq, plane, gravity, threshold)
    r_roll, land_roll = trajectory_landing(roll, plane, gravity, threshold)
    k_demo, off_demo = physics.demo_k[demo.id], physics.demo_offset[demo.id]
    st_demo, rob_demo = robust_landing(seq, plane, k_demo, off_demo, g_r, threshold=threshold)
    st_roll, rob_roll = robust_landing(
        roll, plane, physics.drag_k, physics.object_offset, g_r, threshold=threshold
    )
    r_plan = release_index(throw[:, G], threshold)
    st_plan, rob_plan = robust_landing(
        throw, plane, physics.drag_k, physics.object_offset, g_r, threshold=threshold
    )
    target = np.asarray(seq[0, TARGET], dtype=np.float64)
    return {
        "demo": demo.id,
        "n_steps": len(seq),
        **errs.means(),
        "released": r_roll is not None,
        "release_step_demo": -1 if r_demo is None else r_demo,
        "release_step_rollout": -1 if r_roll is None else r_roll,
        "released_plan": r_plan is not None,
        "release_step_plan": -1 if r_plan is None else r_plan,
        "plan_steps": len(throw),
        "plane_z": plane,
        "landing_demo_x": land_demo[0],
        "landing_demo_y": land_demo[1],
        "landing_rollout_x": land_roll[0],
        "landing_rollout_y": land_roll[1],
        "throw_error": _landing_distance(land_demo, land_roll),
        "target_x": target[0],
        "target_y": target[1],
        "drag_k_demo": k_demo,
        "drag_k_rollout": physics.drag_k,
        "release_speed_demo": _speed(st_demo),
        "release_speed_rollout": _speed(st_roll),
        "release_speed_plan": _speed(st_plan),
        "landing_demo_robust_x": rob_demo[0],
        "landing_demo_robust_y": rob_demo[1],
        "landing_rollout_robust_x": rob_roll[0],
        "landing_rollout_robust_y": rob_roll[1],
        "landing_plan_robust_x": rob_plan[0],
        "landing_plan_robust_y": rob_plan[1],
        "throw_error_robust": _landing_distance(rob_demo, rob_roll),
        "target_miss": _landing_distance(target, rob_plan, horizontal=True),
        "target_miss_demo": _landing_distance(target, rob_demo, horizontal=True),
    }


def _robot_chain(
    policy: RolloutPolicy,
    dataset: Dataset,
    demos: list[DemoInfo],
    rollouts: list[np.ndarray],
    robot: Any,
    physics: ThrowPhysics,
    progress: Any,
) -> Any:
    """Every rollout planned with ``--method throw`` and thrown in MuJoCo (``robot_chain``)."""
    from mimic.evaluation.robot_chain import RobotChainOptions, robot_chain

    opts = robot if isinstance(robot, RobotChainOptions) else RobotChainOptions()
    dt = float(getattr(policy, "dt", 1.0 / dataset.rate_hz))
    return robot_chain(
        rollouts,
        [d.id for d in demos],
        dataset.path,
        dt,
        opts,
        progress=progress,
        demo_k=physics.demo_k,
    )


def _info(dataset: Dataset, used: DatasetCheck, physics: ThrowPhysics) -> dict[str, Any]:
    """``EvalResult.info``: which dataset, how it was checked, the throw physics flown."""
    return {
        "dataset": str(dataset.path),
        "dataset_id": dataset.dataset_id,
        "dataset_check": used.note,
        "throw_physics": {
            **physics.to_dict(),
            "release_window": list(RELEASE_WINDOW),
            "release_fit_degree": RELEASE_FIT_DEGREE,
            "rotation_fit_degree": ROTATION_FIT_DEGREE,
        },
    }


def _landing_distance(ref: np.ndarray, land: np.ndarray, horizontal: bool = False) -> float:
    """Distance between a reference point and a landing point: NaN when the reference is not
    finite (the demo has no landing of its own), inf when the landing is not (never released or
    never reached the plane). ``horizontal``: x and y only (a target on the plane)."""
    n = 2 if horizontal else 3
    ref, land = np.asarray(ref)[:n], np.asarray(land)[:n]
    if not np.all(np.isfinite(ref)):
        return float("nan")
    if not np.all(np.isfinite(land)):
        return float("inf")
    return float(np.linalg.norm(ref - land))


def _speed(state: Any) -> float:
    return float("nan") if state is None else float(np.linalg.norm(state.velocity))


def _mean_summary(err: np.ndarray, released: np.ndarray) -> tuple[float, float]:
    """(mean over valid demos, inf if any is inf; mean over the valid ones that released)."""
    valid = ~np.isnan(err)
    if not valid.any():
        return float("nan"), float("nan")
    total = float(np.inf) if np.isinf(err[valid]).any() else float(err[valid].mean())
    sel = valid & released
    return total, float(err[sel].mean()) if sel.any() else float("nan")


def _throw_summary(per_demo: pd.DataFrame) -> dict[str, float]:
    """release_rate(_plan) and the means of the throw metrics (inf if any rollout misses the
    plane); target_miss_released is over the rollouts that release within their plan horizon."""
    released = per_demo["released"].to_numpy(dtype=bool)
    released_plan = per_demo["released_plan"].to_numpy(dtype=bool)

    def col(name: str) -> np.ndarray:
        return per_demo[name].to_numpy(dtype=np.float64)

    paper, paper_rel = _mean_summary(col("throw_error"), released)
    robust, _ = _mean_summary(col("throw_error_robust"), released)
    miss, miss_rel = _mean_summary(col("target_miss"), released_plan)
    floor, _ = _mean_summary(col("target_miss_demo"), np.ones(len(per_demo), dtype=bool))
    return {
        "release_rate": float(released.mean()),
        "release_rate_plan": float(released_plan.mean()),
        "throw_error": paper,
        "throw_error_released": paper_rel,
        "throw_error_robust": robust,
        "target_miss": miss,
        "target_miss_released": miss_rel,
        "target_miss_demo": floor,
    }


def per_demo_path(metrics_path: str | os.PathLike[str]) -> Path:
    """Where the per-demo CSV goes beside ``metrics.json``: ``<stem>_per_demo.csv``."""
    p = Path(metrics_path)
    return p.with_name(f"{p.stem}_per_demo.csv")


def write_result(result: EvalResult, out: str | os.PathLike[str]) -> tuple[Path, Path]:
    """Write ``metrics.json`` (exactly METRIC_KEYS, plus ``robot`` — the whole chain's summary,
    ``mimic.evaluation.robot_chain.ROBOT_KEYS`` — when ``result.robot`` is set; inf/NaN as null)
    and the per-demo CSV beside it, both atomically. Returns both paths."""
    out = Path(out)
    csv = per_demo_path(out)
    with atomic_path(csv) as tmp:
        result.per_demo.to_csv(tmp, index=False)
    data: dict[str, Any] = {k: result.metrics[k] for k in METRIC_KEYS}
    if result.robot is not None:
        data["robot"] = result.robot.summary
    write_json_atomic(out, data)
    return out, csv
