"""Session simulator figures: simulation time of a 150-demonstration session per style, file
writing time per format, and how far a drag-free parabola fitted to the simulated free fall
misses the true (drag) target.

Run: .venv/bin/python benchmarks/bench_simulate.py [--demos 150] [--write-demos 30]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mimic.mocap_sim import TOPICS, sim_config, simulate_session, simulate_to_file


def parabola_misses(session) -> np.ndarray:
    """Horizontal miss (m) of x,y linear / z quadratic fits to each tracked free fall."""
    b = session.tracks[TOPICS["object"]]
    plane = session.truth["target_plane_z"]
    out = []
    for d in session.truth["demos"]:
        if d["kind"] != "ok":
            continue
        m = (b.times > d["release_time"] + 0.02) & (b.times < d["caught_time"] - 0.01)
        t, p = b.times[m] - d["release_time"], b.positions[m]
        cz = np.polyfit(t, p[:, 2], 2)
        cz[-1] -= plane
        tc = max(np.roots(cz).real)
        hit = np.array([np.polyval(np.polyfit(t, p[:, k], 1), tc) for k in (0, 1)])
        out.append(np.hypot(*(hit - np.asarray(d["target"][:2]))))
    return np.asarray(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--demos", type=int, default=150)
    ap.add_argument("--write-demos", type=int, default=30)
    args = ap.parse_args()
    for style in ("compact", "wide"):
        t0, c0 = time.perf_counter(), time.process_time()
        s = simulate_session(sim_config(demos=args.demos, seed=0, style=style))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        n_msgs = sum(len(tr) for tr in s.tracks.values())
        miss = parabola_misses(s)
        print(
            f"{style:8s} {args.demos} demos: simulate {wall:.2f} s wall ({cpu:.2f} s CPU), "
            f"{s.truth['duration_s']:.0f} s of recording, {n_msgs} samples; drag-free parabola "
            f"misses the true target by median {100 * np.median(miss):.1f} cm, "
            f"max {100 * miss.max():.1f} cm"
        )
    with tempfile.TemporaryDirectory() as tmp:
        for fmt, name in (
            ("ros1", "s.bag"),
            ("ros2", "s2"),
            ("ros2-mcap", "s.mcap"),
            ("motive-csv", "s.csv"),
        ):
            out = Path(tmp) / name
            t0 = time.perf_counter()
            simulate_to_file(out, args.write_demos, seed=0, fmt=fmt)
            print(f"write {fmt:10s} {args.write_demos} demos: {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
