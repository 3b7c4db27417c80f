"""bf16 training (``TrainConfig.precision``, ``mimic train --precision``): the forward pass in
bfloat16 with fp32 master weights and loss; "auto" follows the device's bf16 matrix units."""

from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import load_file
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import ConfigError
from mimic.evaluation.spec import train_config_fields
from mimic.policies import TrainConfig, load, train
from mimic.policies import training as training_mod
from mimic.policies.checkpoint import RUN_JSON, WEIGHTS
from mimic.policies.device import BF16_MIN_BATCH, bf16_matmul_available
from mimic.policies.training import config_from_settings, forward, training_precision
from tests.helpers.evaluation import tiny_dataset


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return tiny_dataset(tmp_path_factory.mktemp("precision") / "ds")


def settings(model: str, precision: str) -> TrainConfig:
    return TrainConfig(
        model=model, hidden=32, epochs=6, lr=3e-3, seed=2, val_every=3, precision=precision
    )


@pytest.mark.parametrize("model", ["mlp", "gru", "lstm"])
def test_bf16_training_keeps_fp32_weights_and_learns_like_fp32(dataset, tmp_path, model):
    fp32 = train(dataset, settings(model, "fp32"), tmp_path / "fp32", progress=False)
    bf16 = train(dataset, settings(model, "bf16"), tmp_path / "bf16", progress=False)
    info = json.loads((tmp_path / "bf16" / RUN_JSON).read_text())
    assert info["training"]["precision"] == "bf16"
    assert info["hyperparameters"]["precision"] == "bf16"
    a, b = load_file(str(fp32.run_dir / WEIGHTS)), load_file(str(bf16.run_dir / WEIGHTS))
    assert all(t.dtype == torch.float32 for t in b.values())  # fp32 master weights saved
    # bf16 really ran (different rounding -> different weights) and still learned as fp32 did
    assert any(not torch.equal(a[k], b[k]) for k in a)
    assert bf16.history[-1]["train_loss"] < bf16.history[0]["train_loss"]
    assert bf16.final_train_loss == pytest.approx(fp32.final_train_loss, rel=0.05)
    assert bf16.final_val_loss == pytest.approx(fp32.final_val_loss, rel=0.05)
    policy = load(bf16.run_dir, precision="fp32")  # an ordinary fp32 policy
    assert policy.precision == "fp32" and policy.net.training is False
    assert all(p.dtype == torch.float32 for p in policy.net.parameters())


def test_bf16_forward_is_close_to_fp32_and_gradients_reach_fp32_weights(dataset):
    torch.manual_seed(0)
    from mimic.policies.registry import get_architecture

    net = get_architecture("gru").build(13, 16)
    x = torch.randn(3, 12, 13)
    ref = forward(net, x)
    low = forward(net, x, bf16=True)
    assert low.dtype == torch.float32
    assert not torch.equal(ref, low)  # the GRU itself ran in bf16 (CPU autocast alone skips it)
    assert torch.allclose(ref, low, atol=0.05)
    low.sum().backward()
    assert all(p.grad is not None and p.grad.dtype == torch.float32 for p in net.parameters())


def test_auto_is_bf16_only_with_matrix_units_and_large_batches(monkeypatch):
    cpu = torch.device("cpu")
    monkeypatch.setattr(training_mod, "bf16_matmul_available", lambda device: False)
    assert training_precision("auto", cpu, 4096) == "fp32"
    monkeypatch.setattr(training_mod, "bf16_matmul_available", lambda device: True)
    assert training_precision("auto", cpu, BF16_MIN_BATCH) == "bf16"
    assert training_precision("auto", cpu, BF16_MIN_BATCH - 1) == "fp32"  # bf16 would be slower
    assert training_precision("fp32", cpu, 4096) == "fp32"
    assert training_precision("bf16", cpu, 1) == "bf16"


def test_auto_in_a_run_records_what_it_chose(dataset, tmp_path):
    cfg = TrainConfig(model="mlp", hidden=8, epochs=1, batch_size=512, precision="auto")
    train(dataset, cfg, tmp_path / "run", progress=False)
    info = json.loads((tmp_path / "run" / RUN_JSON).read_text())
    assert info["hyperparameters"]["precision"] == "auto"
    expected = "bf16" if bf16_matmul_available(torch.device("cpu")) else "fp32"
    assert info["training"]["precision"] == expected


def test_bad_precision_is_refused_before_training(dataset, tmp_path):
    with pytest.raises(ConfigError, match="precision='fp8'"):
        train(dataset, settings("mlp", "fp8"), tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()
    with pytest.raises(ConfigError, match="precision"):
        config_from_settings({"precision": 16})  # a sweep setting of the wrong type
    assert train_config_fields()["precision"] == "fp32"  # a valid sweep setting, fp32 default


def test_cli_train_precision(dataset, tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(
        app,
        ["train", str(dataset.path), "--model", "mlp", "--hidden", "8", "--epochs", "2"]
        + ["--precision", "bf16", "--out", str(out)],
    )
    assert res.exit_code == 0, res.output
    assert json.loads((out / RUN_JSON).read_text())["training"]["precision"] == "bf16"
    res = CliRunner().invoke(
        app, ["train", str(dataset.path), "--precision", "half", "--out", str(tmp_path / "y")]
    )
    assert res.exit_code != 0 and "precision" in res.output
