"""The CLI presents, the libraries compute: training and sweeps report through callbacks (the
CLI draws the bars), no library module builds a progress bar, and the settings a command's
``--help`` needs load neither torch, SciPy nor MuJoCo."""

from __future__ import annotations

import ast
import math
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from tests.conftest import REPO

SRC = REPO / "src"

#: imports that a command's --help must not pay for
HEAVY = ("torch", "scipy", "mujoco")


def _loaded_after(code: str) -> list[str]:
    """The HEAVY modules loaded by a fresh interpreter after running ``code``."""
    probe = f"{code}\nimport sys\nprint('loaded:', *(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        check=True,
        env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin"},
    )
    return out.stdout.splitlines()[-1].split()[1:]  # after a command's own output


def test_the_settings_modules_load_no_heavy_library():
    code = (
        "import mimic.policies.config, mimic.evaluation.config, mimic.robot.config, "
        "mimic.robot_sim.config, mimic.mocap_sim.config"
    )
    assert _loaded_after(code) == []


@pytest.mark.parametrize("command", ["train", "evaluate", "plan", "sim-throw"])
def test_help_of_a_command_loads_no_heavy_library(command):
    code = (
        "import sys\nfrom mimic.cli import app\n"
        f"sys.argv = ['mimic', {command!r}, '--help']\n"
        "try:\n    app()\nexcept SystemExit:\n    pass"
    )
    assert _loaded_after(code) == []


def test_evaluate_stays_the_function_once_its_module_is_loaded():
    code = (
        "import mimic.evaluation.evaluate\nfrom mimic.evaluation import evaluate\n"
        "import types\nassert not isinstance(evaluate, types.ModuleType), evaluate"
    )
    _loaded_after(code)  # CalledProcessError when its assert fails


def test_the_settings_name_every_built_in_architecture():
    from mimic.policies.config import BUILTIN_ARCHITECTURES, TrainConfig
    from mimic.policies.registry import ARCHITECTURES, discover_builtin

    discover_builtin()
    assert set(BUILTIN_ARCHITECTURES) <= set(ARCHITECTURES)
    builtin = {n for n, a in ARCHITECTURES.items() if a.cls.__module__.startswith("mimic.")}
    assert builtin == set(BUILTIN_ARCHITECTURES)
    description = TrainConfig.model_fields["model"].description or ""
    for name in BUILTIN_ARCHITECTURES:
        assert name in description


def test_no_library_module_builds_a_progress_bar():
    offenders = []
    for path in sorted((SRC / "mimic").rglob("*.py")):
        if {"cli", "end_to_end"} & set(path.relative_to(SRC / "mimic").parts[:-1]):
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            offenders += [f"{path}: {n}" for n in names if n.startswith("rich.progress")]
    assert offenders == []


def test_train_tells_its_epochs_and_prints_nothing(throw_session, tmp_path, capfd):
    from mimic.policies import EpochProgress, TrainConfig, train

    told: list[EpochProgress] = []
    cfg = TrainConfig(model="mlp", hidden=8, epochs=4, val_every=2, seed=0)
    res = train(throw_session, cfg, tmp_path / "run", progress=told.append)
    assert capfd.readouterr().out == ""
    assert [p.epoch for p in told] == [0, 1, 2, 3, 4]
    assert {(p.epochs, p.model) for p in told} == {(4, "mlp")}
    assert math.isnan(told[0].loss) and math.isnan(told[1].val_loss)
    for p, row in zip(told[1:], res.history, strict=True):
        assert p.loss == pytest.approx(row["train_loss"])
    assert told[-1].val_loss == pytest.approx(res.final_val_loss)


def test_mimic_train_draws_the_bar_from_the_callback(throw_session, tmp_path):
    from mimic.cli import app

    out = tmp_path / "run"
    args = ["train", str(throw_session), "--out", str(out), "--model", "mlp", "--hidden", "8"]
    res = CliRunner().invoke(app, [*args, "--epochs", "3", "--val-every", "1"])
    assert res.exit_code == 0, res.output
    bar = next(line for line in res.output.splitlines() if line.startswith("training mlp"))
    assert "3/3" in bar and "val " in bar
    assert "ships epoch 3 (score" in " ".join(res.output.split()) and (out / "run.json").is_file()
    refused = CliRunner().invoke(app, [*args, "--epochs", "3"])  # the run exists: no bar
    assert refused.exit_code == 1 and "training mlp" not in refused.output


def test_run_sweep_tells_each_finished_run(throw_session, tmp_path):
    from mimic.evaluation.sweep import run_sweep

    spec = tmp_path / "spec.toml"
    spec.write_text(
        f'name = "tiny"\n[datasets.tiny]\npath = "{throw_session}"\n[[groups]]\nname = "mlp"\n'
        'settings = { model = "mlp", epochs = 1, hidden = 8 }\ngrid = { seed = [0, 1] }\n'
    )
    told: list[tuple[int, int, object]] = []
    summary = run_sweep(spec, tmp_path / "out", workers=1, progress=lambda *a: told.append(a))
    assert summary.n_trained == 2
    assert [(d, t) for d, t, _ in told] == [(0, 2), (1, 2), (2, 2)] and told[0][2] is None
    assert {r["status"] for _, _, r in told[1:]} == {"ok"}  # type: ignore[index]
    again = run_sweep(spec, tmp_path / "out", workers=1, progress=lambda *a: told.append(a))
    assert again.n_skipped == 2 and len(told) == 3  # nothing to run: not told


def test_a_warning_many_files_share_is_printed_once_with_the_count():
    """A session of one CSV per window says the same of every window: the console folds what
    more than FOLD_FILES files share (the words, their figures aside); summary.json keeps all."""
    from mimic.cli.present_recordings import FOLD_FILES, summary_lines, summary_warnings

    paths = [f"/d/demo-{i:02d}.csv" for i in range(FOLD_FILES + 3)]
    shared = [
        f"{p}: Bottle: 100 Hz grid, {25 + i} Hz distinct samples" for i, p in enumerate(paths)
    ]
    own = ["demo-01:000: release_inconsistent: passes 6.1 cm from the held object"]
    files = [
        {"path": p, "status": "ok", "reason": "", "found": 1, "kept": 1, "split": "windows"}
        for p in paths
    ]
    summary = {"warnings": shared + own, "files": files, "session": {"recordings": len(paths),
               "drag_k": 0.3, "drag_spread": 0.03, "pivot_offset_m": None,
               "held_offset_m": [0.0, 0.0, -0.2]}}  # fmt: skip
    out = summary_warnings(summary)
    folded = f"{shared[0]} (and {len(paths) - 1} more files like it: summary.json lists them)"
    assert out == [folded, own[0]]
    lines = summary_lines(summary, None, None)
    assert len(lines) == 2 and f"and {len(paths) - 1} more files like it" in lines[0]
    assert lines[1].startswith(f"the {len(paths)} recordings are one session; drag k 0.300")
    # as many files as FOLD_FILES: each says its own
    summary["warnings"] = shared[:FOLD_FILES]
    assert summary_warnings(summary) == shared[:FOLD_FILES]
