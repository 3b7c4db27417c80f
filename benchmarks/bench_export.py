"""What the exports cost on this machine: `mimic export --format lerobot` and `mimic view` (rerun)
of a simulated compact session (50 demos by default), the TRAJ.json of the reference throw and
the session's recording, with their output sizes. rerun figures need the extra `rerun`.

    .venv/bin/python benchmarks/bench_export.py [--demos 50] [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


def best_of(repeat: int, fn: Callable[[], object]) -> float:
    """Best wall time (s) of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def size_kib(path: Path) -> float:
    files = [path] if path.is_file() else [p for p in path.rglob("*") if p.is_file()]
    return sum(p.stat().st_size for p in files) / 1024


def make_inputs(tmp: Path, demos: int) -> tuple[Path, Path, Path]:
    """A simulated session (recording + dataset) and the reference throw's TRAJ.json."""
    from mimic.mocap_sim import simulate_to_file
    from mimic.plan import write_plan_csv
    from mimic.preprocess import preprocess
    from mimic.robot import RobotConfig, plan_trajectory, write_trajectory_json
    from mimic.robot.reference import reference_throw

    bag = tmp / "session.bag"
    simulate_to_file(bag, demos, seed=0, style="compact")
    preprocess([bag], out=tmp / "ds", figures=False)
    write_plan_csv(reference_throw(), tmp / "plan.csv")
    traj = plan_trajectory(reference_throw(), RobotConfig(), method="retime")
    write_trajectory_json(traj, tmp / "traj.json")
    return bag, tmp / "ds", tmp / "traj.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--demos", type=int, default=50)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    from mimic.dataset import load_dataset
    from mimic.export import export_lerobot

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        bag, ds, traj = make_inputs(tmp, args.demos)
        frames = sum(len(s) - 1 for s in load_dataset(ds).sequences())
        out = tmp / "lerobot"
        t = best_of(args.repeat, lambda: export_lerobot(ds, out, overwrite=True))
        print(
            f"lerobot export: {args.demos} demos, {frames} frames: {t * 1e3:.0f} ms "
            f"({frames / t / 1e3:.0f} k frames/s), {size_kib(out):.0f} KiB"
        )
        try:
            from mimic.export.rrd import rerun_module, write_rrd

            rerun_module()
        except Exception as exc:  # the extra is absent: say so, measure the rest
            print(f"rerun: skipped ({exc})")
            return
        for name, src in (("dataset", ds), ("TRAJ.json", traj), ("recording", bag)):
            rrd = tmp / f"{name}.rrd"
            t = best_of(args.repeat, lambda src=src, rrd=rrd: write_rrd(src, rrd))
            print(f"rerun view of the {name}: {t * 1e3:.0f} ms, {size_kib(rrd):.0f} KiB")


if __name__ == "__main__":
    main()
