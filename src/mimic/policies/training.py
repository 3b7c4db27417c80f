"""Training a policy on a dataset (paper Section 5.3): Adam, Huber pose loss, BCE release loss.

Loss per predicted step (teacher forcing: the inputs are the demonstration's own features)::

    L = mean_k Huber_delta(y_k - y*_k)  +  release_weight * BCEWithLogits(g_logit, g*)

over the seven standardized pose outputs k (see ``normalization``) plus the release term: the
network's eighth output is a logit, ``sigmoid(logit)`` is the release probability fed back during
a rollout, and the demonstration's next release signal g* (0 or 1) is its target. BCE on the logit
is the proper likelihood loss for a probability (numerically stable, no vanishing gradient of a
saturated sigmoid, unlike Huber on sigmoid(logit)); with ``release_weight = 1`` both terms have a
similar scale at the start of training. The step losses are averaged over every real step of every
demonstration (padding masked out), so long and short demonstrations weigh per step.

Feed-forward models train on shuffled transitions; recurrent models on whole demonstrations,
shuffled each epoch, each batch padded to its longest member. Same seed -> same weights on CPU
(seeded init, seeded shuffling generator; CPU kernels are deterministic for a fixed thread
count).

Precision (``TrainConfig.precision``): "bf16" runs the forward pass, and so its backward, in
bfloat16 (AMX / AVX-512 BF16 matrix units on a recent x86 CPU), with fp32 master weights, fp32
optimizer state and the loss in fp32; "auto" picks bf16 where the device has such units and the
batches are large enough for them to pay (``training_precision``). The validation losses are
always fp32. ``benchmarks/bench_policies.py`` measures the speed and what bf16 changes in the
final validation loss and throw error.

Epoch prefixes: the learning rate is constant and the shuffling generator advances the same way
whatever the run's length, so the first N epochs of a longer run *are* an N-epoch run. ``train``
can therefore write complete run folders of shorter runs on the way (``snapshots``): a sweep over
20/50/100 epochs trains only the 100-epoch run. Validation losses use no random numbers, so
computing an extra one at a snapshot epoch (as an N-epoch run does at its last epoch) leaves the
weights unchanged.
"""

from __future__ import annotations

import contextlib
import copy
import csv
import datetime as _dt
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from mimic import __version__
from mimic.dataset import Dataset, load_dataset
from mimic.errors import ConfigError, DatasetError
from mimic.features import FEATURES, OUTPUTS, QUAT, TARGET
from mimic.io_utils import atomic_dir, check_output_dir
from mimic.policies.checkpoint import FORMAT, FORMAT_VERSION, RUN_JSON, save_checkpoint
from mimic.policies.config import MAX_BATCH, MAX_EPOCHS, MAX_HIDDEN, SELECTS, TrainConfig
from mimic.policies.data import Batchable, padded_sequences, perturb_pose, transitions
from mimic.policies.device import BF16_MIN_BATCH, bf16_matmul_available, pick_device
from mimic.policies.normalization import Normalization
from mimic.policies.physics_loss import release_miss, throw_targets
from mimic.policies.progress import EpochProgress, TrainProgress
from mimic.policies.records import RunInfo
from mimic.policies.registry import PolicyNet, StepContext, get_architecture
from mimic.policies.rollout import Policy
from mimic.throw_physics import plane_height, throw_physics

#: A validation score of a policy on a dataset (lower is better), e.g. its val target_miss:
#: given to ``train`` by the layer above (``mimic.evaluation.scoring``).
PolicyScorer = Callable[[Policy, Dataset], float]


@dataclass
class TrainResult:
    """What a training run produced (``snapshots``: epoch count -> the snapshot runs written on
    the way, see ``train``)."""

    run_dir: Path
    train_seconds: float
    final_train_loss: float
    final_val_loss: float | None
    history: list[dict[str, float]] = field(default_factory=list)
    epochs: int = 0
    snapshots: dict[int, TrainResult] = field(default_factory=dict)
    #: the epoch whose weights the run ships and its score (``TrainConfig.select``)
    best_epoch: int = 0
    best_score: float | None = None


def resolve_config(config: TrainConfig) -> TrainConfig:
    """A copy with the architecture defaults filled in; ConfigError for an invalid value."""
    arch = get_architecture(config.model)
    cfg = config.model_copy()
    cfg.lr = arch.default_lr if cfg.lr is None else cfg.lr
    cfg.batch_size = arch.default_batch_size if cfg.batch_size is None else cfg.batch_size
    cfg.arch = arch.settings(cfg.arch).model_dump()  # ConfigError naming a bad one
    checks = {
        "hidden": 1 <= cfg.hidden <= MAX_HIDDEN,
        "epochs": 1 <= cfg.epochs <= MAX_EPOCHS,
        "lr": cfg.lr > 0 and math.isfinite(cfg.lr),
        "batch_size": 1 <= cfg.batch_size <= MAX_BATCH,
        "val_every": cfg.val_every >= 1,
        "release_weight": cfg.release_weight >= 0,
        "physics_weight": cfg.physics_weight >= 0 and math.isfinite(cfg.physics_weight),
        "huber_delta": cfg.huber_delta > 0,
        "input_noise": cfg.input_noise >= 0,
        "device": cfg.device in ("auto", "cpu", "cuda"),
        "patience": cfg.patience is None or cfg.patience >= 1,
        "select": cfg.select in SELECTS,
    }
    bad = [k for k, ok in checks.items() if not ok]
    if bad:
        raise ConfigError(
            f"invalid training settings: {', '.join(f'{k}={getattr(cfg, k)!r}' for k in bad)} "
            f"(hidden 1-{MAX_HIDDEN}, epochs 1-{MAX_EPOCHS}, batch_size 1-{MAX_BATCH}, lr > 0)"
        )
    return cfg


def fold_arch(settings: Mapping[str, Any]) -> dict[str, Any]:
    """Settings with the sweep-spec keys ``arch.KEY`` folded into the ``arch`` dict."""
    out = dict(settings)
    nested = {k[len("arch.") :]: out.pop(k) for k in list(out) if k.startswith("arch.")}
    if nested:
        out["arch"] = {**dict(out.get("arch") or {}), **nested}
    return out


def config_from_settings(settings: Mapping[str, Any]) -> TrainConfig:
    """A TrainConfig from plain settings (a sweep spec's), every value type-checked first: a
    string or a boolean where a number belongs is a ConfigError naming the key, before any
    work (never a traceback after the first runs were trained)."""
    import typing

    settings = fold_arch(settings)
    for key, value in settings.items():
        if key == "arch":
            if not isinstance(value, dict):
                raise ConfigError(f"setting arch = {value!r} must be a table of settings")
            continue
        if key not in TrainConfig.model_fields:
            raise ConfigError(f"unknown training setting {key!r}")
        hint = TrainConfig.model_fields[key].annotation
        allowed = typing.get_args(hint) or (hint,)
        ok = any(
            (value is None and t is type(None))
            or (t is bool and isinstance(value, bool))
            or (t is int and isinstance(value, int) and not isinstance(value, bool))
            or (t is float and isinstance(value, (int, float)) and not isinstance(value, bool))
            or (t is str and isinstance(value, str))
            or (typing.get_origin(t) is typing.Literal and value in typing.get_args(t))
            for t in allowed
        )
        if not ok:
            want = " or ".join(getattr(t, "__name__", str(t)) for t in allowed)
            raise ConfigError(f"setting {key} = {value!r} must be {want}")
    return resolve_config(TrainConfig(**settings))


PRECISIONS = ("fp32", "bf16", "auto")


def training_precision(precision: str, device: torch.device, batch_size: int) -> str:
    """The precision training runs in, "fp32" or "bf16", for ``TrainConfig.precision``.

    "auto" is bf16 where it pays: ``device`` has bf16 matrix units (the rollout's test, AMX or
    AVX-512 BF16 on a CPU) and a batch has at least ``BF16_MIN_BATCH`` rows (the rollout's
    threshold too): at smaller batches the casts cost about what the products save (docs/
    training.md, Precision, has the measurements). ConfigError for an unknown value.
    """
    if precision not in PRECISIONS:
        raise ConfigError(f"invalid training settings: precision={precision!r} (fp32, bf16, auto)")
    if precision == "auto":
        pays = bf16_matmul_available(device) and batch_size >= BF16_MIN_BATCH
        return "bf16" if pays else "fp32"
    return precision


def forward(net: PolicyNet, inputs: torch.Tensor, bf16: bool = False) -> torch.Tensor:
    """The network's outputs over whole inputs (teacher forcing), always returned in fp32.

    ``bf16``: the forward pass (and so its backward) in bfloat16 under ``torch.autocast``, on
    bf16 copies of the weights and inputs: CPU autocast leaves ``nn.GRU``/``nn.LSTM`` in fp32,
    so the casts are explicit. They are differentiable, so the gradients land in the fp32
    master weights, and the optimizer state and the loss stay fp32.
    """
    if not bf16:
        return net(inputs)[0]
    low = {name: p.to(torch.bfloat16) for name, p in net.named_parameters()}
    with torch.autocast(inputs.device.type, dtype=torch.bfloat16):
        y, _ = torch.func.functional_call(net, low, (inputs.to(torch.bfloat16),))
    return y.float()


def batch_loss(
    net: PolicyNet,
    batch: Batchable,
    cfg: TrainConfig,
    bf16: bool = False,
    ctx: StepContext | None = None,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Masked mean loss of one batch: (total, pose part, release part, physics part), the
    network's own ``PolicyNet.loss`` (see the module doc for the default) plus, with
    ``cfg.physics_weight`` > 0 and release data in ``batch.throw``, ``physics_weight`` x the
    mean landing miss (m) of its release steps (``physics_loss.release_miss``; else 0).
    ``bf16``: the network's forward pass in bfloat16 (``forward``), the loss in fp32. ``ctx``:
    normalization and step, for a loss that needs them (velocity actions, the physics term)."""
    y = forward(net, batch.inputs, bf16)
    total, pose_l, rel_l = net.loss(y, batch, cfg.huber_delta, cfg.release_weight, ctx)
    if cfg.physics_weight > 0 and batch.throw is not None and ctx is not None:
        phys, _ = release_miss(net, y, batch.throw, ctx)
        return total + cfg.physics_weight * phys, pose_l, rel_l, phys
    return total, pose_l, rel_l, torch.zeros((), device=total.device)


def train(
    dataset: str | os.PathLike[str] | Dataset,
    config: TrainConfig,
    out: str | os.PathLike[str],
    progress: TrainProgress | bool | None = None,
    snapshots: Mapping[int, str | os.PathLike[str]] | None = None,
    on_snapshot: Callable[[TrainResult], None] | None = None,
    overwrite: bool | None = None,
    scorer: PolicyScorer | None = None,
) -> TrainResult:
    """Train ``config.model`` on the dataset's train split and write the run folder ``out``.

    ``scorer(policy, dataset)`` scores the net as it is on the val split, lower is better; it is
    what ``select="target_miss"`` selects by and it is required then (it comes from above this
    package: ``mimic.evaluation.scoring.scorer_for(select)``; ``mimic train`` and ``mimic sweep``
    pass it).

    ``progress(EpochProgress)`` is called before the first epoch and after each one (epoch,
    losses), so that the caller presents the run (``mimic train``: the bar of
    ``mimic.cli.present_policies.training_bar``); training itself prints nothing. A bool (the
    earlier ``progress=False``) means no callback.

    ``out`` receives ``weights.safetensors``, ``run.json``, ``loss.csv`` and ``loss.png``. It is
    built under a temporary name and renamed into place when training finished, so an interrupted
    run never leaves a half-written folder. An existing run folder is replaced (``overwrite``
    None, the sweep's resume) or refused unless ``overwrite`` is True (False: ``mimic train``
    without ``--overwrite``); an existing folder that is not a mimic run (and not empty) is
    always refused.

    ``snapshots`` maps epoch counts N (1 <= N < ``config.epochs``) to run folders written, the
    same way and atomically, at the end of epoch N: the weights after N epochs, run.json with
    ``epochs = N`` and the training time up to then, loss.csv up to then. On CPU such a folder is
    bit for bit the run that ``epochs = N`` would have trained (see the module doc); it gets a
    validation loss at epoch N like that run, so ``out``'s loss.csv has one extra validation
    point per snapshot. ``on_snapshot(result)`` is called after each snapshot folder is written
    (e.g. to evaluate it while training goes on); the time spent writing snapshots and in the
    callback is not training time, and the callback runs on a forked torch RNG so it cannot
    change the training; its exceptions propagate.
    """
    out = Path(out)
    _check_out(out, (dataset.path if isinstance(dataset, Dataset) else Path(dataset),), overwrite)
    cfg = resolve_config(config)
    shots = _check_snapshots(snapshots or {}, cfg.epochs, out)
    ds = dataset if isinstance(dataset, Dataset) else load_dataset(dataset)
    arch = get_architecture(cfg.model)
    data = _prepare(ds, cfg, arch.recurrent)
    prev_threads = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    try:
        # CPU kernels are deterministic for a fixed thread count; the seeded init and shuffling
        # generator make the run reproducible. (torch.use_deterministic_algorithms is not used:
        # on CPU it changes nothing we need and slows GRU training, docs/training.md, Speed.)
        # fork_rng keeps the caller's global CPU RNG state untouched.
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            net = arch.build(data.norm.n_inputs, cfg.hidden, cfg.arch).to(data.device)
        ctx = StepContext(data.norm.torch(data.device), 1.0 / float(ds.rate_hz))
        sel = _Selection(cfg.select if data.val is not None else "last")
        score_fn = _selection_scorer(sel, scorer, ds, cfg, arch.name, data)
        runs = _RunWriter(ds, cfg, arch.name, data, net, sel, cfg.threads or prev_threads)

        def at_snapshot(epoch: int, history: list[dict[str, float]]) -> None:
            hist = [dict(r) for r in history]
            runs.snapshot(shots[epoch], hist, history[-1]["seconds"], epoch, on_snapshot)

        history, seconds = _fit(
            net,
            data.train,
            data.val,
            data.norm,
            cfg,
            data.device,
            progress if callable(progress) else None,
            set(shots),
            at_snapshot,
            bf16=data.precision == "bf16",
            selection=sel,
            score_fn=score_fn,
            ctx=ctx,
        )
        # stopped early: the longer snapshot runs would have stopped at the same epoch
        for epoch in sorted(e for e in shots if e > len(history)):
            runs.snapshot(shots[epoch], [dict(r) for r in history], seconds, epoch, on_snapshot)
        result = runs.write(out, history, seconds, cfg.epochs)
    finally:
        torch.set_num_threads(prev_threads)
    result.snapshots = runs.written
    return result


@dataclass
class _Prepared:
    """The dataset as training reads it: the train and val demonstrations (two steps or more),
    the train sequences, the normalization fitted on them, the device and precision, the
    batchable train and val data (on the device; the physics term's release data attached)
    and what run.json records of the physics term (None without it)."""

    train_demos: list[Any]
    val_demos: list[Any]
    train_seqs: list[np.ndarray]
    norm: Normalization
    device: torch.device
    precision: str
    train: Batchable
    val: Batchable | None
    physics: dict[str, Any] | None


def _prepare(ds: Dataset, cfg: TrainConfig, recurrent: bool) -> _Prepared:
    """The demonstrations, normalization, device, precision and data of a run (DatasetError
    when no training demonstration has two steps)."""
    train_demos = [d for d in ds.kept("train") if len(ds.sequence(d.id)) >= 2]
    val_demos = [d for d in ds.kept("val") if len(ds.sequence(d.id)) >= 2]
    if not train_demos:
        raise DatasetError(f"{ds.path}: no training demonstrations with at least two steps")
    train_seqs = [ds.sequence(d.id) for d in train_demos]
    val_seqs = [ds.sequence(d.id) for d in val_demos]
    norm = Normalization.fit(train_seqs, time_signal=cfg.time_signal, residual=cfg.residual)
    device = pick_device(cfg.device)
    assert cfg.batch_size is not None  # resolve_config filled it in
    precision = training_precision(cfg.precision, device, cfg.batch_size)

    build = padded_sequences if recurrent else transitions
    train_data = build(train_seqs, norm)
    val_data = build(val_seqs, norm) if val_seqs else None
    physics_info = _attach_physics(ds, cfg, recurrent, (train_demos, train_data))
    if val_data is not None:
        _attach_physics(ds, cfg, recurrent, (val_demos, val_data))
    train_data = train_data.to(device)
    val_data = val_data.to(device) if val_data is not None else None
    return _Prepared(
        train_demos,
        val_demos,
        train_seqs,
        norm,
        device,
        precision,
        train_data,
        val_data,
        physics_info,
    )


def _selection_scorer(
    sel: _Selection,
    scorer: PolicyScorer | None,
    ds: Dataset,
    cfg: TrainConfig,
    arch: str,
    data: _Prepared,
) -> Callable[[PolicyNet], float] | None:
    """The score of the net as it is that ``select = "target_miss"`` selects by (None for the
    other selections); ConfigError when it is selected by but no ``scorer`` was given."""
    if sel.select != "target_miss":
        return None
    if scorer is None:
        raise ConfigError(
            "select = target_miss needs a validation scorer: pass "
            "train(..., scorer=mimic.evaluation.scoring.scorer_for('target_miss'))"
        )
    info0 = _run_info(ds, cfg, arch, data.norm, data.train_demos, data.val_demos,
                      data.train_seqs, data.device)  # fmt: skip
    return _net_scorer(ds, info0, data.norm, data.device, scorer)


@dataclass
class _RunWriter:
    """Writes the run folders of one training run (the run's own and its snapshots', kept in
    ``written`` by epoch count) from what every run.json records."""

    ds: Dataset
    cfg: TrainConfig
    arch: str
    data: _Prepared
    net: PolicyNet
    sel: _Selection
    threads: int
    written: dict[int, TrainResult] = field(default_factory=dict)

    def write(
        self, run_out: Path, history: list[dict[str, float]], seconds: float, epochs: int
    ) -> TrainResult:
        """Write the run folder of the first ``len(history)`` epochs of an ``epochs``-epoch
        run (the net as it is now, or the selected earlier weights)."""
        info = self._info(run_out, epochs)
        final_train = history[-1]["train_loss"]
        final_val = None if math.isnan(history[-1]["val_loss"]) else history[-1]["val_loss"]
        best_epoch, best_score, state = self.sel.choose(history)
        info["training"] = {
            "seconds": seconds,
            "seconds_per_epoch": seconds / len(history),
            "epochs": len(history),
            "stopped_early": len(history) < epochs,
            "final_train_loss": final_train,
            "final_val_loss": final_val,
            "selected_by": self.sel.select,
            "best_epoch": best_epoch,
            "best_score": best_score,
            "device": str(self.data.device),
            "precision": self.data.precision,
            "threads": self.threads,
            "physics": _physics_record(self.data.physics, history),
            "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        }
        with _weights_of(self.net, state):
            _write_run(run_out, self.net, info, history)
        return TrainResult(
            run_dir=run_out,
            train_seconds=seconds,
            final_train_loss=final_train,
            final_val_loss=final_val,
            history=history,
            epochs=len(history),
            best_epoch=best_epoch,
            best_score=best_score,
        )

    def _info(self, run_out: Path, epochs: int) -> RunInfo:
        """run.json without the training figures, for a run of ``epochs`` epochs at ``run_out``."""
        d = self.data
        run_cfg = self.cfg.model_copy(update={"epochs": epochs})
        info = _run_info(self.ds, run_cfg, self.arch, d.norm, d.train_demos, d.val_demos,
                         d.train_seqs, d.device)  # fmt: skip
        # where the dataset is, absolute and from the run folder (either finds it from
        # any working folder; mimic.dataset.run_dataset_path resolves older run.json too)
        info["dataset_path"] = str(Path(self.ds.path).resolve())
        info["dataset_path_from_run"] = os.path.relpath(
            Path(self.ds.path).resolve(), Path(run_out).resolve()
        )
        return info

    def snapshot(
        self,
        run_out: Path,
        history: list[dict[str, float]],
        seconds: float,
        epoch: int,
        on_snapshot: Callable[[TrainResult], None] | None,
    ) -> None:
        """Write the snapshot run of ``epoch`` epochs and hand it to ``on_snapshot`` (on a
        forked torch RNG, so the callback cannot change the training)."""
        res = self.write(run_out, history, seconds, epoch)
        self.written[epoch] = res
        if on_snapshot is not None:
            with torch.random.fork_rng(devices=[]):
                on_snapshot(res)


def _check_snapshots(
    snapshots: Mapping[int, str | os.PathLike[str]], epochs: int, out: Path
) -> dict[int, Path]:
    """Validated snapshot epochs -> folders (ConfigError for a bad epoch or a clashing folder)."""
    shots: dict[int, Path] = {}
    seen = {out.resolve()}
    for epoch, folder in sorted(snapshots.items()):
        if isinstance(epoch, bool) or not isinstance(epoch, int) or not 1 <= epoch < epochs:
            raise ConfigError(
                f"snapshot epoch {epoch!r} must be an integer from 1 to {epochs - 1} "
                f"(the run trains {epochs} epochs)"
            )
        path = Path(folder)
        if path.resolve() in seen:
            raise ConfigError(f"{path}: snapshot folder is the run folder or another snapshot's")
        seen.add(path.resolve())
        _check_out(path)
        shots[epoch] = path
    return shots


class _Selection:
    """The best weights among the regular validation epochs (multiples of ``val_every``).

    Only those epochs are candidates while training, so the first N epochs of a longer run
    select as an N-epoch run does (an extra validation at a snapshot epoch is no candidate for
    the longer run); at the end the run's own last epoch is a candidate too (``choose``).
    """

    def __init__(self, select: str) -> None:
        self.select = select
        self.epoch = 0
        self.score = math.inf
        self.state: dict[str, torch.Tensor] | None = None

    @property
    def column(self) -> str:
        return "val_target_miss" if self.select == "target_miss" else "val_loss"

    def offer(self, epoch: int, score: float, net: PolicyNet) -> None:
        if self.select != "last" and math.isfinite(score) and score < self.score:
            self.epoch, self.score = epoch, score
            self.state = {k: v.detach().clone() for k, v in net.state_dict().items()}

    def choose(
        self, history: list[dict[str, float]]
    ) -> tuple[int, float | None, dict[str, torch.Tensor] | None]:
        """(epoch, its score, its weights or None for the net as it is) for a run ending at
        the last row of ``history``."""
        last = len(history)
        score = float(history[-1].get(self.column, math.nan))
        finite = math.isfinite(score)
        if self.select == "last" or self.state is None or (finite and score <= self.score):
            return last, (score if finite else None), None
        return self.epoch, self.score, self.state


@contextlib.contextmanager
def _weights_of(net: PolicyNet, state: dict[str, torch.Tensor] | None) -> Iterator[None]:
    """``net`` with the weights ``state`` inside the block (None: unchanged), restored after
    bit for bit (the optimizer keeps its parameters: load_state_dict copies in place)."""
    if state is None:
        yield
        return
    current = {k: v.detach().clone() for k, v in net.state_dict().items()}
    net.load_state_dict(state)
    try:
        yield
    finally:
        net.load_state_dict(current)


def _net_scorer(
    ds: Dataset,
    info: RunInfo,
    norm: Normalization,
    device: torch.device,
    scorer: PolicyScorer,
) -> Callable[[PolicyNet], float]:
    """``scorer`` of the net as it is, as a loaded policy (a copy: scoring cannot change the
    weights, and it runs on a forked RNG, so it cannot change the training either)."""

    def score(net: PolicyNet) -> float:
        with torch.random.fork_rng(devices=[]):
            return float(scorer(Policy(copy.deepcopy(net), info, norm, device), ds))

    return score


def _fit(
    net: PolicyNet,
    train_data: Batchable,
    val_data: Batchable | None,
    norm: Normalization,
    cfg: TrainConfig,
    device: torch.device,
    progress: TrainProgress | None,
    snapshot_epochs: set[int] | None = None,
    at_snapshot: Callable[[int, list[dict[str, float]]], None] | None = None,
    bf16: bool = False,
    selection: _Selection | None = None,
    score_fn: Callable[[PolicyNet], float] | None = None,
    ctx: StepContext | None = None,
) -> tuple[list[dict[str, float]], float]:
    """The epoch loop; returns the per-epoch history and the training seconds.

    ``selection`` is offered the score of every regular validation epoch (a multiple of
    ``val_every``; ``score_fn(net)`` for target_miss, else the validation loss); with
    ``cfg.patience`` the loop stops at a regular validation epoch ``patience`` or more epochs
    after the selection's best.

    ``bf16``: forward passes in bfloat16 (``batch_loss``); the validation losses stay fp32, so
    they measure the saved (fp32) weights whatever the training precision.

    At the end of each epoch of ``snapshot_epochs`` a validation loss is computed (as at the last
    epoch) and ``at_snapshot(epoch, history)`` is called; its time is left out of the seconds.
    """
    snapshot_epochs = snapshot_epochs or set()

    assert cfg.lr is not None and cfg.batch_size is not None
    # fused Adam: one kernel over all parameters (the optimizer is a sizeable share of an MLP
    # epoch; bench_policies.py profiles it)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, fused=device.type in ("cpu", "cuda"))
    gens = _Generators(
        torch.Generator().manual_seed(cfg.seed),
        torch.Generator(device=device).manual_seed(cfg.seed + 1),
    )
    history: list[dict[str, float]] = []
    val_loss = float("nan")
    start = time.perf_counter()
    paused = 0.0  # seconds spent in at_snapshot (not training)
    if progress:
        progress(EpochProgress(0, cfg.epochs, cfg.model, math.nan, math.nan))
    for epoch in range(1, cfg.epochs + 1):
        losses = _train_epoch(net, train_data, opt, gens, norm, cfg, bf16, ctx)
        _check_finite(losses[0], epoch, cfg)
        row = _epoch_row(epoch, losses, cfg, score_fn is not None)
        last = epoch == cfg.epochs or epoch in snapshot_epochs
        regular = epoch % cfg.val_every == 0
        stop = False
        if val_data is not None and (regular or last):
            val_loss, scoring = _validate(net, val_data, cfg, ctx, row, score_fn)
            paused += scoring  # scoring is not training
            if selection is not None and regular:
                selection.offer(epoch, row[selection.column], net)
                stop = bool(cfg.patience) and epoch - selection.epoch >= (cfg.patience or 0)
        row["seconds"] = time.perf_counter() - start - paused
        history.append(row)
        if at_snapshot is not None and epoch in snapshot_epochs:
            t_pause = time.perf_counter()
            at_snapshot(epoch, history)
            paused += time.perf_counter() - t_pause
        if progress:
            progress(EpochProgress(epoch, cfg.epochs, cfg.model, losses[0], val_loss))
        if stop:
            break
    return history, time.perf_counter() - start - paused


@dataclass
class _Generators:
    """The seeded generators of a run: the shuffling (CPU) and the input noise (device)."""

    shuffle: torch.Generator
    noise: torch.Generator


def _train_epoch(
    net: PolicyNet,
    data: Batchable,
    opt: torch.optim.Optimizer,
    gens: _Generators,
    norm: Normalization,
    cfg: TrainConfig,
    bf16: bool,
    ctx: StepContext | None,
) -> tuple[float, float, float, float]:
    """One pass over ``data`` in shuffled batches, an optimizer step each; returns the
    epoch's mean losses (total, pose, release per step; physics per release step)."""
    assert cfg.batch_size is not None
    net.train()
    n = len(data)
    perm = torch.randperm(n, generator=gens.shuffle).to(data.inputs.device)
    sums = torch.zeros(4, device=data.inputs.device)
    weight = weight_phys = 0.0
    for i in range(0, n, cfg.batch_size):
        batch = data.take(perm[i : i + cfg.batch_size])
        if cfg.input_noise > 0:
            batch = perturb_pose(batch, norm, cfg.input_noise, gens.noise)
        total, pose_l, rel_l, phys_l = batch_loss(net, batch, cfg, bf16, ctx)
        opt.zero_grad(set_to_none=True)
        total.backward()
        if cfg.grad_clip:
            torch.nn.utils.clip_grad_norm_(net.parameters(), cfg.grad_clip)
        opt.step()
        w = float(batch.mask.sum())
        w_phys = _release_rows(batch)
        sums += torch.stack([total * w, pose_l * w, rel_l * w, phys_l * w_phys]).detach()
        weight += w
        weight_phys += w_phys
    train_l, train_pose, train_rel = (sums[:3] / weight).tolist()
    return train_l, train_pose, train_rel, float(sums[3]) / max(weight_phys, 1.0)


def _check_finite(train_loss: float, epoch: int, cfg: TrainConfig) -> None:
    """ConfigError when the training loss is no longer finite (the run diverged)."""
    if not math.isfinite(train_loss):
        raise ConfigError(
            f"training diverged: loss {train_loss} at epoch {epoch} "
            f"({cfg.model}, lr={cfg.lr:g}); try a lower --lr"
        )


def _epoch_row(
    epoch: int, losses: tuple[float, float, float, float], cfg: TrainConfig, scored: bool
) -> dict[str, float]:
    """loss.csv's row of an epoch, its validation columns NaN until ``_validate`` fills them."""
    train_l, train_pose, train_rel, train_phys = losses
    row = {
        "epoch": epoch,
        "train_loss": train_l,
        "train_pose_loss": train_pose,
        "train_release_loss": train_rel,
        "val_loss": float("nan"),
        "val_pose_loss": float("nan"),
        "val_release_loss": float("nan"),
    }
    if cfg.physics_weight > 0:  # m: the mean landing miss of the release steps
        row["train_physics_loss"] = train_phys
        row["val_physics_loss"] = float("nan")
    if scored:
        row["val_target_miss"] = float("nan")
    return row


def _validate(
    net: PolicyNet,
    val_data: Batchable,
    cfg: TrainConfig,
    ctx: StepContext | None,
    row: dict[str, float],
    score_fn: Callable[[PolicyNet], float] | None,
) -> tuple[float, float]:
    """Fill ``row``'s validation losses (and target miss with ``score_fn``); returns the
    validation loss and the seconds spent scoring."""
    v = evaluate_loss(net, val_data, cfg, ctx=ctx)
    row["val_loss"], row["val_pose_loss"], row["val_release_loss"] = v[:3]
    if cfg.physics_weight > 0:
        row["val_physics_loss"] = v[3]
    if score_fn is None:
        return v[0], 0.0
    t_score = time.perf_counter()
    row["val_target_miss"] = score_fn(net)
    return v[0], time.perf_counter() - t_score


@torch.no_grad()
def evaluate_loss(
    net: PolicyNet,
    data: Batchable,
    cfg: TrainConfig,
    chunk: int = 4096,
    ctx: StepContext | None = None,
) -> tuple[float, float, float, float]:
    """Teacher-forced loss (total, pose, release, physics) over all of ``data``, in chunks."""
    net.eval()
    sums = np.zeros(4)
    weight = weight_phys = 0.0
    for i in range(0, len(data), chunk):
        batch = data.take(torch.arange(i, min(i + chunk, len(data)), device=data.inputs.device))
        parts = batch_loss(net, batch, cfg, ctx=ctx)
        w, w_phys = float(batch.mask.sum()), _release_rows(batch)
        sums += np.array([float(p) for p in parts]) * np.array([w, w, w, w_phys])
        weight += w
        weight_phys += w_phys
    net.train()
    total, pose, rel = (sums[:3] / max(weight, 1.0)).tolist()
    return total, pose, rel, float(sums[3]) / max(weight_phys, 1.0)


def _release_rows(batch: Batchable) -> float:
    """How many release steps the batch's physics term averages over (0 without the term)."""
    return 0.0 if batch.throw is None else float(batch.throw.valid.sum())


def _run_info(
    ds: Dataset,
    cfg: TrainConfig,
    arch: str,
    norm: Normalization,
    train_demos: list[Any],
    val_demos: list[Any],
    train_seqs: list[np.ndarray],
    device: torch.device,
) -> RunInfo:
    """The run.json content except the training figures."""
    starts = np.array([s[0, QUAT] for s in train_seqs])
    targets = np.array([s[0, TARGET] for s in train_seqs])
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "mimic_version": __version__,
        "torch_version": torch.__version__,
        "architecture": arch,
        "hyperparameters": cfg.model_dump(),
        "inputs": list(FEATURES),
        "outputs": list(OUTPUTS),
        "normalization": norm.to_dict(),
        "dataset_id": ds.dataset_id,
        "dataset_path": str(ds.path),
        "rate_hz": ds.rate_hz,
        "train_demos": [d.id for d in train_demos],
        "val_demos": [d.id for d in val_demos],
        "rollout_defaults": {
            "start_orientation": mean_quaternion(starts).tolist(),
            "steps": int(max(len(s) for s in train_seqs) - 1),
            "target_min": targets.min(axis=0).tolist(),
            "target_max": targets.max(axis=0).tolist(),
        },
        "device": str(device),
    }


def _attach_physics(
    ds: Dataset, cfg: TrainConfig, recurrent: bool, demos_data: tuple[list[Any], Batchable]
) -> dict[str, Any] | None:
    """With ``cfg.physics_weight`` > 0, give ``data`` the release data of the physics loss
    (``physics_loss.throw_targets``; the session's drag, object offset and gravity of
    ``mimic.throw_physics``) and return what run.json records of it; else None."""
    if cfg.physics_weight <= 0:
        return None
    demos, data = demos_data
    phys = throw_physics(ds)
    seqs = [ds.sequence(d.id) for d in demos]
    planes = [plane_height(ds, d) for d in demos]
    data.throw = throw_targets(seqs, planes, phys, per_transition=not recurrent)
    off = None if phys.object_offset is None else [float(v) for v in phys.object_offset]
    return {
        "weight": cfg.physics_weight,
        "drag_k": phys.drag_k,
        "object_offset": off,
        "gravity": phys.gravity,
        "source": phys.source,
        "release_demos": int(data.throw.valid.sum()),
        "demos": len(demos),
    }


def _physics_record(
    info: dict[str, Any] | None, history: list[dict[str, float]]
) -> dict[str, Any] | None:
    """run.json ``training.physics``: the physics term's settings and its last losses (m)."""
    if info is None:
        return None
    last = history[-1]
    val = last.get("val_physics_loss", math.nan)
    return {
        **info,
        "final_train_miss_m": last.get("train_physics_loss"),
        "final_val_miss_m": None if math.isnan(val) else val,
    }


def mean_quaternion(quats: np.ndarray) -> np.ndarray:
    """Average rotation of quaternions [N, 4] (x, y, z, w), signed like most of the inputs."""
    q = Rotation.from_quat(quats).mean().as_quat()
    if np.sum(quats @ q < 0) > len(quats) / 2:
        q = -q
    return q


def _check_out(out: Path, inputs: tuple[Path, ...] = (), overwrite: bool | None = None) -> None:
    """A run folder replaces only a run folder (one with run.json), never an input; with
    ``overwrite`` False, not even a run folder (``mimic train --overwrite``)."""
    check_output_dir(
        out,
        own=lambda p: (p / RUN_JSON).is_file(),
        kind="a mimic run",
        overwrite=overwrite,
        inputs=inputs,
        error=ConfigError,
    )


def _write_run(out: Path, net: PolicyNet, info: RunInfo, history: list[dict]) -> None:
    """Write the run folder under a temporary name, then rename it into place."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_dir(out) as tmp:
        save_checkpoint(tmp, net, info)
        _write_loss_csv(tmp / "loss.csv", history)
        _plot_loss(tmp / "loss.png", history, info)


def _write_loss_csv(path: Path, history: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(history[0]))
        writer.writeheader()
        for row in history:
            writer.writerow(
                {k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
            )


def _plot_loss(path: Path, history: list[dict], info: RunInfo) -> None:
    """Training and validation loss curves (log scale), without touching pyplot's global state."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    epochs = np.array([r["epoch"] for r in history])
    fig = Figure(figsize=(7, 4), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for key, label, style in (
        ("train_loss", "train", "-"),
        ("train_pose_loss", "train pose (Huber)", ":"),
        ("train_release_loss", "train release (BCE)", ":"),
        ("val_loss", "validation", "o-"),
    ):
        y = np.array([r[key] for r in history], dtype=float)
        ok = np.isfinite(y) & (y > 0)
        if ok.any():
            ax.plot(epochs[ok], y[ok], style, label=label, markersize=3)
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss")
    hp = info["hyperparameters"]
    ax.set_title(f"{info['architecture']} hidden={hp['hidden']} lr={hp['lr']:g} seed={hp['seed']}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
