"""Pre-processing benchmark: time to preprocess a simulated session and the share of each step,
plus the accuracy of both target methods and of the release time against the simulator's truth.

    .venv/bin/python benchmarks/bench_preprocess.py                 # 150 demos, timing + accuracy
    .venv/bin/python benchmarks/bench_preprocess.py --demos 150 --figures --accuracy 50
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from mimic.demos import SessionConfig, preprocess
from mimic.demos.pipeline import analyse_recording
from mimic.simulate import simulate_session, simulate_to_file


def timing(n: int, seed: int, figures: bool) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "session.bag"
        t = time.perf_counter()
        simulate_to_file(
            bag, n, seed=seed, style="compact", aborted_fraction=0.05, occluded_fraction=0.05
        )
        print(
            f"simulate + write {n} demos: {time.perf_counter() - t:.1f} s "
            f"({bag.stat().st_size / 1e6:.1f} MB)"
        )
        t = time.perf_counter()
        res = preprocess([bag], out=Path(tmp) / "ds", figures=figures)
        total = time.perf_counter() - t
    s = res.summary
    print(
        f"preprocess {n} demos: {total:.2f} s total, {1000 * total / n:.1f} ms per demo "
        f"(found {s['found']}, kept {s['kept']}, rejected {s['rejected']})"
    )
    steps = s["timings_s"]
    for step, sec in steps.items():
        print(f"  {step:9s} {sec:7.3f} s  {100 * sec / total:5.1f} %")


def accuracy(n: int, seed: int) -> None:
    for style in ("compact", "wide"):
        sess = simulate_session(n, seed=seed, style=style)
        tracks = {r: sess.tracks[sess.truth["topics"][r]] for r in ("effector", "object", "net")}
        rec = analyse_recording(tracks, SessionConfig(), f"{style}.bag")
        errs: dict[str, list[float]] = {"drag": [], "parabola": []}
        rel = []
        for d in rec.demos:
            t = min(sess.truth["demos"], key=lambda x: abs(x["motion_start"] - d.info.start_time))
            if not d.info.ok:
                print(f"  {style} {d.info.id} rejected: {d.info.reason}")
                continue
            rel.append(abs(d.info.release_time - t["release_time"]))
            for m in errs:
                errs[m].append(
                    float(
                        np.linalg.norm(
                            np.subtract(d.info.extra[f"target_{m}"][:2], t["target"][:2])
                        )
                    )
                )
        kept = len(rel)
        print(
            f"{style}: {kept}/{len(sess.truth['demos'])} kept, "
            f"session drag k = {rec.drag_coefficient:.4f} "
            f"(truth {sess.truth['bottle']['drag_per_mass']:.4f} 1/m)"
        )
        print(
            f"  release |error|: median {1000 * np.median(rel):.1f} ms, "
            f"worst {1000 * np.max(rel):.1f} ms"
        )
        for m, e in errs.items():
            print(
                f"  target {m:8s}: median {100 * np.median(e):.2f} cm, "
                f"worst {100 * np.max(e):.2f} cm"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--demos", type=int, default=150)
    ap.add_argument(
        "--accuracy", type=int, default=50, help="demos per style for accuracy (0: skip)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figures", action="store_true", help="include the per-demo figures")
    a = ap.parse_args()
    timing(a.demos, a.seed, a.figures)
    if a.accuracy:
        accuracy(a.accuracy, a.seed)


if __name__ == "__main__":
    main()
