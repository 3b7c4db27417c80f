"""Where the time of the paper's training regimen (sweeps/paper.toml) goes, and its wall time.

Measures on this machine, on a simulated 50-demo compact session (the paper spec's dataset):

1. seconds per training epoch of every architecture/width of the regimen, with 1 and 2 torch
   threads in one process;
2. the same with two processes training side by side, 1 thread each (what the local pool does);
3. evaluation (batched rollout of both splits) per run and the fixed cost of one run;

4. the extra cost of a snapshot (writing a shorter run's folder during a longer training);

then extrapolates the wall time of the 84-run regimen for these schedules, using longest-first
(LPT) scheduling of the measured run costs on the workers:

  A  one worker (1 or 2 threads), every run trained on its own
  B  two workers, 1 thread each, every run trained on its own (the schedule before prefix sharing)
  C  B + epoch-prefix sharing: what `mimic sweep` does. The 20/50/100 and 300/600/1200 epoch runs
     of one setting are prefixes of the longest, so each of the 28 training tasks
     (mimic.evaluation.sweep.schedule.training_groups) trains its longest run once, writing the
     shorter ones as snapshots; a task costs its longest run + per snapshot (writing + evaluation)

    .venv/bin/python benchmarks/bench_evaluation.py [--epochs-mlp 2] [--epochs-gru 4] [--quick]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def per_epoch(ds_path: str, model: str, hidden: int, epochs: int, threads: int) -> float:
    """Wall seconds per epoch of one training (torch limited to ``threads``)."""
    return _train(ds_path, model, hidden, epochs, threads)[0] / epochs


def cpu_per_epoch(ds_path: str, model: str, hidden: int, epochs: int) -> float:
    """CPU seconds per epoch of single-threaded training: the slope between a 1-epoch and a
    (1 + epochs)-epoch run, so fixed costs cancel. On a shared machine this is what the epoch
    costs on a free core, whatever the other processes do."""
    return (
        _train(ds_path, model, hidden, 1 + epochs, 1)[1] - _train(ds_path, model, hidden, 1, 1)[1]
    ) / epochs


def _train(ds_path: str, model: str, hidden: int, epochs: int, threads: int) -> tuple[float, float]:
    """(training wall seconds, process CPU seconds of the whole train call)."""
    from mimic.evaluation.sweep.execute import set_threads
    from mimic.policies import TrainConfig, train

    set_threads(threads)
    with tempfile.TemporaryDirectory() as tmp:
        cpu = time.process_time()
        res = train(
            ds_path,
            TrainConfig(model=model, hidden=hidden, epochs=epochs),
            Path(tmp) / "r",
            progress=False,
        )
        cpu = time.process_time() - cpu
    return res.train_seconds, cpu


def _pair_worker(args: tuple[str, str, int, int]) -> float:
    return per_epoch(*args, threads=1)


def batched_models(hidden: int, k: int, steps: int = 200) -> float:
    """Seconds per model per optimizer step when ``k`` MLPs (two hidden layers, batch 64) are
    trained as one stacked model (batched matmuls) in one single-threaded process."""
    import torch

    torch.set_num_threads(1)
    gen = torch.Generator().manual_seed(0)
    shapes = ((12, hidden), (hidden, hidden), (hidden, 8))
    ws = [torch.randn(k, a, b, generator=gen).mul_(0.1).requires_grad_() for a, b in shapes]
    opt = torch.optim.Adam(ws, lr=1e-4)
    x, y = torch.randn(k, 64, 12, generator=gen), torch.randn(k, 64, 8, generator=gen)
    t = time.perf_counter()
    for _ in range(steps):
        out = torch.relu(torch.relu(x @ ws[0]) @ ws[1]) @ ws[2]
        loss = torch.nn.functional.huber_loss(out, y)
        opt.zero_grad()
        loss.backward()
        opt.step()
    return (time.perf_counter() - t) / steps / k


def lpt(costs: list[float], workers: int) -> float:
    """Makespan of longest-processing-time-first scheduling on ``workers`` machines."""
    loads = [0.0] * workers
    for c in sorted(costs, reverse=True):
        i = loads.index(min(loads))
        loads[i] += c
    return max(loads)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs-mlp", type=int, default=2, help="epochs timed per MLP width")
    ap.add_argument("--epochs-gru", type=int, default=4, help="epochs timed per GRU width")
    ap.add_argument("--data", type=Path, default=Path(tempfile.gettempdir()) / "mimic-bench-eval")
    ap.add_argument("--quick", action="store_true", help="only widths 128 and 256")
    args = ap.parse_args()

    from mimic.evaluation.spec import expand, load_spec
    from mimic.evaluation.sweep.schedule import prepare_dataset, training_groups

    spec_path = REPO / "sweeps" / "paper.toml"
    spec = load_spec(spec_path)
    t0 = time.perf_counter()
    ds_path = str(prepare_dataset(spec, "compact", spec_path.parent, args.data))
    print(f"dataset {ds_path} ready in {time.perf_counter() - t0:.1f} s")
    from mimic.dataset import load_dataset

    ds = load_dataset(ds_path)
    lengths = [len(s) for s in ds.sequences("train")]
    print(
        f"  {len(lengths)} train demos, {sum(lengths)} steps "
        f"(mean {sum(lengths) / len(lengths):.0f})"
    )

    wide = load_dataset(prepare_dataset(spec, "wide", spec_path.parent, args.data))
    wide_steps = sum(len(s) for s in wide.sequences("train"))
    scale = {"compact": 1.0, "wide": wide_steps / sum(lengths)}
    print(f"  wide session: {wide_steps} train steps ({scale['wide']:.2f}x compact; cost scaled)")

    widths = {"mlp": [128, 256, 512, 1024], "gru": [128, 256, 512]}
    if args.quick:
        widths = {k: v[:2] for k, v in widths.items()}
    epochs = {"mlp": args.epochs_mlp, "gru": args.epochs_gru}
    per_epoch(ds_path, "mlp", 16, 1, 1)  # warm-up: first-use imports are not training time

    table: dict[tuple[str, int], dict[str, float]] = {}
    print(
        "\nseconds per epoch   CPU (1 thread)  wall 1 thread  wall 2 threads  ratio  "
        "wall 2 procs x 1 thread (each)"
    )
    ctx = mp.get_context("spawn")
    with ctx.Pool(2) as pool:
        pool.map(_pair_worker, [(ds_path, "mlp", 16, 1)] * 2)  # warm both workers
        for model, ws in widths.items():
            for h in ws:
                e = epochs[model]
                one = per_epoch(ds_path, model, h, e, 1)
                two = per_epoch(ds_path, model, h, e, 2)
                pair = pool.map(_pair_worker, [(ds_path, model, h, e)] * 2)
                par = sum(pair) / 2
                cpu = cpu_per_epoch(ds_path, model, h, e)
                table[(model, h)] = {"t1": one, "t2": two, "par": par, "cpu": cpu}
                print(
                    f"  {model}-{h:<5}  {cpu:10.3f}     {one:10.3f}     {two:10.3f}   "
                    f"{one / two:5.2f}x  {par:8.3f}  (throughput {2 * one / par:4.2f}x one process)"
                )

    # fixed cost of one run besides the epochs: evaluation of both splits + run-folder writing
    from mimic.evaluation import evaluate
    from mimic.policies import TrainConfig, load, train

    fixed = {}  # CPU seconds of one run's fixed part: setup, run-folder writing, evaluation
    snapshot = {}  # CPU seconds a snapshot adds to a task: its folder writing + its evaluation
    for model, h in (("mlp", 512), ("gru", 256)):
        with tempfile.TemporaryDirectory() as tmp:
            c0 = time.process_time()
            res = train(
                ds_path,
                TrainConfig(model=model, hidden=h, epochs=1),
                Path(tmp) / "r",
                progress=False,
            )
            c1 = time.process_time()
            pol = load(res.run_dir)
            for split in ("train", "val"):
                evaluate(pol, ds, split)
            c2 = time.process_time()
            # a snapshot's own cost: train 2 epochs with and without a snapshot at epoch 1
            c3 = time.process_time()
            cfg2 = TrainConfig(model=model, hidden=h, epochs=2)
            train(ds_path, cfg2, Path(tmp) / "plain", progress=False)
            c4 = time.process_time()
            train(
                ds_path,
                cfg2,
                Path(tmp) / "shot",
                progress=False,
                snapshots={1: Path(tmp) / "shot-e1"},
            )
            c5 = time.process_time()
        setup = c1 - c0 - table[(model, h)]["cpu"] if (model, h) in table else c1 - c0
        fixed[model] = max(setup, 0.0) + (c2 - c1)
        write = max((c5 - c4) - (c4 - c3), 0.0)
        snapshot[model] = write + (c2 - c1)
        print(
            f"\n{model}-{h}: CPU s of evaluating both splits {c2 - c1:.2f}, "
            f"of run setup + writing {setup:.2f}, of writing a snapshot {write:.2f}"
        )

    runs = expand(spec, spec_path)

    def cost(run, key: str, epochs_override: int | None = None) -> float:
        s = run.settings
        w = s["hidden"]
        m = s["model"]
        ref = table.get((m, w))
        if ref is None:  # --quick: scale from the largest measured width (cost ~ width^2)
            wm = max(x for (mm, x) in table if mm == m)
            ref = {k: v * (w / wm) ** 2 for k, v in table[(m, wm)].items()}
        return (epochs_override or s["epochs"]) * ref[key] * scale[run.dataset] + fixed[m]

    # C: the sweep's training tasks: only the longest run of each is trained, with snapshots
    groups = training_groups(runs)

    def shared(key: str) -> list[float]:
        out = []
        for rs in groups:
            top = rs[-1]  # training_groups sorts each group by epochs
            out.append(cost(top, key) + (len(rs) - 1) * snapshot[top.settings["model"]])
        return out

    gru = sum(cost(r, "cpu") for r in runs if r.settings["model"] == "gru")
    mlp = sum(cost(r, "cpu") for r in runs if r.settings["model"] == "mlp")
    trained = sum(g[-1].settings["epochs"] for g in groups)
    print(
        f"\npaper regimen, {len(runs)} runs ({sum(r.settings['epochs'] for r in runs)} epochs); "
        f"with prefix sharing {len(groups)} training tasks ({trained} epochs):"
    )
    print(f"  compute share: GRU {gru / (gru + mlp):.0%}, MLP {mlp / (gru + mlp):.0%}")
    rows = [
        ("A1 1 worker x 1 thread", lpt([cost(r, "t1") for r in runs], 1)),
        ("A2 1 worker x 2 threads (measured)", lpt([cost(r, "t2") for r in runs], 1)),
        ("B  2 workers x 1 thread (measured pairs)", lpt([cost(r, "par") for r in runs], 2)),
        ("B' 2 workers x 1 thread (2 free cores: CPU s)", lpt([cost(r, "cpu") for r in runs], 2)),
        ("C  B + epoch-prefix sharing (measured pairs)", lpt(shared("par"), 2)),
        ("C' B' + epoch-prefix sharing (2 free cores: CPU s)", lpt(shared("cpu"), 2)),
    ]
    base = rows[0][1]
    for name, secs in rows:
        print(f"  {name:<50} {secs / 3600:6.2f} h  ({base / secs:5.2f}x A1)")
    print(
        f"estimated wall time of `mimic sweep sweeps/paper.toml --workers 2` (C'): "
        f"{rows[-1][1] / 3600:.2f} h on two free cores, {rows[-2][1] / 3600:.2f} h from the "
        f"measured side-by-side pairs (was {rows[3][1] / 3600:.2f} h / {rows[2][1] / 3600:.2f} h "
        "without sharing)"
    )

    print("\nbatching k MLPs in one process (stacked matmuls, 1 thread): ms per model-step")
    for h in (128, 512):
        one, four = batched_models(h, 1), batched_models(h, 4)
        print(f"  mlp-{h:<5} k=1 {one * 1e3:6.2f}   k=4 {four * 1e3:6.2f}   ({one / four:4.2f}x)")


if __name__ == "__main__":
    main()
