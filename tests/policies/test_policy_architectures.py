"""Architectures through the registry's door: a class owns its settings (run.json
hyperparameters.arch), its loss and its one-step sampling; the causal Transformer and velocity
actions; an architecture registered from this test module."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from pydantic import Field

from mimic.config import StrictModel
from mimic.errors import CheckpointError, ConfigError
from mimic.features import QUAT
from mimic.policies import ARCHITECTURES, TrainConfig, load, train
from mimic.policies.data import padded_sequences
from mimic.policies.registry import PolicyNet, StepContext, masked_total, register
from mimic.policies.training import config_from_settings
from tests.helpers.policies import make_dataset

torch.set_num_threads(1)

SMALL = dict(hidden=16, epochs=12, batch_size=3, lr=5e-3, seed=2, val_every=4, input_noise=0.0)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("arch") / "ds", n_demos=8, lengths=(20, 30))


def _targets(policy) -> np.ndarray:
    return policy.initial_features(np.array([[2.0, 0.1, -0.5], [1.7, -0.4, -0.5]]))


def _check_rollout(policy, steps: int = 25) -> np.ndarray:
    traj = policy.rollout(_targets(policy), steps)
    assert traj.shape == (2, steps + 1, 12) and np.isfinite(traj).all()
    np.testing.assert_allclose(np.linalg.norm(traj[:, :, QUAT], axis=-1), 1.0, atol=1e-5)
    assert ((traj[:, :, 8] >= 0) & (traj[:, :, 8] <= 1)).all()
    return traj


def test_transformer_trains_rolls_out_and_stores_its_settings(dataset, tmp_path) -> None:
    cfg = TrainConfig(model="transformer", arch={"layers": 1, "heads": 2}, **SMALL)
    res = train(dataset, cfg, tmp_path / "tf", progress=False)
    assert res.history[-1]["train_loss"] < 0.6 * res.history[0]["train_loss"]
    info = json.loads((res.run_dir / "run.json").read_text())
    assert info["architecture"] == "transformer"
    assert info["hyperparameters"]["arch"] == {
        "layers": 1,
        "heads": 2,
        "ff_factor": 2,
        "context": 1024,
    }
    policy = load(res.run_dir)
    assert len(policy.net.encoder.layers) == 1 and policy.net.config.heads == 2
    traj = _check_rollout(policy)
    # the carried history gives what re-running the whole history at every step gives
    np.testing.assert_allclose(traj, policy.rollout_full_history(_targets(policy), 25), atol=1e-4)
    with pytest.raises(ConfigError, match="heads"):
        train(dataset, TrainConfig(model="transformer", arch={"heads": 3}, **SMALL), tmp_path / "x")
    with pytest.raises(ConfigError, match="layer"):
        bad = TrainConfig(model="transformer", arch={"layer": 2}, **SMALL)  # a typo of layers
        train(dataset, bad, tmp_path / "y")


def test_transformer_attends_only_to_the_past() -> None:
    net = ARCHITECTURES["transformer"].build(12, 16, {"layers": 2, "heads": 4}).eval()
    x = torch.randn(2, 10, 12)
    y0, _ = net(x)
    x2 = x.clone()
    x2[:, 6:] += 1.0  # change the future of step 5
    y1, _ = net(x2)
    torch.testing.assert_close(y0[:, :6], y1[:, :6])
    assert not torch.allclose(y0[:, 6:], y1[:, 6:])


def test_velocity_actions_integrate_the_demonstrations_exactly(dataset) -> None:
    """The demonstration's own velocities, fed back as outputs, reproduce its next poses."""
    arch = ARCHITECTURES["gru-velocity"]
    net = arch.build(12, 8, {"linear_scale": 2.0, "angular_scale": 3.0})
    from mimic.policies.normalization import Normalization

    seqs = dataset.sequences("train")
    norm = Normalization.fit(seqs)
    batch = padded_sequences(seqs, norm)
    ctx = StepContext(norm.torch(), 0.01)
    target = net.velocity_targets(batch, ctx)  # [B, T, 6]
    for i, s in enumerate(seqs):
        n = len(s) - 1
        y = torch.zeros(n, 8)
        y[:, :6] = target[i, :n]
        nxt = net.next_features(torch.tensor(s[:-1], dtype=torch.float32), y, ctx).numpy()
        np.testing.assert_allclose(nxt[:, 1:4], s[1:, 1:4], atol=2e-5)
        dots = np.abs(np.sum(nxt[:, QUAT] * s[1:, QUAT], axis=1))
        assert dots.min() > 1 - 1e-6
    # the linear outputs are velocities in units of linear_scale (m/s)
    v = (seqs[0][1:, 1:4] - seqs[0][:-1, 1:4]) / 0.01
    np.testing.assert_allclose(target[0, : len(v), :3].numpy() * 2.0, v, rtol=1e-3, atol=1e-4)


def test_velocity_gru_trains_and_rolls_out(dataset, tmp_path) -> None:
    cfg = TrainConfig(model="gru-velocity", **SMALL)
    res = train(dataset, cfg, tmp_path / "v", progress=False)
    assert res.history[-1]["train_loss"] < 0.6 * res.history[0]["train_loss"]
    policy = load(res.run_dir)
    assert policy._numpy_kernel() is None  # the GRU kernel would decode poses, not velocities
    traj = _check_rollout(policy)
    np.testing.assert_allclose(traj, policy.rollout(_targets(policy), 25, engine="torch"))
    info = json.loads((res.run_dir / "run.json").read_text())
    assert info["hyperparameters"]["arch"] == {"linear_scale": 1.0, "angular_scale": 5.0}


class ScaledSettings(StrictModel):
    """Settings of the test architecture."""

    pose_weight: float = Field(1.0, gt=0, description="Weight of the pose term.")


class ScaledLinear(PolicyNet):
    """A linear layer with its own loss (a weighted MSE) and settings."""

    Config = ScaledSettings
    calls = 0

    def __init__(self, n_inputs: int, hidden: int, config: StrictModel | None = None) -> None:
        super().__init__(n_inputs, hidden, config)
        self.lin = torch.nn.Linear(n_inputs, 8)

    def forward(self, x, state=None):
        return self.lin(x), None

    def loss(self, y, batch, huber_delta, release_weight, ctx=None):
        type(self).calls += 1
        pose = F.mse_loss(y[..., :7], batch.pose, reduction="none").mean(-1)
        return masked_total(self.config.pose_weight * pose, y, batch, release_weight)


def test_an_architecture_registered_from_a_test_module(dataset, tmp_path) -> None:
    register("test-scaled", default_lr=1e-2, default_batch_size=16)(ScaledLinear)
    try:
        cfg = TrainConfig(model="test-scaled", hidden=4, epochs=4, arch={"pose_weight": 0.5})
        res = train(dataset, cfg, tmp_path / "s", progress=False)
        assert ScaledLinear.calls > 4  # its own loss trained it
        assert res.history[-1]["train_loss"] < res.history[0]["train_loss"]
        info = json.loads((res.run_dir / "run.json").read_text())
        assert info["hyperparameters"]["arch"] == {"pose_weight": 0.5}
        policy = load(res.run_dir)
        assert policy.net.config.pose_weight == 0.5
        _check_rollout(policy)
        with pytest.raises(ConfigError, match="pose_weight"):
            train(
                dataset,
                TrainConfig(model="test-scaled", arch={"pose_weight": -1}),
                tmp_path / "bad",
                progress=False,
            )
        # a run.json whose architecture settings are invalid is a CheckpointError
        run_json = res.run_dir / "run.json"
        info["hyperparameters"]["arch"] = {"pose_weight": "heavy"}
        run_json.write_text(json.dumps(info))
        with pytest.raises(CheckpointError, match="pose_weight"):
            load(res.run_dir)
    finally:
        ARCHITECTURES.pop("test-scaled", None)


def test_sweep_settings_name_architecture_settings(tmp_path) -> None:
    from mimic.evaluation.spec import expand, load_spec

    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[datasets.d]\npath = "ds"\n[[groups]]\nsettings = { model = "transformer" }\n'
        'grid = { "arch.layers" = [1, 2] }\n'
    )
    runs = expand(load_spec(spec))
    assert [r.settings["arch.layers"] for r in runs] == [1, 2]
    assert runs[0].run_id != runs[1].run_id
    cfg = config_from_settings({"model": "transformer", "hidden": 8, "arch.layers": 3})
    assert cfg.arch["layers"] == 3 and cfg.arch["heads"] == 4
    with pytest.raises(ConfigError, match="layers"):
        config_from_settings({"model": "transformer", "arch.layers": 0})


def test_cli_trains_a_transformer_with_its_settings(dataset, tmp_path) -> None:
    from typer.testing import CliRunner

    from mimic.cli import app

    out = tmp_path / "run"
    args = ["train", str(dataset.path), "--model", "transformer", "--hidden", "8", "--epochs", "2"]
    res = CliRunner().invoke(
        app, [*args, "--arch", "layers=1", "--arch", "heads=2", "--out", str(out)]
    )
    assert res.exit_code == 0, res.output
    assert "ships epoch 2" in " ".join(res.output.split())
    arch = json.loads((out / "run.json").read_text())["hyperparameters"]["arch"]
    assert arch["layers"] == 1 and arch["heads"] == 2
    res = CliRunner().invoke(app, [*args, "--arch", "layers", "--out", str(tmp_path / "r2")])
    assert res.exit_code != 0 and "KEY=VALUE" in res.output


def test_a_sweep_trains_architecture_settings(dataset, tmp_path) -> None:
    """``"arch.KEY"`` settings reach training, and the results table has arch.KEY columns."""
    from mimic.evaluation.sweep import load_table, run_sweep

    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'[datasets.d]\npath = "{dataset.path}"\n[[groups]]\n'
        'settings = { model = "transformer", hidden = 8, epochs = 1, "arch.heads" = 2 }\n'
        'grid = { "arch.layers" = [1, 2] }\n'
        '[[groups]]\nsettings = { model = "mlp", hidden = 4, epochs = 1 }\n'
    )
    summary = run_sweep(spec, tmp_path / "out", workers=1, progress=False)
    assert summary.n_failed == 0, summary.failures
    table = load_table(tmp_path / "out")
    tf = table[table["model"] == "transformer"].sort_values("arch.layers")
    assert tf["arch.layers"].tolist() == [1, 2] and (tf["arch.heads"] == 2).all()
    assert (tf["arch.context"] == 1024).all()  # the defaults, from run.json
    assert table[table["model"] == "mlp"]["arch.layers"].isna().all()


def test_the_differentiable_flight_agrees_with_the_flight_module() -> None:
    """torch landing points within 1 mm of mimic.flight.fly_to_plane, with gradients."""
    from mimic.flight import fly_to_plane
    from mimic.policies.flight_torch import land_on_plane

    rng = np.random.default_rng(4)
    p0 = rng.uniform([-0.2, -0.2, 0.2], [0.2, 0.2, 0.6], (16, 3))
    v0 = rng.uniform([1.0, -1.0, 0.5], [5.0, 1.0, 4.0], (16, 3))
    k = rng.uniform(0.0, 0.6, 16)
    plane = -rng.uniform(0.5, 1.2, 16)
    ref, _ = fly_to_plane(np.hstack([p0, v0]), k, plane)
    pt = torch.tensor(p0, dtype=torch.float64, requires_grad=True)
    vt = torch.tensor(v0, dtype=torch.float64, requires_grad=True)
    got = land_on_plane(pt, vt, torch.tensor(k), torch.tensor(plane))
    assert np.max(np.linalg.norm(got.detach().numpy() - ref, axis=1)) < 1e-3
    got[:, :2].sum().backward()
    assert torch.isfinite(vt.grad).all() and (vt.grad[:, 0] > 0).all()  # faster x: lands further
    # a flight that never comes down through the plane has no landing point
    up = land_on_plane(torch.zeros(1, 3), torch.tensor([[0.0, 0.0, 1.0]]), 0.3, 5.0, max_time=1.0)
    assert torch.isnan(up).all()
