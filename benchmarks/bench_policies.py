"""Policy rollout and training speed (issue 4), printed side by side with ratios.

1. Rollout of 150 steps for GRU-256 and MLP-256 at batch 1 and 1000: carried state (the default
   engine, and the PyTorch step engine) against the authors' full-history re-run (the network
   re-run over the whole history at every step, quadratic in the length).
3. fp32 against bf16 products (``--precision bf16``) and ``auto``, the default of ``load``
   (``mimic rollout``, ``evaluate``, the sweep): rollout time at batch 1 and 1000 with the
   ratios fp32 / bf16 and fp32 / auto, the position drift over 150 steps and how far the
   paper's landing point moves.
2. Training seconds per epoch of both models on a 45-demonstration dataset (~100-150 steps each,
   a simulated 50-demo compact session, 45 train / 5 val), for 1 and 2 torch threads and a few
   batch sizes, with the share of the time spent in forward, backward and the optimizer.
4. Training in fp32 against bf16 (``--precision bf16``), 1 thread, same seed: seconds per epoch,
   the ratio, and what bf16 changes in the result: final validation loss and the validation
   throw error of the trained policy (both evaluated in fp32); the MLP also at batch 1024.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_policies.py [--dataset DIR] [--quick]
        [--only training|rollout|precision|train-precision ...]

The machine's load is printed: on a shared 2-core machine, 2-thread timings collapse when the
other core is busy (OpenMP threads wait for each other), so compare rows of one run only.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from mimic.dataset import load_dataset  # noqa: E402
from mimic.policies import TrainConfig, load, train  # noqa: E402
from mimic.policies.data import padded_sequences, transitions  # noqa: E402
from mimic.policies.registry import get_architecture  # noqa: E402
from mimic.policies.training import batch_loss, resolve_config  # noqa: E402


def best_of(fn, repeats: int, *args, **kwargs) -> float:
    """Smallest wall time of ``repeats`` calls ``fn(*args, **kwargs)`` (after one warm-up)."""
    fn(*args, **kwargs)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(*args, **kwargs)
        times.append(time.perf_counter() - t)
    return min(times)


def make_dataset(folder: Path) -> Path:
    """A simulated 50-demo compact session, pre-processed (45 train + 5 val demos)."""
    from mimic.mocap_sim import simulate_to_file
    from mimic.preprocess import preprocess

    bag = folder / "session.bag"
    simulate_to_file(bag, n_demos=50, seed=1, style="compact", fmt="ros1")
    preprocess([bag], out=folder / "ds", seed=0, overwrite=True)
    return folder / "ds"


def initial(policy, batch: int, seed: int = 0) -> np.ndarray:
    ranges = policy.info["rollout_defaults"]
    lo, hi = np.array(ranges["target_min"]), np.array(ranges["target_max"])
    targets = lo + (hi - lo) * np.random.default_rng(seed).random((batch, 3))
    return policy.initial_features(targets)


def bench_rollout(runs: dict[str, Path], quick: bool) -> None:
    print("\n== rollout, 150 steps (ms); ratio = full-history / carried (default engine)")
    head = f"{'model':<8}{'batch':>6}{'carried':>10}{'torch step':>12}{'full hist':>11}{'ratio':>8}"
    print(head)
    for name, run in runs.items():
        policy = load(run, precision="fp32")
        for batch in (1, 1000):
            x0 = initial(policy, batch)
            reps = 5 if batch == 1 else 2
            fast = best_of(policy.rollout, reps, x0, 150)
            step = best_of(policy.rollout, reps, x0, 150, engine="torch")
            full_reps = 1 if (quick or batch > 1) else 3
            if quick and batch > 1 and policy.recurrent:
                full = float("nan")
            else:
                full = best_of(policy.rollout_full_history, full_reps, x0, 150)
            print(
                f"{name:<8}{batch:>6}{fast * 1e3:>10.2f}{step * 1e3:>12.2f}"
                f"{full * 1e3:>11.1f}{full / fast:>8.1f}"
            )


def bench_precision(runs: dict[str, Path], ds_path: Path) -> None:
    """fp32 against bf16 products (Policy.set_precision): 150-step rollout time at batch 1 and
    1000, and what bf16 changes: the largest position difference over 150 steps (8 targets
    across the training range) and the paper throw metric's landing point on the validation
    and training demos' targets (plane 1 m below the start, as a typical session)."""
    from mimic.evaluation.ballistics import trajectory_landing
    from mimic.policies.rollout import bf16_drift, bf16_matmul_available

    ds = load_dataset(ds_path)
    print(
        f"\n== precision, 150 steps (ms); bf16 matrix units: "
        f"{bf16_matmul_available(torch.device('cpu'))}"
    )
    print(
        "fp32 = the faster fp32 engine; auto = load()'s default (what mimic rollout, evaluate and"
        " the sweep use)"
    )
    print(
        f"{'model':<8}{'batch':>6}{'fp32 numpy':>12}{'fp32 torch':>12}{'bf16 torch':>12}"
        f"{'auto':>10}{'fp32/bf16':>10}{'fp32/auto':>10}"
    )
    for name, run in runs.items():
        policy = load(run, precision="fp32")
        default = load(run)
        for batch in (1, 1000):
            x0 = initial(policy, batch)
            reps = 5 if batch == 1 else 2
            policy.set_precision("fp32")
            fast = best_of(policy.rollout, reps, x0, 150)
            step = best_of(policy.rollout, reps, x0, 150, engine="torch")
            policy.set_precision("bf16")
            low = best_of(policy.rollout, reps, x0, 150)
            auto = best_of(default.rollout, reps, x0, 150)  # its warm-up runs the drift check
            best = min(fast, step)
            print(
                f"{name:<8}{batch:>6}{fast * 1e3:>12.1f}{step * 1e3:>12.1f}{low * 1e3:>12.1f}"
                f"{auto * 1e3:>10.1f}{best / low:>10.2f}{best / auto:>10.2f}"
            )
        policy.set_precision("fp32")
        drift = bf16_drift(policy, steps=150)
        targets = np.array([s[0, 9:12] for s in ds.sequences("all")])
        init = policy.initial_features(targets)
        ref = policy.rollout(init, 150, engine="torch")
        policy.set_precision("bf16")
        lowr = policy.rollout(init, 150)
        miss = []
        for a, b in zip(ref, lowr, strict=True):
            _, pa = trajectory_landing(a, -1.0)
            _, pb = trajectory_landing(b, -1.0)
            miss.append(float(np.linalg.norm(pa[:2] - pb[:2])))
        miss = np.asarray(miss)
        ok = np.isfinite(miss)
        print(
            f"{name:<8} bf16 vs fp32: position drift over 150 steps {1000 * drift:.2f} mm; landing "
            f"point moves median {1000 * np.median(miss[ok]):.2f} mm, worst "
            f"{1000 * np.max(miss[ok]):.2f} mm ({ok.sum()} of {len(miss)} rollouts release)"
        )


def profile_epoch(ds, model: str, hidden: int, batch_size: int) -> dict[str, float]:
    """Seconds per epoch split into forward, backward and optimizer (1 epoch, current threads)."""
    cfg = resolve_config(TrainConfig(model=model, hidden=hidden, batch_size=batch_size))
    arch = get_architecture(model)
    from mimic.policies.normalization import Normalization

    seqs = ds.sequences("train")
    norm = Normalization.fit(seqs)
    data = (padded_sequences if arch.recurrent else transitions)(seqs, norm)
    torch.manual_seed(0)
    net = arch.build(norm.n_inputs, hidden)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, fused=True)  # as train() does
    parts = {"forward": 0.0, "backward": 0.0, "optimizer": 0.0}
    perm = torch.randperm(len(data), generator=torch.Generator().manual_seed(0))
    for warm in (True, False):
        for i in range(0, len(data), batch_size):
            b = data.take(perm[i : i + batch_size])
            t0 = time.perf_counter()
            loss = batch_loss(net, b, cfg)[0]
            t1 = time.perf_counter()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            t2 = time.perf_counter()
            opt.step()
            t3 = time.perf_counter()
            if not warm:
                parts["forward"] += t1 - t0
                parts["backward"] += t2 - t1
                parts["optimizer"] += t3 - t2
    return parts


def bench_training(ds_path: Path, quick: bool) -> dict[str, Path]:
    ds = load_dataset(ds_path)
    lengths = [len(s) for s in ds.sequences("train")]
    print(
        f"\n== training on {len(lengths)} train demos ({min(lengths)}-{max(lengths)} steps, "
        f"{sum(lengths)} in all), hidden 256; seconds per epoch"
    )
    epochs = {"mlp": 3 if quick else 5, "gru": 3 if quick else 5}
    runs: dict[str, Path] = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench-policies-"))
    print(
        f"{'model':<6}{'batch':>6}{'1 thread':>10}{'2 threads':>11}{'ratio 2/1':>10}"
        "   profile (1 thread)"
    )
    settings = [("mlp", 64), ("mlp", 256), ("gru", 32), ("gru", 8)]
    if quick:
        settings = [("mlp", 64), ("gru", 32)]
    prev = torch.get_num_threads()
    for model, batch in settings:
        per = {}
        for threads in (1, 2):
            cfg = TrainConfig(
                model=model, hidden=256, epochs=epochs[model], batch_size=batch, threads=threads
            )
            out = tmp / f"{model}-{batch}-{threads}"
            per[threads] = train(ds, cfg, out, progress=False).train_seconds / cfg.epochs
            if threads == 1 and model not in runs:
                runs[model] = out
        torch.set_num_threads(1)
        parts = profile_epoch(ds, model, 256, batch)
        torch.set_num_threads(prev)
        total = sum(parts.values())
        share = "  ".join(f"{k} {v / total:.0%}" for k, v in parts.items())
        print(
            f"{model:<6}{batch:>6}{per[1]:>10.3f}{per[2]:>11.3f}{per[2] / per[1]:>10.2f}   {share}"
        )
    return runs


def median_epoch_seconds(history: list[dict[str, float]]) -> float:
    """Median seconds of one epoch (robust to load spikes on a shared machine)."""
    seconds = np.array([r["seconds"] for r in history])
    return float(np.median(np.diff(seconds, prepend=0.0)))


def bench_training_precision(ds_path: Path, quick: bool) -> None:
    """fp32 against bf16 training (TrainConfig.precision) of GRU-256 and MLP-256, same seed, one
    thread: median seconds per epoch, and the final validation loss and val throw error (fp32
    evaluation) of each run. The MLP also at batch 1024, where bf16's products pay."""
    from mimic.evaluation import evaluate
    from mimic.policies.rollout import bf16_matmul_available

    ds = load_dataset(ds_path)
    epochs = 5 if quick else 20
    print(
        f"\n== training precision, hidden 256, {epochs} epochs, 1 thread, seed 0; bf16 matrix "
        f"units: {bf16_matmul_available(torch.device('cpu'))}; median s/epoch"
    )
    print(
        f"{'model':<6}{'batch':>6}{'fp32 s/ep':>10}{'bf16 s/ep':>10}{'fp32/bf16':>10}"
        f"{'val loss fp32':>15}{'bf16':>9}{'val throw err* fp32':>21}{'bf16':>8}"
        f"{'released fp32':>15}{'bf16':>6}"
    )
    tmp = Path(tempfile.mkdtemp(prefix="bench-precision-"))
    for model, batch in (("gru", 32), ("mlp", 64), ("mlp", 1024)):
        per, val, throw, rate = {}, {}, {}, {}
        for precision in ("fp32", "bf16"):
            cfg = TrainConfig(
                model=model,
                hidden=256,
                epochs=epochs,
                batch_size=batch,
                threads=1,
                seed=0,
                precision=precision,
            )
            res = train(ds, cfg, tmp / f"{model}-{batch}-{precision}", progress=False)
            per[precision] = median_epoch_seconds(res.history)
            val[precision] = res.final_val_loss
            metrics = evaluate(load(res.run_dir), ds, "val").metrics
            throw[precision] = metrics["throw_error_released"]
            rate[precision] = metrics["release_rate"]
        print(
            f"{model:<6}{batch:>6}{per['fp32']:>10.3f}{per['bf16']:>10.3f}"
            f"{per['fp32'] / per['bf16']:>10.2f}{val['fp32']:>15.4f}{val['bf16']:>9.4f}"
            f"{throw['fp32']:>21.3f}{throw['bf16']:>8.3f}{rate['fp32']:>15.2f}{rate['bf16']:>6.2f}"
        )
    print("(* over the rollouts that release, m; released: share of val rollouts that release)")


SECTIONS = ("training", "rollout", "precision", "train-precision")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, help="dataset folder (default: simulate one)")
    ap.add_argument("--quick", action="store_true", help="fewer settings and repeats")
    ap.add_argument("--threads", type=int, default=1, help="torch threads for the rollouts")
    ap.add_argument(
        "--only", nargs="+", choices=SECTIONS, default=list(SECTIONS), help="sections to run"
    )
    args = ap.parse_args()
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average {os.getloadavg()}")
    if args.dataset is None:
        folder = Path(tempfile.mkdtemp(prefix="bench-policies-ds-"))
        t = time.perf_counter()
        args.dataset = make_dataset(folder)
        print(f"simulated + pre-processed the dataset in {time.perf_counter() - t:.1f} s")
    if "train-precision" in args.only:
        bench_training_precision(args.dataset, args.quick)
    if {"training", "rollout", "precision"} & set(args.only):
        runs = bench_training(args.dataset, args.quick)  # the rollouts use its runs
        torch.set_num_threads(args.threads)
        blas = os.environ.get("OPENBLAS_NUM_THREADS", "default")
        print(f"\n(rollout with {args.threads} torch thread(s), OPENBLAS_NUM_THREADS={blas})")
        if "rollout" in args.only:
            bench_rollout(runs, args.quick)
        if "precision" in args.only:
            bench_precision(runs, args.dataset)
    print(f"\nload average at the end {os.getloadavg()}")


if __name__ == "__main__":
    main()
