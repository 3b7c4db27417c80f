"""Time of `mimic plan`'s stages for a 150-waypoint plan, per timing method.

Stages: placement + closed-form IK on one branch with every check (``solve_path``), timing
(TOPP-RA ``retime`` / spline ``exact``, each including its dense 1 kHz limit check), release
trigger, and the whole ``plan_trajectory``; plus the raw vectorized IK (all eight branches of 150
poses) against a per-pose loop. Median of ``--repeat`` runs after one warm-up (imports, toppra
setup).

Run: ``.venv/bin/python benchmarks/bench_robot.py [--repeat 20]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import numpy as np

from mimic.robot import RobotConfig, plan_trajectory, reference_throw, ur5e
from mimic.robot.ik_path import solve_path
from mimic.robot.placement import place_plan
from mimic.robot.timing import exact, retime
from mimic.robot.trigger import find_release


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20)
    args = ap.parse_args()
    cfg = RobotConfig()
    # 150 waypoints: the reference throw with a longer hold (1.49 s at 100 Hz), release 1.8 m/s
    plan = reference_throw(release_speed=1.8, hold_s=0.18)
    assert len(plan) >= 150
    plan.times, plan.positions = plan.times[:150], plan.positions[:150]
    plan.orientations, plan.release = plan.orientations[:150], plan.release[:150]
    print(f"plan: {len(plan)} waypoints, {plan.times[-1]:.2f} s")

    placed = place_plan(plan, cfg)
    flange = placed.poses @ np.linalg.inv(cfg.tool.matrix())
    ik_vec = median_ms(lambda: ur5e.ik_all(flange), args.repeat)
    ik_loop = median_ms(lambda: [ur5e.ik_all(f) for f in flange], max(args.repeat // 4, 3))
    print(
        f"IK, 8 branches x 150 poses: vectorized {ik_vec:.2f} ms, per-pose loop "
        f"{ik_loop:.1f} ms (x{ik_loop / ik_vec:.0f})"
    )
    path_ms = median_ms(lambda: solve_path(place_plan(plan, cfg), cfg), args.repeat)
    print(f"placement + IK path + checks:     {path_ms:7.2f} ms")
    path = solve_path(placed, cfg)
    for name, fn in (("retime", lambda: retime(path, cfg)), ("exact", lambda: exact(path, cfg))):
        t_ms = median_ms(fn, args.repeat)
        timed = fn()
        trig_ms = median_ms(
            lambda timed=timed: find_release(placed.release, path, timed, cfg), args.repeat
        )
        total = median_ms(lambda name=name: plan_trajectory(plan, cfg, method=name), args.repeat)
        print(
            f"{name:6s}: timing {t_ms:7.2f} ms, trigger {trig_ms:6.2f} ms, whole "
            f"plan_trajectory {total:7.2f} ms (duration {timed.duration:.3f} s, "
            f"peak speed {100 * timed.report.velocity_ratio:.0f}% / accel "
            f"{100 * timed.report.acceleration_ratio:.0f}% of the limits)"
        )


if __name__ == "__main__":
    main()
