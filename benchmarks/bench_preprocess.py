"""Pre-processing benchmark: time to preprocess a simulated session and the share of each step,
plus the accuracy of both target methods and of the release time against the simulator's truth.

    .venv/bin/python benchmarks/bench_preprocess.py                 # 150 demos, timing + accuracy
    .venv/bin/python benchmarks/bench_preprocess.py --demos 0 --accuracy 30   # accuracy only
    .venv/bin/python benchmarks/bench_preprocess.py --families arrival,fast --seed 3

Accuracy runs every session family of ``mimic.mocap_sim.families`` (arrival-time stamps, nets that
catch before the plane, per-throw drag, other datum and throw direction, 60-360 Hz), each written
to a real file and pre-processed with no config, as a new user would; then sessions from the
independent generator (``../shared/tools/independent_session.py``, written without mimic's code:
its own motion model, net, bursty stamp delivery and noise) across its options, on seeds drawn
fresh on each run and printed (``--indep-seed`` repeats a run). Those are the sessions that
count: our own families agree with our own pre-processing by construction.

    .venv/bin/python benchmarks/bench_preprocess.py --demos 0 --accuracy 30 --families none
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from mimic.cli.present_recordings import describe_file_summary
from mimic.errors import MimicError
from mimic.mocap_sim import simulate_to_file
from mimic.mocap_sim.families import FAMILIES, family_options
from mimic.preprocess import preprocess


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


REPO = Path(__file__).resolve().parents[1]
GENERATOR = REPO.parent / "shared" / "tools" / "independent_session.py"
#: Independent-generator configurations: name -> its command-line options.
INDEPENDENT = {
    "ind-pose-120": ["--msg", "pose", "--rate", "120"],
    "ind-odom-240": ["--msg", "odom", "--rate", "240"],
    "ind-pose-360": ["--msg", "pose", "--rate", "360", "--yaw", "60"],
    "ind-odom-60": ["--msg", "odom", "--rate", "60", "--yaw", "10"],
    "ind-pose-100n": [
        "--msg", "pose", "--rate", "100", "--names", "Hand,PET,Bin", "--prefix", "/vicon/{}",
    ],
}  # fmt: skip
#: The generator's regime of the paper authors' real session (``--paper FORM``).
PAPER_FORMS = ("paper-csv", "paper-bag")

SUFFIX = {"ros1": ".bag", "ros2": "", "ros2-mcap": ".mcap", "motive-csv": ".csv", "c3d": ".c3d"}


def _stats(x: list[float], scale: float) -> str:
    if not x:
        return "      -"
    a = np.abs(np.asarray(x)) * scale
    return f"{np.median(a):6.1f} / {np.max(a):6.1f}"


def family_accuracy(family: str, n: int, seed: int, bad_fraction: float) -> dict[str, object]:
    """Simulate ``family`` (n throws, some aborted/occluded), write it, run ``preprocess`` with
    no config (auto datum, roles from the file) and compare every demonstration with the truth."""
    opts = family_options(family)
    fmt = opts.get("fmt", "ros1")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{family}{SUFFIX[fmt]}"
        if fmt == "ros2":
            path = Path(tmp) / family
        kw = {"aborted_fraction": bad_fraction, "occluded_fraction": bad_fraction, **opts}
        truth = simulate_to_file(path, n, seed=seed, **kw)  # a family may set its own shares
        try:
            res = preprocess([path], figures=False)
        except MimicError as exc:
            return {"family": family, "error": str(exc)}
    rows = [{**t, "start": t["motion_start"], "valid": t["kind"] == "ok"} for t in truth["demos"]]
    return score(family, res, rows)


def score(name: str, res: Any, rows: list[dict[str, Any]]) -> dict[str, object]:
    """A pre-processing result against truth rows (``start``: motion start, ``valid``,
    ``release_time``, ``target``): a demonstration whose motion start is within 0.3 s matches."""
    infos = res.demos
    errs: dict[str, list[float]] = {"drag": [], "parabola": [], "final": [], "release": []}
    kept_invalid, lost_valid, reasons = 0, 0, Counter()
    for t in rows:
        d = min(infos, key=lambda x: abs(x.start_time - t["start"]), default=None)
        if d is None or abs(d.start_time - t["start"]) > 0.3:
            lost_valid += t["valid"]
            reasons["not found"] += t["valid"]
            continue
        if not d.ok:
            reasons[d.extra.get("reason_code", "?")] += 1
            lost_valid += t["valid"]
            continue
        if not t["valid"]:
            kept_invalid += 1
            continue
        errs["release"].append(d.release_time - t["release_time"])
        for m in ("drag", "parabola"):
            if d.extra.get(f"target_{m}") is not None:
                errs[m].append(float(np.linalg.norm(np.subtract(d.extra[f"target_{m}"][:2],
                                                                t["target"][:2]))))  # fmt: skip
        errs["final"].append(float(np.linalg.norm(np.subtract(d.target[:2], t["target"][:2]))))
    return {
        "family": name,
        "throws": len(rows),
        "valid": sum(t["valid"] for t in rows),
        "kept": sum(d.ok for d in infos),
        "kept_invalid": kept_invalid,
        "lost_valid": lost_valid,
        "rejected": dict(reasons),
        "errs": errs,
        "flagged": res.summary.get("flagged", 0),
        "trust": res.summary.get("trust", {}),
        "file": res.summary["files"][0],
    }


def clock_cost(rate: float = 360.0, minutes: float = 10.0, seed: int = 0) -> None:
    """Seconds the clock model takes on ``minutes`` of three bodies' bursty arrival stamps at
    ``rate`` Hz (frames in bursts of 1-3, 1-4 ms latency, 1 % dropped), with and without a
    camera lattice that the stamps can show (0.2 ms or 1-4 ms of latency jitter)."""
    from mimic.recording.clock import recover_capture_clock
    from mimic.recording.model import BodyTrack

    rng = np.random.default_rng(seed)
    frames = np.arange(int(minutes * 60 * rate)) / rate
    for jitter in ((0.0008, 0.0012), (0.001, 0.004)):
        tracks = {}
        for j in range(3):
            cap = frames[rng.random(len(frames)) > 0.01]
            arr = np.empty_like(cap)
            i = 0
            while i < len(cap):
                n = int(rng.integers(1, 4))
                arr[i : i + n] = cap[min(i + n, len(cap)) - 1] + rng.uniform(*jitter)
                arr[i : i + n] += np.arange(len(arr[i : i + n])) * 2e-5
                i += n
            n = len(cap)
            tracks[f"b{j}"] = BodyTrack(f"b{j}", np.maximum.accumulate(arr), np.zeros((n, 3)),
                                        np.tile([0, 0, 0, 1.0], (n, 1)))  # fmt: skip
        t = time.perf_counter()
        _, report = recover_capture_clock(tracks)
        wall = time.perf_counter() - t
        print(
            f"clock model, {minutes:g} min x 3 bodies at {rate:g} Hz, latency "
            f"{1e3 * jitter[0]:.1f}-{1e3 * jitter[1]:.1f} ms: {wall:.2f} s ({report.kind})"
        )


def independent_accuracy(name: str, n: int, seed: int) -> dict[str, object]:
    """A session of the independent generator (its options ``INDEPENDENT[name]``), pre-processed
    with no config and compared with its truth file: motion start within 0.3 s matches a demo."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{name}.bag"
        cmd = [sys.executable, str(GENERATOR), str(path), "--seed", str(seed), "--demos", str(n)]
        subprocess.run(cmd + INDEPENDENT[name], check=True, capture_output=True)
        truth = json.loads(Path(f"{path}.truth.json").read_text())
        try:
            res = preprocess([path], figures=False)
        except MimicError as exc:
            return {"family": name, "error": str(exc)}
    rows = [
        {**t, "start": t["start_time"], "valid": t["status"] == "valid"} for t in truth["demos"]
    ]
    return score(name, res, rows)


def paper_accuracy(name: str, n: int, seed: int) -> dict[str, object]:
    """A ``--paper csv|bag`` session of the independent generator (one CSV per window of a
    forward-filled 100 Hz grid, or one bag of the distinct samples), all its files given to one
    ``preprocess`` with no config, against its truth; with the oracle's figure beside it."""
    form = name.removeprefix("paper-")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / name
        cmd = [sys.executable, str(GENERATOR), str(out), "--paper", form, "--seed", str(seed),
               "--demos", str(n)]  # fmt: skip
        subprocess.run(cmd, check=True, capture_output=True)
        truth_file = out / ("truth.json" if form == "csv" else "s.bag.truth.json")
        truth = json.loads(truth_file.read_text())
        paths = sorted(out.glob("*.csv")) if form == "csv" else [out / "s.bag"]
        oracle = paper_oracle(sorted(out.glob("*.csv")), truth) if form == "csv" else []
        try:
            res = preprocess(paths, figures=False)
        except MimicError as exc:
            return {"family": name, "error": str(exc)}
    rows = [
        {**t, "start": t["start_time"], "valid": t["status"] == "valid"} for t in truth["demos"]
    ]
    r = score(name, res, rows)
    r["oracle"] = oracle
    return r


def paper_oracle(csvs: list[Path], truth: dict[str, Any], k: float = 0.30) -> list[float]:
    """How well the information in the files can place the targets: each window's distinct
    bottle samples (the forward fill's repeats dropped, stamps moved half a grid step earlier)
    from the true release to the true net passage, fitted by mimic's own ``fit_drag_flight``
    with the session's k (the generator's 0.25-0.35 1/m), flown to the plane; the distance (m)
    to the true target per throw."""
    import pandas as pd

    from mimic.flight import descend_to_plane, fit_drag_flight

    errs = []
    for path, t in zip(csvs, truth["demos"], strict=False):
        table = pd.read_csv(path)
        cols = [f"Bottle.position.{a}" for a in "xyz"]
        p = table[cols].to_numpy()
        fresh = np.r_[True, np.any(p[1:] != p[:-1], axis=1)]
        times = table["Time"].to_numpy()[fresh] - 0.005
        p = p[fresh]
        sel = (times > t["release_time"]) & (p[:, 0] > truth["net_x"])
        if sel.sum() < 4:
            continue
        t0 = float(times[sel][0])
        fit = fit_drag_flight(times[sel] - t0, p[sel], drag_k=k)
        hit = descend_to_plane(fit.state, k, truth["plane_z"])
        errs.append(float(np.linalg.norm(hit.point - np.asarray(t["target"]))))
    return errs


def accuracy(
    families: list[str],
    n: int,
    seed: int,
    bad_fraction: float,
    independent: list[str],
    indep_seed: int,
) -> None:
    print(
        f"\npreprocess accuracy against the truth, {n} throws per family, seed {seed}, "
        f"{100 * bad_fraction:.0f} % aborted + {100 * bad_fraction:.0f} % flight-occluded, "
        "no config (auto datum, roles from the file)"
    )
    head = (
        f"{'family':12s} {'kept':>9s} {'bad kept':>8s} {'lost':>4s} "
        f"{'drag cm med/worst':>18s} {'parabola cm':>16s} {'final cm':>16s} {'release ms':>16s}"
    )
    print(head)
    runs = [(fam, lambda fam=fam: family_accuracy(fam, n, seed, bad_fraction)) for fam in families]
    if independent and not GENERATOR.exists():
        print(f"(independent generator not found at {GENERATOR}: its sessions are skipped)")
        independent = []
    for i, name in enumerate(independent):
        run = paper_accuracy if name in PAPER_FORMS else independent_accuracy
        runs.append((name, lambda name=name, i=i, run=run: run(name, n, indep_seed + i)))
    if independent:
        print(f"(independent generator seeds {indep_seed}..{indep_seed + len(independent) - 1})")
    for fam, run in runs:
        t0 = time.perf_counter()
        r = run()
        wall = time.perf_counter() - t0
        if "error" in r:
            print(f"{fam:12s} ERROR {r['error']}")
            continue
        e = r["errs"]
        print(
            f"{fam:12s} {r['kept']:>3d} of {r['valid']:>2d} {r['kept_invalid']:>8d} "
            f"{r['lost_valid']:>4d} {_stats(e['drag'], 100):>18s} {_stats(e['parabola'], 100):>16s}"
            f" {_stats(e['final'], 100):>16s} {_stats(e['release'], 1000):>16s}"
        )
        trust = "; ".join(
            f"{k.removesuffix('_m').replace('_', ' ')} {100 * v['median']:.1f} / "
            f"{100 * v['worst']:.1f} cm"
            for k, v in r.get("trust", {}).items()
        )
        print(f"{'':12s} rejected: {r['rejected']}; flagged {r['flagged']}; {wall:.1f} s wall")
        print(f"{'':12s} {trust}")
        print(f"{'':12s} {describe_file_summary(r['file'])}")
        if r.get("oracle"):
            print(f"{'':12s} oracle (true flight samples, k 0.30): {_stats(r['oracle'], 100)} cm")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--demos", type=int, default=150, help="demos of the timing run (0: skip)")
    ap.add_argument(
        "--accuracy", type=int, default=30, help="throws per family for accuracy (0: skip)"
    )
    ap.add_argument(
        "--families", default=",".join(FAMILIES), help="comma-separated families ('none': none)"
    )
    ap.add_argument(
        "--independent",
        default=",".join([*INDEPENDENT, *PAPER_FORMS]),
        help="independent-generator configurations "
        f"({', '.join([*INDEPENDENT, *PAPER_FORMS])}; 'none': none)",
    )
    ap.add_argument(
        "--indep-seed", type=int, default=None, help="first generator seed (default: fresh)"
    )
    ap.add_argument("--bad", type=float, default=0.07, help="aborted and occluded share each")
    ap.add_argument("--seed", type=int, default=100, help="judge on seeds >= 100 (tuned on 0-9)")
    ap.add_argument("--figures", action="store_true", help="include the per-demo figures")
    ap.add_argument(
        "--clock", action="store_true", help="time the clock model on 10 min of 360 Hz stamps"
    )
    a = ap.parse_args()
    if a.demos:
        timing(a.demos, a.seed, a.figures)
    if a.clock:
        clock_cost()
    if a.accuracy:
        fams = [] if a.families == "none" else a.families.split(",")
        ind = [] if a.independent == "none" else a.independent.split(",")
        indep_seed = a.indep_seed
        if indep_seed is None:
            indep_seed = int(np.random.default_rng().integers(1000, 1_000_000))
        accuracy(fams, a.accuracy, a.seed, a.bad, ind, indep_seed)


if __name__ == "__main__":
    main()
