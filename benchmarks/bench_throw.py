"""Throw-aware execution vs the paper's methods: plannable share, release speed, duration, peaks
and the simulated miss, for a trained GRU's rollouts and for the demonstrations' own plans.

Simulates a compact session (``--demos``, ``--seed``), pre-processes it, trains a small GRU
(``--hidden``, ``--epochs``, 1 torch thread), rolls it out to ``--targets`` new targets inside the
training range, and plans every rollout and every kept demonstration with ``retime``,
``exact --scale-to-fit`` and ``throw`` (the dataset's drag coefficient and object offset). Each
planned trajectory is thrown in MuJoCo with the gripper's 30 ms opening delay, without jitter and
with 5 ms standard deviation of jitter (seed = plan index). Medians over the planned ones;
"worst" is the largest miss. Peak ratios are the largest joint speed / acceleration over the
trajectory relative to its limit.

``--style wide`` simulates the paper's first (wide) session instead; ``--place auto`` plans with
the placement ``mimic place`` proposes for the session
(:func:`mimic.robot.siting.propose_placement`)
and prints the share of the targets inside the arm's physical reach (the fastest release the
joint-speed margin and tool-speed limit allow toward each target, with the drag) for the default
and the proposed placement. ``--methods throw`` skips the paper's methods; ``--arm ur10e`` (or
ur3e, ur16e) plans and throws with another UR e-Series arm (``[robot] arm``). "s/plan" is the mean
wall time of one ``plan_trajectory`` call.

Run: ``.venv/bin/python benchmarks/bench_throw.py [--demos 20 --targets 20 --seed 0]``
(about 5 minutes on this machine's 2 shared cores).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("OMP_NUM_THREADS", "1")

METHODS = (("retime", False), ("exact", True), ("throw", False))


def _row(rows: list[dict], source: str, label: str, n: int, per_plan: float) -> str:
    ok = [r for r in rows if r["ok"]]

    def med(key: str) -> str:
        vals = [r[key] for r in ok if r.get(key) is not None]
        return f"{np.median(vals):.2f}" if vals else "-"

    def miss(key: str) -> str:
        vals = [r[key] for r in ok if r.get(key) is not None]
        if not vals:
            return "-"
        return f"{100 * np.median(vals):.1f} / {100 * np.max(vals):.1f}"

    return (
        f"| {source} | {label} | {len(ok)}/{n} | {med('speed')} | {med('duration')} | "
        f"{med('v_ratio')} | {med('a_ratio')} | {miss('miss')} | {miss('miss_jitter')} | "
        f"{per_plan:.3f} |"
    )


def evaluate(plans: list, dataset: Path, source: str, cfg, methods) -> list[str]:
    from mimic.errors import PlanningError
    from mimic.robot import plan_trajectory, write_trajectory_json
    from mimic.robot_sim import GripperSpec, simulate_throw

    lines = []
    reasons: dict[str, dict[str, int]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for method, fit in [m for m in METHODS if m[0] in methods]:
            label = method + (" --scale-to-fit" if fit else "")
            rows = []
            t0 = time.perf_counter()
            t_plan = 0.0
            for i, plan in enumerate(plans):
                row: dict = {"ok": False}
                try:
                    extra = {"dataset": dataset} if method == "throw" else {}
                    tp = time.perf_counter()
                    try:
                        tr = plan_trajectory(plan, cfg, method=method, scale_to_fit=fit, **extra)
                    finally:
                        t_plan += time.perf_counter() - tp
                except PlanningError as exc:
                    why = str(exc).split(" (")[0][:90]
                    reasons.setdefault(label, {}).setdefault(why, 0)
                    reasons[label][why] += 1
                    rows.append(row)
                    continue
                path = Path(tmp) / f"{method}-{i}.json"
                write_trajectory_json(tr, path)
                s = tr.summary
                row.update(
                    ok=True,
                    speed=s.get("release_speed"),
                    duration=tr.duration,
                    v_ratio=s["peak_velocity_ratio"],
                    a_ratio=s["peak_acceleration_ratio"],
                )
                for key, jit in (("miss", 0.0), ("miss_jitter", 0.005)):
                    res = simulate_throw(path, gripper=GripperSpec(0.03, jit, seed=i))
                    row[key] = res.miss_distance
                rows.append(row)
            lines.append(_row(rows, source, label, len(plans), t_plan / max(len(plans), 1)))
            print(f"  {source} {label}: {time.perf_counter() - t0:.1f} s", flush=True)
    for label, why in reasons.items():
        for text, count in sorted(why.items(), key=lambda kv: -kv[1]):
            print(f"    {source} {label} refused {count}: {text}")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--demos", type=int, default=20)
    ap.add_argument("--targets", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hidden", type=int, default=64)
    ap.add_argument("--epochs", type=int, default=80)
    ap.add_argument("--style", default="compact", choices=("compact", "wide"))
    ap.add_argument("--place", default="default", choices=("default", "auto"))
    ap.add_argument("--methods", default="retime,exact,throw")
    ap.add_argument("--arm", default="ur5e", choices=("ur3e", "ur5e", "ur10e", "ur16e"))
    args = ap.parse_args()
    methods = args.methods.split(",")

    import torch

    torch.set_num_threads(1)
    from mimic.dataset import load_dataset
    from mimic.end_to_end.demo import new_targets
    from mimic.mocap_sim import simulate_to_file
    from mimic.plan import plan_from_features
    from mimic.policies import TrainConfig, load, train
    from mimic.preprocess import preprocess

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        simulate_to_file(tmp / "s.bag", args.demos, seed=args.seed, style=args.style)
        preprocess([tmp / "s.bag"], out=tmp / "ds", figures=False)
        ds = load_dataset(tmp / "ds")
        cfg = TrainConfig(
            model="gru", hidden=args.hidden, epochs=args.epochs, seed=args.seed, input_noise=0.02
        )
        train(tmp / "ds", cfg, tmp / "run")
        policy = load(tmp / "run")
        print(
            f"session: {args.demos} {args.style} demos (seed {args.seed}), "
            f"{len(ds.kept())} kept; GRU-"
            f"{args.hidden} x {args.epochs} epochs; {time.perf_counter() - t0:.0f} s",
            flush=True,
        )
        targets = new_targets(ds, args.targets, args.seed + 1)
        steps = max(len(x) for x in ds.sequences("train")) - 1
        feats = policy.rollout(policy.initial_features(targets), steps)
        rollouts = [plan_from_features(f) for f in feats]
        demos = [plan_from_features(ds.sequence(d.id)) for d in ds.kept()]
        from mimic.robot import RobotConfig
        from mimic.robot.release_physics import resolve_physics
        from mimic.robot.siting import ReleaseReach, propose_placement, targets_in_base

        cfg = RobotConfig.model_validate({"robot": {"arm": args.arm}})
        links = abs(cfg.arm().dh_a[1]) + abs(cfg.arm().dh_a[2])
        print(
            f"arm: {args.arm} (upper arm + forearm {links:.3f} m, "
            f"joint speeds {cfg.limits.velocity_deg_s} deg/s)"
        )
        if args.place == "auto":
            t1 = time.perf_counter()
            res = propose_placement(tmp / "ds", cfg, check=False)
            cfg.placement = cfg.placement.model_copy(
                update={
                    "base_offset_m": res.base_offset_m,
                    "mocap_to_robot_rpy_deg": (0.0, 0.0, res.yaw_deg),
                }
            )
            print(
                f"mimic place: base offset {np.round(res.base_offset_m, 3)} m, yaw "
                f"{res.yaw_deg:.0f} deg ({time.perf_counter() - t1:.0f} s)"
            )
        # physical reach: the targets the fastest allowed releases reach (default vs used)
        k = resolve_physics(cfg, source=tmp / "ds").drag_k
        all_t = np.vstack([np.asarray(targets), [p.target for p in demos]])
        default = RobotConfig.model_validate({"robot": {"arm": args.arm}})
        for label, c in (("default placement", default), ("this placement", cfg)):
            reach = ReleaseReach(c)
            r = reach.best_ratio(targets_in_base(all_t, c), c, k)
            inside = float(np.mean(r <= 1 - c.throw.speed_margin))
            print(f"targets inside the arm's physical reach, {label}: {100 * inside:.0f}%")
        lines = [
            "| plans | method | planned | release speed (m/s) | duration (s) | peak joint speed "
            "/ limit | peak joint accel / limit | miss, no jitter: median / worst (cm) | miss, "
            "5 ms jitter: median / worst (cm) | s/plan |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += evaluate(
            rollouts, tmp / "run", f"GRU rollouts, {len(rollouts)} targets", cfg, methods
        )
        lines += evaluate(demos, tmp / "ds", f"demonstrations, {len(demos)}", cfg, methods)
    print()
    print("\n".join(lines))


if __name__ == "__main__":
    main()
