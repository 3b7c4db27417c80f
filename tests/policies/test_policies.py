"""mimic.policies: training, checkpoints, rollout and the train/rollout commands.

The datasets are small synthetic throw-like demonstrations written with mimic.dataset, so the tests
run in seconds; the networks are tiny.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from mimic.cli import app
from mimic.errors import CheckpointError, ConfigError
from mimic.features import QUAT, G
from mimic.plan import read_plan_csv
from mimic.policies import ARCHITECTURES, TrainConfig, load, train
from mimic.policies.checkpoint import WEIGHTS
from tests.helpers.policies import make_dataset

torch.set_num_threads(1)

#: A tiny GRU that learns the synthetic throws in about a second.
GRU_SMALL = dict(model="gru", hidden=16, epochs=30, batch_size=3, lr=5e-3, seed=3, val_every=5)


@pytest.fixture(scope="session")
def dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("policies") / "ds")


@pytest.fixture(scope="session")
def gru_run(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "gru"
    cfg = TrainConfig(**GRU_SMALL)
    return train(dataset, cfg, out, progress=False)


@pytest.fixture(scope="session")
def mlp_run(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "mlp"
    cfg = TrainConfig(model="mlp", hidden=32, epochs=15, lr=3e-3, seed=3, val_every=3)
    return train(dataset, cfg, out, progress=False)


def initial_features(policy, targets: np.ndarray) -> np.ndarray:
    init = np.zeros((len(targets), 12))
    init[:, QUAT] = policy.info["rollout_defaults"]["start_orientation"]
    init[:, 9:12] = targets
    return init


def _state_dicts_equal(a, b) -> bool:
    return all(torch.equal(a[k], b[k]) for k in a) and set(a) == set(b)


def test_registry_has_the_paper_models_and_an_lstm() -> None:
    assert {"mlp", "gru", "lstm"} <= set(ARCHITECTURES)
    assert ARCHITECTURES["gru"].recurrent and not ARCHITECTURES["mlp"].recurrent
    assert ARCHITECTURES["mlp"].default_lr == 1e-4 and ARCHITECTURES["mlp"].default_batch_size == 64
    assert ARCHITECTURES["gru"].default_batch_size == 32


@pytest.mark.parametrize("which", ["gru_run", "mlp_run"])
def test_training_lowers_the_loss_and_writes_the_run(which, request) -> None:
    res = request.getfixturevalue(which)
    hist = res.history
    assert hist[-1]["train_loss"] < 0.5 * hist[0]["train_loss"]
    vals = [r["val_loss"] for r in hist if np.isfinite(r["val_loss"])]
    assert len(vals) >= 2 and vals[-1] < vals[0]
    assert res.final_val_loss == pytest.approx(vals[-1])
    for name in ("weights.safetensors", "run.json", "loss.csv", "loss.png"):
        assert (res.run_dir / name).is_file()
    info = json.loads((res.run_dir / "run.json").read_text())
    assert info["dataset_id"] and info["training"]["seconds"] > 0
    assert len(info["train_demos"]) == 9 and len(info["val_demos"]) == 3
    lines = (res.run_dir / "loss.csv").read_text().splitlines()
    assert lines[0].startswith("epoch,train_loss") and len(lines) == len(hist) + 1
    assert (res.run_dir / "loss.png").read_bytes()[:4] == b"\x89PNG"


def test_same_seed_same_weights_other_seed_differs(dataset, gru_run, tmp_path) -> None:
    cfg = TrainConfig(**GRU_SMALL)
    again = train(dataset, cfg, tmp_path / "again", progress=False)
    a, b = load(gru_run.run_dir).net.state_dict(), load(again.run_dir).net.state_dict()
    assert _state_dicts_equal(a, b)
    cfg.seed, cfg.epochs = 4, 2
    other = train(dataset, cfg, tmp_path / "other", progress=False)
    assert not _state_dicts_equal(a, load(other.run_dir).net.state_dict())


def test_checkpoint_round_trip(gru_run, dataset) -> None:
    policy = load(gru_run.run_dir)
    assert policy.architecture == "gru" and policy.time_signal
    assert policy.info["dataset_id"] == dataset.dataset_id
    assert policy.info["hyperparameters"]["lr"] == 5e-3
    assert policy.info["hyperparameters"]["batch_size"] == 3
    from mimic.policies.data import padded_sequences
    from mimic.policies.training import TrainConfig as TC
    from mimic.policies.training import evaluate_loss

    val = padded_sequences(dataset.sequences("val"), policy.normalization)
    # the reloaded network reproduces the validation loss of the epoch it ships
    loss = evaluate_loss(policy.net, val, TC(model="gru"))[0]
    assert loss == pytest.approx(gru_run.best_score, rel=1e-5)  # the shipped (best) epoch


def test_corrupt_and_foreign_checkpoints(gru_run, tmp_path) -> None:
    import shutil

    with pytest.raises(CheckpointError, match="no such run folder"):
        load(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CheckpointError, match="no run.json"):
        load(tmp_path / "empty")

    def copy(name):
        dst = tmp_path / name
        shutil.copytree(gru_run.run_dir, dst)
        return dst

    bad = copy("truncated")
    data = (bad / WEIGHTS).read_bytes()
    (bad / WEIGHTS).write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="corrupt"):
        load(bad)

    bad = copy("pickle")
    torch.save({"w": torch.zeros(3)}, bad / WEIGHTS)  # a pickle named like safetensors
    with pytest.raises(CheckpointError, match="corrupt or not a safetensors"):
        load(bad)

    bad = copy("foreign_json")
    (bad / "run.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(CheckpointError, match="not a mimic policy run"):
        load(bad)

    bad = copy("broken_json")
    (bad / "run.json").write_text("{ not json")
    with pytest.raises(CheckpointError, match="corrupt JSON"):
        load(bad)

    bad = copy("wrong_hidden")
    info = json.loads((bad / "run.json").read_text())
    info["hyperparameters"]["hidden"] = 32
    (bad / "run.json").write_text(json.dumps(info))
    with pytest.raises(CheckpointError, match="shape"):
        load(bad)

    bad = copy("unknown_arch")
    info["hyperparameters"]["hidden"] = 16
    info["architecture"] = "transformer9000"
    (bad / "run.json").write_text(json.dumps(info))
    with pytest.raises(CheckpointError, match="unknown model architecture"):
        load(bad)

    from safetensors.torch import save_file

    bad = copy("foreign_weights")
    save_file({"weight": torch.zeros(2, 2)}, str(bad / WEIGHTS))
    with pytest.raises(CheckpointError, match="not mimic policy weights"):
        load(bad)


@pytest.mark.parametrize("engine", ["torch", "numpy"])
@pytest.mark.parametrize("which", ["gru_run", "mlp_run"])
def test_rollout_equals_repeated_step(which, engine, request) -> None:
    policy = load(request.getfixturevalue(which).run_dir)
    init = initial_features(policy, np.array([[2.0, 0.3, -0.5], [1.7, -0.6, -0.5]]))
    traj = policy.rollout(init, 40, engine=engine)
    assert traj.shape == (2, 41, 12)
    np.testing.assert_array_equal(traj[:, 0], init)  # row 0 is the initial state, exactly
    x, state = init, policy.initial_state(2)
    for i in range(40):
        x, state = policy.step(x, state)
        np.testing.assert_allclose(x, traj[:, i + 1], rtol=1e-5, atol=1e-6)
    # carried features: time advances by 1/100, target unchanged, g is a probability
    np.testing.assert_allclose(traj[0, :, 0], np.arange(41) / 100, atol=1e-5)
    np.testing.assert_allclose(traj[:, :, 9:12], np.repeat(init[:, None, 9:12], 41, 1), atol=1e-6)
    assert ((traj[:, 1:, G] > 0) & (traj[:, 1:, G] < 1)).all()


@pytest.mark.parametrize("engine", ["torch", "numpy"])
def test_carried_state_equals_full_history_rerun(gru_run, engine) -> None:
    policy = load(gru_run.run_dir)
    init = initial_features(
        policy, np.array([[2.2, 0.0, -0.5], [1.6, 0.7, -0.5], [2.4, -0.7, -0.5]])
    )
    fast = policy.rollout(init, 45, engine=engine)
    slow = policy.rollout_full_history(init, 45)
    np.testing.assert_allclose(fast, slow, rtol=1e-4, atol=2e-5)
    # batching does not change a trajectory
    single = policy.rollout(init[1], 45, engine=engine)
    np.testing.assert_allclose(single, fast[1], rtol=1e-5, atol=2e-6)


@pytest.mark.parametrize("model", ["gru", "mlp"])
def test_absolute_pose_variant(dataset, tmp_path, model) -> None:
    """residual=False (the network predicts the next pose itself) rolls out consistently."""
    cfg = TrainConfig(model=model, hidden=8, epochs=2, residual=False, lr=3e-3)
    policy = load(train(dataset, cfg, tmp_path / "abs", progress=False).run_dir)
    assert policy.info["normalization"]["residual"] is False
    init = initial_features(policy, np.array([[2.0, 0.1, -0.5], [1.8, -0.4, -0.5]]))
    ref = policy.rollout_full_history(init, 20)
    for engine in ("torch", "numpy"):
        np.testing.assert_allclose(policy.rollout(init, 20, engine=engine), ref, atol=2e-5)


def test_quaternions_unit_and_hemisphere_continuous(gru_run, mlp_run) -> None:
    for run in (gru_run, mlp_run):
        policy = load(run.run_dir)
        init = initial_features(policy, np.array([[2.0, 0.5, -0.5], [2.3, -0.2, -0.5]]))
        init[1, QUAT] *= -1  # a start in the other hemisphere is followed, never flipped
        traj = policy.rollout(init, 60)
        q = traj[:, :, QUAT]
        np.testing.assert_allclose(np.linalg.norm(q[:, 1:], axis=-1), 1.0, atol=1e-5)
        assert (np.sum(q[:, 1:] * q[:, :-1], axis=-1) > 0).all()
        np.testing.assert_array_equal(q[1, 0], init[1, QUAT])
        # initial_features puts a start quaternion into the training data's hemisphere
        start = np.asarray(policy.info["rollout_defaults"]["start_orientation"])
        flipped = policy.initial_features(np.array([2.0, 0.0, -0.5]), -start)
        np.testing.assert_allclose(flipped[0, QUAT], start, atol=1e-12)


def test_gru_rollout_follows_the_demonstrations(gru_run, dataset) -> None:
    """A GRU trained on the synthetic throws reproduces a training throw toward its target."""
    policy = load(gru_run.run_dir)
    demo = dataset.sequences("train")[0]
    traj = policy.rollout(demo[0], len(demo) - 1)
    err = np.linalg.norm(traj[:, 1:4] - demo[:, 1:4], axis=1)
    reach = np.linalg.norm(demo[-1, 1:4])
    assert err.max() < 0.5 * reach  # a loose check: the tiny 30-epoch GRU roughly follows


def test_no_time_signal_variant(dataset, tmp_path) -> None:
    cfg = TrainConfig(model="gru", hidden=8, epochs=3, seed=0, time_signal=False)
    res = train(dataset, cfg, tmp_path / "nt", progress=False)
    policy = load(res.run_dir)
    assert not policy.time_signal and policy.net.n_inputs == 11
    assert len(policy.info["normalization"]["in_mean"]) == 11
    init = initial_features(policy, np.array([[2.0, 0.0, -0.5]]))
    traj = policy.rollout(init, 10)
    assert traj.shape == (1, 11, 12)
    np.testing.assert_allclose(policy.rollout(init, 10, engine="torch"), traj, atol=2e-6)
    np.testing.assert_allclose(traj[0, :, 0], np.arange(11) / 100, atol=1e-6)
    # the model ignores column t: changing it changes nothing
    shifted = init.copy()
    shifted[:, 0] = 5.0
    np.testing.assert_allclose(policy.rollout(shifted, 10)[:, :, 1:], traj[:, :, 1:], atol=1e-6)


def test_input_noise_is_seeded_and_trains(dataset, tmp_path) -> None:
    cfg = TrainConfig(model="mlp", hidden=16, epochs=4, lr=3e-3, input_noise=0.05, seed=2)
    a = train(dataset, cfg, tmp_path / "a", progress=False)
    b = train(dataset, cfg, tmp_path / "b", progress=False)
    assert _state_dicts_equal(load(a.run_dir).net.state_dict(), load(b.run_dir).net.state_dict())
    assert a.history[-1]["train_loss"] < a.history[0]["train_loss"]
    cfg.input_noise = 0.0
    c = train(dataset, cfg, tmp_path / "c", progress=False)
    assert not _state_dicts_equal(
        load(a.run_dir).net.state_dict(), load(c.run_dir).net.state_dict()
    )


def test_lstm_trains_and_rolls_out(dataset, tmp_path) -> None:
    res = train(
        dataset, TrainConfig(model="lstm", hidden=8, epochs=3), tmp_path / "l", progress=False
    )
    policy = load(res.run_dir)
    init = initial_features(policy, np.array([[2.0, 0.0, -0.5]]))
    np.testing.assert_allclose(
        policy.rollout(init, 12), policy.rollout_full_history(init, 12), rtol=1e-4, atol=2e-5
    )
    with pytest.raises(ValueError, match="no NumPy kernel"):
        policy.rollout(init, 12, engine="numpy")


def test_bad_settings_and_outputs(dataset, tmp_path) -> None:
    with pytest.raises(ConfigError, match="unknown model architecture"):
        train(dataset, TrainConfig(model="nope"), tmp_path / "x", progress=False)
    with pytest.raises(ConfigError, match="hidden"):
        train(dataset, TrainConfig(model="mlp", hidden=0), tmp_path / "x", progress=False)
    with pytest.raises(ConfigError, match="diverged"):
        cfg = TrainConfig(model="mlp", hidden=4, epochs=3, lr=1e30, grad_clip=None)
        train(dataset, cfg, tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()  # nothing half-written
    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "precious.txt").write_text("user data")
    with pytest.raises(ConfigError, match="not a mimic run"):
        train(
            dataset, TrainConfig(model="mlp", hidden=4, epochs=1), tmp_path / "keep", progress=False
        )
    assert (tmp_path / "keep" / "precious.txt").read_text() == "user data"


def test_cli_train_and_rollout(dataset, tmp_path) -> None:
    runner = CliRunner()
    run = tmp_path / "cli-run"
    res = runner.invoke(
        app,
        [
            "train",
            str(dataset.path),
            "--model",
            "gru",
            "--hidden",
            "8",
            "--epochs",
            "3",
            "--seed",
            "1",
            "--device",
            "cpu",
            "--out",
            str(run),
        ],
    )
    assert res.exit_code == 0, res.output
    assert (run / "weights.safetensors").is_file()
    plan_path = tmp_path / "plan.csv"
    res = runner.invoke(
        app,
        [
            "rollout",
            str(run),
            "--target",
            "2.0",
            "0.1",
            "-0.5",
            "--steps",
            "25",
            "--out",
            str(plan_path),
        ],
    )
    assert res.exit_code == 0, res.output
    plan = read_plan_csv(plan_path)
    assert len(plan) == 26
    np.testing.assert_array_equal(plan.target, [2.0, 0.1, -0.5])
    np.testing.assert_allclose(plan.positions[0], 0.0)
    np.testing.assert_allclose(plan.times, np.arange(26) / 100, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(plan.orientations, axis=1), 1.0, atol=1e-5)
    # default steps and start orientation come from run.json
    res = runner.invoke(
        app, ["rollout", str(run), "--target", "2", "0", "-0.5", "--out", str(tmp_path / "p2.csv")]
    )
    assert res.exit_code == 0, res.output
    info = json.loads((run / "run.json").read_text())
    assert info["hyperparameters"]["lr"] == 1e-3 and info["hyperparameters"]["batch_size"] == 32
    plan2 = read_plan_csv(tmp_path / "p2.csv")
    assert len(plan2) == info["rollout_defaults"]["steps"] + 1
    np.testing.assert_allclose(
        plan2.orientations[0], info["rollout_defaults"]["start_orientation"], atol=1e-6
    )
    # a foreign run folder is one clear error line
    res = runner.invoke(
        app,
        ["rollout", str(tmp_path), "--target", "1", "0", "0", "--out", str(tmp_path / "p3.csv")],
    )
    assert res.exit_code == 1 and "not a mimic policy run" in res.output


def test_perturbed_targets_still_lead_to_the_true_next_pose(dataset) -> None:
    """With input noise, the corrected residual target from the noisy pose is the true next pose."""
    from mimic.policies.data import perturb_pose, transitions
    from mimic.policies.normalization import Normalization

    seqs = dataset.sequences("train")
    norm = Normalization.fit(seqs)
    data = transitions(seqs, norm)
    noisy = perturb_pose(data, norm, 0.1, torch.Generator().manual_seed(0))
    assert not torch.equal(noisy.inputs, data.inputs)
    cur = np.concatenate([s[:-1] for s in seqs])
    nxt = np.concatenate([s[1:] for s in seqs])
    noisy_pose = noisy.inputs.numpy()[:, 1:8] * norm.in_std[1:8] + norm.in_mean[1:8]
    change = noisy.pose.numpy() * norm.out_std + norm.out_mean
    np.testing.assert_allclose(noisy_pose + change, nxt[:, 1:8], atol=1e-5)
    assert np.abs(noisy_pose - cur[:, 1:8]).max() > 1e-3


def _weights(run_dir) -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file

    return load_file(str(run_dir / WEIGHTS))


def _loss_rows(run_dir) -> list[dict[str, str]]:
    """loss.csv rows without the wall-clock column."""
    import csv

    with (run_dir / "loss.csv").open() as fh:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(fh)]


@pytest.mark.parametrize("model", ["gru", "mlp"])
def test_snapshot_equals_a_shorter_run_bit_for_bit(dataset, tmp_path, model) -> None:
    """Epochs 1..3 of a 6-epoch run are a 3-epoch run: same weights, run.json and loss.csv."""
    base = dict(model=model, hidden=16, lr=3e-3, seed=5, val_every=2, batch_size=3)
    seen = []

    def use_rng(res) -> None:  # a callback that draws global random numbers changes nothing
        seen.append((res.epochs, torch.rand(3)))

    long = train(
        dataset,
        TrainConfig(**base, epochs=6),
        tmp_path / "e6",
        progress=False,
        snapshots={3: tmp_path / "e3-snap"},
        on_snapshot=use_rng,
    )
    direct3 = train(dataset, TrainConfig(**base, epochs=3), tmp_path / "e3", progress=False)
    direct6 = train(dataset, TrainConfig(**base, epochs=6), tmp_path / "e6-direct", progress=False)
    snap = long.snapshots[3]
    assert snap.run_dir == tmp_path / "e3-snap" and [e for e, _ in seen] == [3]
    for name in ("weights.safetensors", "run.json", "loss.csv", "loss.png"):
        assert (snap.run_dir / name).is_file()
    assert not list(tmp_path.glob(".*"))  # no temporary folder left behind
    a, b = _weights(snap.run_dir), _weights(direct3.run_dir)
    assert set(a) == set(b) and all(torch.equal(a[k], b[k]) for k in a)
    a, b = _weights(long.run_dir), _weights(direct6.run_dir)
    assert all(torch.equal(a[k], b[k]) for k in a)  # snapshotting did not disturb training
    assert not all(torch.equal(a[k], _weights(direct3.run_dir)[k]) for k in a)

    info_s = json.loads((snap.run_dir / "run.json").read_text())
    info_d = json.loads((direct3.run_dir / "run.json").read_text())
    assert info_s["hyperparameters"] == info_d["hyperparameters"]
    assert info_s["hyperparameters"]["epochs"] == 3
    for key in ("normalization", "rollout_defaults", "dataset_id", "train_demos", "val_demos"):
        assert info_s[key] == info_d[key]
    ts, td = info_s["training"], info_d["training"]
    assert ts["epochs"] == 3 and 0 < ts["seconds"] < long.train_seconds
    assert ts["final_train_loss"] == td["final_train_loss"]
    assert ts["final_val_loss"] == td["final_val_loss"] is not None
    assert snap.final_val_loss == direct3.final_val_loss
    assert _loss_rows(snap.run_dir) == _loss_rows(direct3.run_dir)
    # the long run has the direct run's history plus a validation loss at the snapshot epoch
    rows_long, rows_direct = _loss_rows(long.run_dir), _loss_rows(direct6.run_dir)
    assert rows_long[2]["val_loss"] and not rows_direct[2]["val_loss"]
    assert [r["train_loss"] for r in rows_long] == [r["train_loss"] for r in rows_direct]
    # and the policy loaded from the snapshot rolls out exactly like the direct one
    p_snap, p_dir = load(snap.run_dir), load(direct3.run_dir)
    init = initial_features(p_snap, np.array([[2.0, 0.1, -0.5], [1.8, -0.3, -0.5]]))
    np.testing.assert_array_equal(p_snap.rollout(init, 20), p_dir.rollout(init, 20))


def test_bad_snapshots_are_refused(dataset, tmp_path) -> None:
    cfg = TrainConfig(model="mlp", hidden=4, epochs=3)
    for bad in ({3: tmp_path / "s"}, {0: tmp_path / "s"}, {1.5: tmp_path / "s"}):
        with pytest.raises(ConfigError, match="snapshot epoch"):
            train(dataset, cfg, tmp_path / "x", progress=False, snapshots=bad)
    with pytest.raises(ConfigError, match="snapshot folder"):
        train(dataset, cfg, tmp_path / "x", progress=False, snapshots={1: tmp_path / "x"})
    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "precious.txt").write_text("user data")
    with pytest.raises(ConfigError, match="not a mimic run"):
        train(dataset, cfg, tmp_path / "x", progress=False, snapshots={1: tmp_path / "keep"})
    assert not (tmp_path / "x").exists() and not (tmp_path / "s").exists()


@pytest.mark.parametrize("which", ["gru_run", "mlp_run"])
def test_bf16_products_stay_close_to_fp32_and_keep_fp32_state(which, request) -> None:
    from mimic.policies.rollout import bf16_drift, bf16_matmul_available

    run = request.getfixturevalue(which).run_dir
    policy = load(run, precision="bf16")
    assert policy.precision == "bf16"
    init = initial_features(policy, np.array([[-1.2, 0.1, -0.8], [-1.5, -0.2, -0.9]]))
    low = policy.rollout(init, 60)  # auto engine: torch, the NumPy kernel has no bf16
    ref = load(run, precision="fp32").rollout(init, 60)
    assert low.dtype == np.float64
    np.testing.assert_array_equal(low[:, :, 0], ref[:, :, 0])  # carried columns exact
    np.testing.assert_array_equal(low[:, :, 9:], ref[:, :, 9:])
    drift = np.abs(low[:, :, 1:4] - ref[:, :, 1:4]).max()
    assert 0 < drift < 0.01  # bf16 really ran, and rounding did not build up through feedback
    assert bf16_drift(policy) < 0.01
    x, state = policy.step(init)
    if state is not None:
        assert state.dtype == torch.float32  # the carried state is fp32 between steps
    with pytest.raises(ValueError, match="no bf16"):
        policy.rollout(init, 5, engine="numpy")
    auto = load(run)  # auto is the default
    fp32 = load(run, precision="fp32")
    assert auto.precision == ("auto" if bf16_matmul_available(policy.device) else "fp32")
    np.testing.assert_array_equal(auto.rollout(init, 20), fp32.rollout(init, 20))  # batch 2
    if auto.precision == "auto":  # a large batch takes bf16 (after its drift check passed)
        big = np.repeat(init, 150, axis=0)
        assert not np.array_equal(auto.rollout(big, 20), fp32.rollout(big, 20))
        assert auto.precision == "auto" and auto._drift_checked
    with pytest.raises(ValueError, match="precision"):
        policy.set_precision("fp8")


def test_auto_checks_the_drift_before_its_first_bf16_rollout(gru_run, monkeypatch) -> None:
    """``auto`` (load's default) checks the bf16 drift lazily, before the first large rollout;
    a policy failing the check rolls out in fp32 from then on."""
    from mimic.policies import rollout as rollout_mod

    policy = load(gru_run.run_dir)
    if policy.precision != "auto":
        pytest.skip("no bf16 matrix units here: auto is fp32 from the start")
    assert not policy._drift_checked  # loading did not pay for the check
    init = initial_features(policy, np.array([[-1.2, 0.1, -0.8], [-1.5, -0.2, -0.9]]))
    policy.rollout(init, 10)  # a small batch: fp32, no check
    assert not policy._drift_checked
    monkeypatch.setattr(rollout_mod, "BF16_DRIFT_M", 0.0)  # no drift is small enough now
    big = np.repeat(init, 150, axis=0)
    out = policy.rollout(big, 20)
    assert policy._drift_checked and policy.precision == "fp32"
    np.testing.assert_array_equal(out, load(gru_run.run_dir, precision="fp32").rollout(big, 20))


#: An MLP whose validation loss bottoms at epoch 6 of 20 and then rises (lr too high, 6 demos).
RISING = dict(model="mlp", hidden=64, epochs=20, lr=1e-2, batch_size=8, seed=1, val_every=1)


@pytest.fixture(scope="module")
def rising_dataset(tmp_path_factory):
    return make_dataset(tmp_path_factory.mktemp("rising") / "ds", n_demos=8)


def test_the_run_ships_its_best_validation_epoch(rising_dataset, tmp_path) -> None:
    """A run whose validation loss rises after epoch k ships epoch k: the weights of a run of
    k epochs (epoch prefixes), recorded in run.json; select = last ships the last epoch."""
    best = train(
        rising_dataset, TrainConfig(**RISING, input_noise=0), tmp_path / "b", progress=False
    )
    vals = [r["val_loss"] for r in best.history]
    k = int(np.argmin(vals)) + 1
    assert 1 < k < RISING["epochs"] and vals[-1] > vals[k - 1]  # the loss does rise after k
    assert best.best_epoch == k and best.best_score == pytest.approx(vals[k - 1])
    info = json.loads((best.run_dir / "run.json").read_text())["training"]
    assert info["best_epoch"] == k and info["selected_by"] == "val_loss"
    assert info["best_score"] == pytest.approx(vals[k - 1]) and info["epochs"] == 20
    cfg_k = TrainConfig(**{**RISING, "epochs": k}, input_noise=0, select="last")
    at_k = train(rising_dataset, cfg_k, tmp_path / "k", progress=False)
    last = train(
        rising_dataset,
        TrainConfig(**RISING, input_noise=0, select="last"),
        tmp_path / "l",
        progress=False,
    )
    assert _state_dicts_equal(_weights(best.run_dir), _weights(at_k.run_dir))
    assert not _state_dicts_equal(_weights(best.run_dir), _weights(last.run_dir))
    assert last.best_epoch == 20


def test_patience_stops_training(rising_dataset, tmp_path) -> None:
    cfg = TrainConfig(**RISING, input_noise=0, patience=3)
    res = train(rising_dataset, cfg, tmp_path / "p", progress=False, snapshots={15: tmp_path / "s"})
    full = train(
        rising_dataset, TrainConfig(**RISING, input_noise=0), tmp_path / "f", progress=False
    )
    k = full.best_epoch
    assert res.epochs == k + 3 < RISING["epochs"]  # stopped 3 epochs after the best
    assert res.best_epoch == k and _state_dicts_equal(_weights(res.run_dir), _weights(full.run_dir))
    info = json.loads((res.run_dir / "run.json").read_text())
    assert info["training"]["stopped_early"] and info["hyperparameters"]["epochs"] == 20
    assert res.snapshots[15].epochs == k + 3  # a 15-epoch run would have stopped there too
    with pytest.raises(ConfigError, match="patience"):
        train(rising_dataset, TrainConfig(**RISING, patience=0), tmp_path / "x", progress=False)


def test_select_target_miss_scores_rollouts(rising_dataset, tmp_path) -> None:
    from mimic.evaluation.scoring import scorer_for

    cfg = TrainConfig(**{**RISING, "epochs": 6, "val_every": 2}, select="target_miss")
    with pytest.raises(ConfigError, match="scorer"):  # training cannot score rollouts itself
        train(rising_dataset, cfg, tmp_path / "t", progress=False)
    res = train(
        rising_dataset, cfg, tmp_path / "t", progress=False, scorer=scorer_for("target_miss")
    )
    miss = [r["val_target_miss"] for r in res.history]
    assert np.isnan(miss[0]) and not np.isnan(miss[1])  # scored at the validation epochs
    scored = {i + 1: m for i, m in enumerate(miss) if np.isfinite(m)}
    assert scored, miss
    if scored:
        assert res.best_epoch == min(scored, key=scored.get)
        assert res.best_score == pytest.approx(scored[res.best_epoch])
    info = json.loads((res.run_dir / "run.json").read_text())["training"]
    assert info["selected_by"] == "target_miss"


def test_cli_train_and_a_sweep_pass_the_target_miss_scorer(rising_dataset, tmp_path) -> None:
    """``mimic train --select target_miss`` and a sweep setting select = "target_miss" hand
    training its scorer (from mimic.evaluation): the runs ship a target_miss-selected epoch."""
    from typer.testing import CliRunner

    from mimic.cli import app
    from mimic.evaluation.sweep import run_sweep

    ds_dir = str(rising_dataset.path)
    args = ["train", ds_dir, "--model", "mlp", "--hidden", "8", "--epochs", "4"]
    args += ["--val-every", "2", "--select", "target_miss", "--out", str(tmp_path / "cli")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    info = json.loads((tmp_path / "cli" / "run.json").read_text())["training"]
    assert info["selected_by"] == "target_miss" and info["best_epoch"] in (2, 4)
    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'name = "sel"\n[datasets.d]\npath = "{ds_dir}"\n[[groups]]\nname = "m"\n'
        'settings = { model = "mlp", hidden = 8, epochs = 4, val_every = 2, '
        'select = "target_miss" }\n'
    )
    run_sweep(spec, tmp_path / "sweep", workers=1, progress=False)
    run_json = next((tmp_path / "sweep").glob("runs/*/policy/run.json"))
    assert json.loads(run_json.read_text())["training"]["selected_by"] == "target_miss"


def test_policies_import_nothing_from_evaluation() -> None:
    """mimic.policies sits below mimic.evaluation: none of its modules imports evaluation, not
    even inside a function (a validation scorer is passed to ``train`` instead)."""
    import ast
    import pathlib

    import mimic.policies

    root = pathlib.Path(mimic.policies.__file__).parent
    for path in sorted(root.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            assert not any(n.startswith("mimic.evaluation") for n in names), (path, names)
