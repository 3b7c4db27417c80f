"""The options of `mimic train`, `evaluate`, `plan` and `sim-throw` come from their config
models' fields (mimic.cli_options), keep every name earlier releases had, and reach the config
they declare: a given option over the --config file, an option left alone leaving the file's
value."""

from __future__ import annotations

import json
from pathlib import Path

import typer.main
from typer.testing import CliRunner

from mimic.cli import app

#: every option name of the CLI before its options came from the config models (release 0.1)
EARLIER = {
    "inspect": "--bodies --json --z-up",
    "preprocess": "--bodies --config --no-figures --out --overwrite --seed --val-fraction -c -o",
    "train": "--absolute --arch --batch-size --device --epochs --hidden --input-noise --lr "
    "--model --no-time-signal --out --overwrite --patience --physics-weight --precision --seed "
    "--select --threads --val-every",
    "rollout": "--force --out --precision --start-orientation --steps --target",
    "evaluate": "--config --dataset --gripper-delay --gripper-jitter --out --robot "
    "--robot-config --robot-max --seed --sim-drag --split -c",
    "sweep": "--address --backend --dry-run --out --threads --workers",
    "report": "--metric --out --overwrite",
    "plan": "--config --dataset --drag-k --method --out --ros2-bag --ros2-goal --scale-to-fit "
    "--urscript",
    "place": "--check --config --no-check --out --targets",
    "sim-throw": "--gripper-delay --gripper-jitter --out --seed --target --video",
    "export": "--format --out --overwrite",
    "view": "--out",
    "demo": "--out --quick --seed",
}


def _names(command: str) -> set[str]:
    cmd = typer.main.get_command(app).commands[command]  # type: ignore[attr-defined]
    return {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)}


def test_every_earlier_option_name_is_kept():
    for command, names in EARLIER.items():
        missing = set(names.split()) - _names(command)
        assert not missing, f"mimic {command} lost {sorted(missing)}"


def test_train_takes_every_trainconfig_key_as_an_option():
    """A TrainConfig field is a train option without a CLI edit (``arch``, a table: --arch)."""
    from mimic.cli_options import model_option_list
    from mimic.policies import TrainConfig

    keys = {o.key for o in model_option_list(TrainConfig)}
    assert keys == set(TrainConfig.model_fields) - {"arch"}
    assert {"--release-weight", "--huber-delta", "--grad-clip"} <= _names("train")


def _invoke(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, list(args), terminal_width=200)
    return res.exit_code, res.output


def test_train_options_reach_run_json(throw_session: Path, tmp_path: Path):
    out = tmp_path / "run"
    code, output = _invoke(
        "train", str(throw_session), "--model", "mlp", "--hidden", "8", "--epochs", "2",
        "--absolute", "--no-time-signal", "--release-weight", "2.5", "--out", str(out),
    )  # fmt: skip
    assert code == 0, output
    hyper = json.loads((out / "run.json").read_text())["hyperparameters"]
    assert hyper["residual"] is False and hyper["time_signal"] is False
    assert hyper["release_weight"] == 2.5 and hyper["hidden"] == 8 and hyper["epochs"] == 2
    assert hyper["input_noise"] == 0.02  # left alone: the model's default


def test_evaluate_options_override_the_config_file(
    tiny_gru_run: Path, throw_session: Path, tmp_path: Path
):
    cfg = tmp_path / "eval.toml"
    cfg.write_text('split = "all"\n[robot]\nmax_throws = 3\n')
    base = ["evaluate", str(tiny_gru_run), "--dataset", str(throw_session), "-c", str(cfg)]
    code, output = _invoke(*base)
    assert code == 0, output
    assert "all split, 12 demos" in output  # the file's split
    code, output = _invoke(*base, "--split", "train")
    assert code == 0, output
    assert "train split," in output and "all split" not in output  # the option over the file
    code, output = _invoke(*base, "--robot-max", "0")  # the [robot] key's own check
    assert code == 1 and "max_throws must be at least 1" in output
    code, output = _invoke(*base, "--split", "most")  # the model's choice of words
    assert code == 1 and "split" in output and "most" in output
