"""Weak patterns of issue 12 that are not one command's exit code: error lines not wrapped on a
pipe, outputs that respect the umask, byte-reproducible weights, strict configs that still take
integers for floats."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.cli.bad_inputs.catalogue import World


def test_error_lines_are_not_wrapped_when_stderr_is_a_pipe(tmp_path: Path) -> None:
    deep = tmp_path / ("a-long-folder-name-" * 4) / "notes.txt"
    deep.parent.mkdir(parents=True)
    deep.write_text("hello")
    env = dict(os.environ, COLUMNS="40")
    proc = subprocess.run(
        [sys.executable, "-m", "mimic.cli", "inspect", str(deep)],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode == 1
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and str(deep) in lines[0] and "unknown recording format" in lines[0]


def test_outputs_respect_the_umask(world: World) -> None:
    mask = os.umask(0)
    os.umask(mask)
    for path in (world.ds, world.run):
        assert path.stat().st_mode & 0o777 == 0o777 & ~mask, path
    for path in (
        world.ds / "dataset.json",
        world.ds / "summary.json",
        world.run / "run.json",
        world.run / "weights.safetensors",
    ):
        assert path.stat().st_mode & 0o777 == 0o666 & ~mask, path


def test_safetensors_are_byte_reproducible(world: World, tmp_path: Path) -> None:
    from mimic.policies.checkpoint import WEIGHTS, load_checkpoint, save_checkpoint

    net, info, _ = load_checkpoint(world.run)
    blobs = set()
    for i in range(4):  # safetensors' own metadata order changes from call to call
        save_checkpoint(tmp_path / f"r{i}", net, info)
        blobs.add((tmp_path / f"r{i}" / WEIGHTS).read_bytes())
    assert len(blobs) == 1
    net2, _, _ = load_checkpoint(tmp_path / "r0")
    for (k, a), (_, b) in zip(net.state_dict().items(), net2.state_dict().items(), strict=True):
        assert (a == b).all(), k


def test_strict_configs_still_take_integers_for_floats(tmp_path: Path) -> None:
    from mimic.preprocess import load_session_config
    from mimic.robot import load_robot_config

    session = tmp_path / "s.toml"
    session.write_text("[resample]\nrate_hz = 50\n[split]\ndatum_xy = [1, 0]\n")
    cfg = load_session_config(session)
    assert cfg.resample.rate_hz == 50.0 and cfg.split.datum_xy == (1.0, 0.0)
    robot = tmp_path / "r.toml"
    robot.write_text("[limits]\nvelocity_deg_s = [180, 180, 180, 180, 180, 90]\n")
    assert load_robot_config(robot).limits.velocity_deg_s[-1] == 90.0
