"""The physics-consistent loss term (TrainConfig.physics_weight): the release state a policy
predicts is flown to the target plane and its miss penalized, on a simulated compact session."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch

from mimic.dataset import load_dataset
from mimic.errors import ConfigError
from mimic.features import POS, QUAT, TARGET, G
from mimic.flight import fly_to_plane
from mimic.policies import TrainConfig, load, train
from mimic.policies.data import padded_sequences, perturb_pose, transitions
from mimic.policies.normalization import Normalization
from mimic.policies.physics_loss import release_miss, throw_targets
from mimic.policies.registry import StepContext, get_architecture
from mimic.policies.training import batch_loss, resolve_config
from mimic.throw_physics import plane_height, throw_physics

torch.set_num_threads(1)


def _setup(ds_path, model: str):
    """(net, data with release data, ctx, sequences, planes, physics) of the train split."""
    ds = load_dataset(ds_path)
    demos = ds.kept("train")
    seqs = [ds.sequence(d.id) for d in demos]
    planes = [plane_height(ds, d) for d in demos]
    phys = throw_physics(ds)
    arch = get_architecture(model)
    norm = Normalization.fit(seqs, time_signal=True, residual=True)
    data = (padded_sequences if arch.recurrent else transitions)(seqs, norm)
    data.throw = throw_targets(seqs, planes, phys, per_transition=not arch.recurrent)
    torch.manual_seed(0)
    net = arch.build(norm.n_inputs, 16)
    ctx = StepContext(norm.torch(), 1.0 / float(ds.rate_hz))
    return net, data, ctx, seqs, planes, phys


def _reference_miss(nxt: np.ndarray, base: np.ndarray, plane, phys, dt: float) -> np.ndarray:
    """The horizontal misses by mimic.flight's integrator (RK4, Hermite crossing, in NumPy) of
    the release states the module doc defines, from feature rows before and at the release."""
    from scipy.spatial.transform import Rotation

    off = np.zeros(3) if phys.object_offset is None else np.asarray(phys.object_offset)
    b0 = base[:, POS] + Rotation.from_quat(base[:, QUAT]).apply(off)
    b1 = nxt[:, POS] + Rotation.from_quat(nxt[:, QUAT]).apply(off)
    state = np.hstack([0.5 * (b0 + b1), (b1 - b0) / dt])
    land, _ = fly_to_plane(state, np.full(len(state), phys.drag_k), plane, gravity=phys.gravity)
    return np.linalg.norm(land[:, :2] - base[:, TARGET][:, :2], axis=1)


@pytest.mark.parametrize("model", ["gru", "mlp"])
def test_the_term_is_the_landing_miss_and_has_a_gradient(throw_session, model) -> None:
    """The term equals the mean miss of the same release states flown by mimic.flight (1 mm),
    and its gradient reaches the network's weights."""
    net, data, ctx, seqs, planes, phys = _setup(throw_session, model)
    y, _ = net(data.inputs)
    miss, n = release_miss(net, y, data.throw, ctx)
    assert n == len(seqs) and float(miss.detach()) > 0.01  # an untrained net misses by centimetres
    rows = torch.nonzero(data.throw.valid).flatten()
    y_r = y[rows] if y.dim() == 2 else y[rows, data.throw.step[rows]]
    with torch.no_grad():
        nxt = net.next_features(data.throw.base[rows], y_r, ctx).double().numpy()
    base = data.throw.base[rows].double().numpy()
    ref = _reference_miss(nxt, base, data.throw.plane[rows].numpy(), phys, ctx.dt)
    assert float(miss.detach()) == pytest.approx(ref.mean(), abs=1e-3)
    # the release rows are the demos' own: step r-1 before the first g > 0.5
    for seq, b in zip(seqs, base, strict=True):
        r = int(np.flatnonzero(seq[:, G] > 0.5)[0])
        np.testing.assert_allclose(b[POS], seq[r - 1, POS], atol=1e-6)
    miss.backward()
    grads = [p.grad for p in net.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert sum(float(g.abs().sum()) for g in grads) > 0


def test_the_term_is_off_by_default_and_weighs_in_when_on(throw_session) -> None:
    net, data, ctx, *_ = _setup(throw_session, "gru")
    with torch.no_grad():
        off = batch_loss(net, data, resolve_config(TrainConfig()), ctx=ctx)
        on = batch_loss(net, data, resolve_config(TrainConfig(physics_weight=2.0)), ctx=ctx)
    assert float(off[3]) == 0.0 and float(on[3]) > 0
    assert float(on[0]) == pytest.approx(float(off[0]) + 2.0 * float(on[3]), rel=1e-5)
    with pytest.raises(ConfigError, match="physics_weight"):
        resolve_config(TrainConfig(physics_weight=-1.0))


def test_input_noise_leaves_the_release_inputs_clean(throw_session) -> None:
    """The term's one-step velocity would carry the noise / dt: its inputs stay clean; every
    other input is perturbed as before (the same random numbers)."""
    _, data, _, seqs, *_ = _setup(throw_session, "gru")
    norm = Normalization.fit(seqs, time_signal=True, residual=True)
    bare = padded_sequences(seqs, norm)
    noisy = perturb_pose(data, norm, 0.05, torch.Generator().manual_seed(3))
    noisy_bare = perturb_pose(bare, norm, 0.05, torch.Generator().manual_seed(3))
    clean = data.throw.input_mask(data.mask.shape).bool()
    assert int(clean.sum()) == len(seqs)
    assert torch.equal(noisy.inputs[clean], data.inputs[clean])
    assert torch.equal(noisy.inputs[~clean], noisy_bare.inputs[~clean])


def test_training_with_the_term_aims_and_records_it(throw_session, tmp_path) -> None:
    """Same seed with and without the term: with it, run.json records the term and its physics
    and the release states it trains on land nearer their targets."""
    common = dict(model="gru", hidden=48, epochs=40, seed=0, val_every=10)
    plain = train(throw_session, TrainConfig(**common), tmp_path / "plain", progress=False)
    aimed = train(
        throw_session, TrainConfig(**common, physics_weight=1.0), tmp_path / "aimed", progress=False
    )
    run = json.loads((aimed.run_dir / "run.json").read_text())
    assert run["hyperparameters"]["physics_weight"] == 1.0
    phys = run["training"]["physics"]
    ds = load_dataset(throw_session)
    assert phys["drag_k"] == pytest.approx(throw_physics(ds).drag_k)
    assert phys["release_demos"] == phys["demos"] == len(ds.kept("train"))
    assert 0 < phys["final_train_miss_m"] < 1.0
    with (aimed.run_dir / "loss.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert {"train_physics_loss", "val_physics_loss"} <= set(rows[0])
    assert json.loads((plain.run_dir / "run.json").read_text())["training"]["physics"] is None
    with (plain.run_dir / "loss.csv").open() as fh:
        assert "train_physics_loss" not in next(csv.reader(fh))

    def train_miss(run_dir) -> float:
        """The term over the train split of the shipped weights."""
        policy = load(run_dir)
        seqs = [ds.sequence(d.id) for d in ds.kept("train")]
        data = padded_sequences(seqs, policy.normalization)
        planes = [plane_height(ds, d) for d in ds.kept("train")]
        throw = throw_targets(seqs, planes, throw_physics(ds), per_transition=False)
        ctx = StepContext(policy.normalization.torch(), policy.dt)
        with torch.no_grad():
            y, _ = policy.net(data.inputs)
            return float(release_miss(policy.net, y, throw, ctx)[0])

    assert train_miss(aimed.run_dir) < 0.5 * train_miss(plain.run_dir)
