"""Bad and hostile inputs through every command: a catalogue (issue 12), as data.

Every case builds its inputs in a folder of its own, runs one ``mimic`` command and asserts:

- the exit code;
- one line on stderr that starts with ``error:`` (or ``warning:`` for a case that goes on) and
  names the file / demo and the reason (every fragment of ``says`` on that same line, so a
  hard-wrapped message fails);
- no traceback;
- nothing half-written, nothing lost: every file that was in the case's folder (and in the shared
  fixtures) is still there, byte-identical, and no file appeared except the ``new`` ones (a good
  output of a run that covers several files).

Cases marked ``mem`` run ``python -m mimic.cli`` in a subprocess under ``RLIMIT_AS`` (a size taken
from the input that is not bounded before allocating fails there instead of swapping the machine;
the test process itself is not limited). Their stderr is a pipe, so they also check that error
lines are not wrapped when stderr is not a terminal.
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import typer.main
from typer.testing import CliRunner

from mimic.cli import app

MEM_LIMIT = 3 * 2**30  # address space of a `mem` case's subprocess (mimic + torch need < 1 GiB)


@dataclass
class World:
    """Shared inputs made once per module (never modified by a case: checked after each)."""

    root: Path
    bag: Path  # a 6-throw ROS 1 session
    csv: Path  # a 2-throw Motive CSV take
    c3d: Path  # a 2-throw C3D take
    ds: Path  # the dataset of ``bag``
    run: Path  # a tiny GRU trained on ``ds``
    plan: Path  # a Cartesian plan CSV (reference throw)
    traj: Path  # its TRAJ.json (retime)


@pytest.fixture(scope="module")
def world(tmp_path_factory: pytest.TempPathFactory) -> World:
    from mimic.mocap_sim import simulate_to_file
    from mimic.plan import read_plan_csv, write_plan_csv
    from mimic.policies import TrainConfig, train
    from mimic.preprocess import preprocess
    from mimic.robot import (
        load_robot_config,
        plan_trajectory,
        reference_throw,
        write_trajectory_json,
    )

    root = tmp_path_factory.mktemp("world")
    w = World(
        root=root,
        bag=root / "s.bag",
        csv=root / "take.csv",
        c3d=root / "take.c3d",
        ds=root / "ds",
        run=root / "run",
        plan=root / "plan.csv",
        traj=root / "traj.json",
    )
    simulate_to_file(w.bag, 6, seed=0, fmt="ros1")
    simulate_to_file(w.csv, 2, seed=1, fmt="motive-csv")
    simulate_to_file(w.c3d, 2, seed=2, fmt="c3d")
    preprocess([w.bag], out=w.ds, figures=False)
    train(w.ds, TrainConfig(model="gru", hidden=8, epochs=2), w.run, progress=False)
    write_plan_csv(reference_throw(), w.plan)
    traj = plan_trajectory(read_plan_csv(w.plan), load_robot_config(None))
    write_trajectory_json(traj, w.traj)
    return w


# --- helpers that make bad inputs -------------------------------------------------------------


def _copy(src: Path, dst: Path) -> Path:
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy2(src, dst)
    return dst


def _write(path: Path, text: str | bytes) -> Path:
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    return path


def _toml(d: Path, text: str, name: str = "cfg.toml") -> str:
    return str(_write(d / name, text))


def _bag_with(w: World, d: Path, name: str, change: Callable[[dict], None]) -> Path:
    """A copy of the session bag with its tracks changed by ``change(tracks by topic)``."""
    from mimic.recording import read_recording
    from mimic.recording.rosbag_write import write_bag

    rec = read_recording(w.bag)
    tracks = {t.topic or t.name: t for t in rec.bodies.values()}
    change(tracks)
    out = d / name
    write_bag(out, list(tracks.values()), fmt="ros1")
    return out


def _effector(tracks: dict):
    return next(t for k, t in tracks.items() if "TrashPickup" in k)


def _one_stamp(value: float | None = None, shift: float | None = None) -> Callable[[dict], None]:
    def change(tracks: dict) -> None:
        tr = _effector(tracks)
        k = len(tr.times) // 3
        tr.times[k] = value if value is not None else tr.times[k] + shift

    return change


def _zero_quaternions(tracks: dict) -> None:
    tr = _effector(tracks)
    tr.orientations[100:110] = 0.0


def _truncate(src: Path, dst: Path, frac: float) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * frac)])
    return dst


def _json_edit(src: Path, dst: Path, change: Callable[[dict], None]) -> Path:
    data = json.loads(src.read_text())
    change(data)
    dst.write_text(json.dumps(data))
    return dst


def _ds_with(w: World, d: Path, meta=None, steps=None) -> str:
    """A copy of the dataset with dataset.json changed by ``meta`` and steps by ``steps``."""
    ds = _copy(w.ds, d / "ds")
    if meta is not None:
        _json_edit(ds / "dataset.json", ds / "dataset.json", meta)
    if steps is not None:
        df = pd.read_parquet(ds / "steps.parquet")
        df = steps(df)
        df.to_parquet(ds / "steps.parquet", index=False)
    return str(ds)


def _all_val(new_id: str | None = None) -> Callable[[dict], None]:
    """dataset.json re-split: every kept demo in ``val`` (the id kept, or ``new_id``)."""

    def change(meta: dict) -> None:
        for demo in meta["demos"]:
            if demo.get("split") is not None:
                demo["split"] = "val"
        if new_id is not None:
            meta["dataset_id"] = new_id

    return change


def _other_session_ds(d: Path) -> str:
    """The dataset of another simulated session (other recording, other seed)."""
    from mimic.mocap_sim import simulate_to_file
    from mimic.preprocess import preprocess

    simulate_to_file(d / "other.bag", 4, seed=7, fmt="ros1")
    preprocess([d / "other.bag"], out=d / "other", figures=False)
    return str(d / "other")


def _demo_folder(d: Path, seed: int | None, quick: bool = True) -> str:
    """A demo folder as an earlier ``mimic demo`` left it: a session (a stand-in file) and its
    settings (``seed`` None: none recorded, as before they were)."""
    from dataclasses import asdict

    from mimic.end_to_end.demo import SETTINGS_FILE, DemoSettings

    out = d / "demo"
    (out / "sessions").mkdir(parents=True)
    (out / "sessions" / "compact.bag").write_bytes(b"an earlier demo's session")
    if seed is not None:
        settings = DemoSettings.quick(seed) if quick else DemoSettings(seed=seed)
        (out / SETTINGS_FILE).write_text(json.dumps(asdict(settings)))
    return str(out)


def _run_with(w: World, d: Path, info=None, weights: bytes | None = None) -> str:
    run = _copy(w.run, d / "run")
    if info is not None:
        _json_edit(run / "run.json", run / "run.json", info)
    if weights is not None:
        (run / "weights.safetensors").write_bytes(weights)
    return str(run)


def _plan_with(w: World, d: Path, change: Callable[[pd.DataFrame], pd.DataFrame]) -> str:
    df = change(pd.read_csv(w.plan))
    path = d / "plan.csv"
    df.to_csv(path, index=False)
    return str(path)


def _set(df: pd.DataFrame, row: int, col: str, value) -> pd.DataFrame:
    df = df.astype({col: object})
    df.loc[row, col] = value
    return df


def _time_jump(df: pd.DataFrame) -> pd.DataFrame:
    df.loc[len(df) - 1, "time"] = 1e6
    return df


def _traj_points(w: World, d: Path, n: int) -> str:
    """The world's TRAJ.json with ``n`` points at rest at 1 kHz (written as text, so a 3e6-point
    file, 156 MB, costs no memory here)."""
    data = json.loads(w.traj.read_text())
    data["points"] = ["@POINTS@"]
    head, tail = json.dumps(data).split('"@POINTS@"')
    out = d / "traj.json"
    with out.open("w") as f:
        f.write(head)
        f.write(
            ",".join(
                f'{{"positions":[0,0,0,0,0,0],"time_from_start":{i / 1000:.3f}}}' for i in range(n)
            )
        )
        f.write(tail)
    return str(out)


def _plan_argv(w: World, d: Path, robot_toml: str) -> list[str]:
    """``mimic plan`` of the world's plan with a robot.toml, writing TRAJ.json and URScript."""
    return [
        "plan",
        str(w.plan),
        "--out",
        str(d / "t.json"),
        "--urscript",
        str(d / "t.script"),
        "--config",
        _toml(d, robot_toml),
    ]


def _traj_with(w: World, d: Path, change: Callable[[dict], None]) -> str:
    return str(_json_edit(w.traj, d / "traj.json", change))


def _traj_fast(factor: float) -> Callable[[dict], None]:
    """The same joint path run ``factor`` times faster (breaks the stored velocity limits)."""

    def change(data: dict) -> None:
        for p in data["points"]:
            t = p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"]
            t /= factor
            p["time_from_start"] = {"sec": int(t), "nanosec": int(round((t - int(t)) * 1e9))}
            p["velocities"] = [v * factor for v in p["velocities"]]
            p["accelerations"] = [a * factor**2 for a in p.get("accelerations") or [0.0] * 6]
        rel = data["release"]
        for key in ("time", "open_time", "waypoint_time"):
            rel[key] /= factor
        data["duration"] /= factor

    return change


def _traj_time_jump(data: dict) -> None:
    data["points"][-1]["time_from_start"] = {"sec": 1_000_000, "nanosec": 0}


def _traj_limits(**limits) -> Callable[[dict], None]:
    def change(data: dict) -> None:
        data["robot_config"]["limits"].update(limits)

    return change


def _traj_release_far(data: dict) -> None:
    data["release"]["positions"] = [p + 1.0 for p in data["release"]["positions"]]


def _traj_no_release(data: dict) -> None:
    data["release"] = None


def _traj_saturating(data: dict) -> None:
    """A 0.1 s jerk of shoulder and elbow within the speed limits, with the stored acceleration
    limits raised to allow it: the joint torques could not give it (it saturated them in the
    simulation), and no arm may be asked for it: 92 rad/s^2 is past the 40 rad/s^2 ceiling, so
    the stored limits are refused before anything is simulated."""
    t_end, dq = 0.1, np.array([0.0, 0.16, -0.16, 0.0, 0.0, 0.0])
    t = np.linspace(0.0, t_end, 21)
    s = t / t_end
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    hd = (30 * s**2 - 60 * s**3 + 30 * s**4) / t_end
    q0 = np.array(data["points"][0]["positions"])
    times = [*t, t_end + 0.5]
    pos = [*(q0 + np.outer(h, dq)), q0 + dq]
    vel = [*np.outer(hd, dq), np.zeros(6)]
    data["points"] = [
        {
            "positions": list(map(float, p)),
            "velocities": list(map(float, v)),
            "accelerations": [0.0] * 6,
            "time_from_start": {"sec": 0, "nanosec": int(round(ti * 1e9))},
        }
        for ti, p, v in zip(times, pos, vel, strict=True)
    ]
    data["release"]["positions"] = (q0 + dq).tolist()
    data["robot_config"]["limits"]["acceleration_deg_s2"] = [1e5] * 6
    data["duration"] = times[-1]


def _user_folder(d: Path, name: str = "mine") -> str:
    f = d / name
    f.mkdir()
    (f / "thesis.tex").write_text("years of work\n")
    (f / "data.csv").write_text("1,2,3\n")
    return str(f)


def _spec(d: Path, text: str) -> str:
    return _toml(d, text, "spec.toml")


def _sweep_spec(w: World, extra: str = "", settings: str = 'model = "gru", epochs = 1') -> str:
    return (
        f'name = "t"\n[datasets.a]\npath = "{w.ds}"\n'
        f"[[groups]]\nsettings = {{ {settings} }}\n{extra}"
    )


def _named_dataset_spec(name: str) -> str:
    """A spec whose one (simulated) dataset is called ``name``."""
    return (
        f'name = "t"\n[datasets."{name}"]\nsimulate = {{ demos = 4, seed = 0 }}\n'
        '[[groups]]\nsettings = { model = "mlp", epochs = 1 }\n'
    )


def _results_csv(d: Path, text: str) -> str:
    return str(_write(d / "results.csv", text))


# --- the catalogue ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Case:
    id: str
    cmd: str
    setup: Callable[[World, Path], list[str]]  # -> argv after `mimic`; makes inputs in the folder
    code: int = 1
    says: tuple[str, ...] = ()  # fragments of the one error line (or of a warning when code 0)
    new: tuple[str, ...] = ()  # outputs that must appear (relative to the case folder)
    mem: bool = False  # run in a subprocess under RLIMIT_AS
    stdout: tuple[str, ...] = ()  # fragments of stdout (the good files of a batch)
    root: bool = True  # meaningful when run as root (False: permissions do not bind root)


C = Case
# fmt: off
CASES: list[Case] = [
    # --- inspect ------------------------------------------------------------------------------
    C("inspect-unknown-suffix", "inspect",
      lambda w, d: ["inspect", str(_write(d / "notes.txt", "hello"))],
      says=("notes.txt", "unknown recording format")),
    C("inspect-missing-file", "inspect",
      lambda w, d: ["inspect", str(d / "nope.bag")], says=("nope.bag", "no such")),
    C("inspect-truncated-bag", "inspect",
      lambda w, d: ["inspect", str(_truncate(w.bag, d / "cut.bag", 0.5))], says=("cut.bag",)),
    C("inspect-empty-csv", "inspect",
      lambda w, d: ["inspect", str(_write(d / "empty.csv", ""))], says=("empty.csv",)),
    C("inspect-binary-csv", "inspect",
      lambda w, d: ["inspect", str(_write(d / "bin.csv", bytes(range(256)) * 8))],
      says=("bin.csv",)),
    C("inspect-garbage-c3d", "inspect",
      lambda w, d: ["inspect", str(_write(d / "junk.c3d", b"\x00\x01garbage" * 50))],
      says=("junk.c3d",)),
    C("inspect-truncated-c3d", "inspect",
      lambda w, d: ["inspect", str(_truncate(w.c3d, d / "cut.c3d", 0.4))],
      says=("cut.c3d", "frames")),
    # a crafted C3D made ezc3d crash the process (rc 139 / 135, issue 21): one error line now
    C("inspect-c3d-rotation-start-zero-cut", "inspect",
      lambda w, d: ["inspect", str(_rotation_zero(w, d, 0.5))],
      says=("rot0.c3d", "c3d"), mem=True),
    C("inspect-c3d-data-start-zero", "inspect",
      lambda w, d: ["inspect", str(_header_word(w, d, 8, 0))],
      says=("hdr.c3d", "DATA_START"), mem=True),
    C("inspect-c3d-param-block-in-header", "inspect",
      lambda w, d: ["inspect", str(_header_byte(w, d, 0, 1))],
      says=("hdr.c3d", "parameter section"), mem=True),
    # sizes from a header or a stamp are bounded before allocating (issue 21)
    C("inspect-bag-stamp-shifted-1e7", "inspect",
      lambda w, d: ["inspect", str(_bag_with(w, d, "j.bag", _one_stamp(shift=1e7)))],
      code=0, new=("j.bag",), mem=True),
    C("inspect-motive-frame-2e9", "inspect",
      lambda w, d: ["inspect", str(_motive_frame(w, d, 2_000_000_000))],
      code=0, mem=True),
    C("inspect-folder-not-a-bag", "inspect",
      lambda w, d: ["inspect", _user_folder(d)], says=("mine",)),
    C("inspect-batch-one-bad", "inspect",
      lambda w, d: ["inspect", str(_write(d / "bad.bag", b"not a bag")), str(w.csv)],
      says=("bad.bag",), stdout=("Bottle",)),
    C("inspect-zero-quaternions-not-tracked", "inspect",
      lambda w, d: ["inspect", "--json", str(_bag_with(w, d, "zq.bag", _zero_quaternions))],
      code=0, new=("zq.bag",), stdout=('"nan": 10',)),
    # --- simulate -----------------------------------------------------------------------------
    C("simulate-camera-rate-huge", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "1e7"],
      says=("camera_rate_hz", "10000000"), mem=True),
    C("simulate-camera-rate-zero", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "0"], says=("camera",)),
    C("simulate-camera-rate-nan", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--camera-rate", "nan"], says=("camera",)),
    C("simulate-demos-huge", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--demos", "100000000"],
      says=("--demos", "100000000"), mem=True),
    C("simulate-exists-no-force", "simulate",
      lambda w, d: ["simulate", str(_copy(w.bag, d / "s.bag"))], says=("s.bag", "--force")),
    C("simulate-force-over-user-file", "simulate",
      lambda w, d: ["simulate", str(_write(d / "notes.csv", "my notes\n")), "--force"],
      says=("notes.csv", "not a recording")),
    C("simulate-force-over-user-folder", "simulate",
      lambda w, d: ["simulate", _user_folder(d), "--force"], says=("mine", "not a recording")),
    C("simulate-bad-drag-k", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--drag-k", "abc"], says=("--drag-k", "abc")),
    C("simulate-bad-datum", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--datum", "1,2,3"], says=("--datum",)),
    C("simulate-bad-format", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--format", "vhs"], says=("vhs",)),
    C("simulate-bad-style", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--style", "sideways"], says=("sideways",)),
    C("simulate-bad-family", "simulate",
      lambda w, d: ["simulate", str(d / "s.bag"), "--family", "nope"], says=("nope",)),
    # --- preprocess ---------------------------------------------------------------------------
    C("preprocess-out-exists", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(_copy(w.ds, d / "ds"))],
      says=("ds", "already exists", "--overwrite")),
    C("preprocess-overwrite-user-folder", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", _user_folder(d), "--overwrite"],
      says=("mine", "not a mimic dataset")),
    C("preprocess-overwrite-the-recording", "preprocess",
      lambda w, d: ["preprocess", str(_copy(w.bag, d / "s.bag")), "--out", str(d / "s.bag"),
                    "--overwrite"],
      says=("s.bag", "input")),
    C("preprocess-overwrite-cwd-with-the-recording", "preprocess",
      lambda w, d: ["preprocess", str(_copy(w.bag, d / "s.bag")), "--out", str(d),
                    "--overwrite"],
      says=("s.bag", "holds the input")),
    C("preprocess-overwrite-a-file", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(_write(d / "x.json", "{}")),
                    "--overwrite"],
      says=("x.json", "not a mimic dataset")),
    C("preprocess-config-directory", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config", str(d)],
      says=("config",)),
    C("preprocess-config-binary", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    str(_write(d / "c.toml", bytes(range(256))))],
      says=("c.toml",)),
    C("preprocess-config-missing", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    str(d / "none.toml")],
      says=("none.toml", "no such")),
    C("preprocess-config-typo", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[resample]\nrate_hx = 100\n")],
      says=("cfg.toml", "rate_hx")),
    C("preprocess-rate-true", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[resample]\nrate_hz = true\n")],
      says=("cfg.toml", "rate_hz")),
    C("preprocess-rate-string", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, '[resample]\nrate_hz = "100"\n')],
      says=("cfg.toml", "rate_hz")),
    C("preprocess-rate-inf", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[resample]\nrate_hz = inf\n")],
      says=("cfg.toml", "rate_hz")),
    C("preprocess-rate-huge", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[resample]\nrate_hz = 1e9\n")],
      says=("cfg.toml", "rate_hz")),
    C("preprocess-max-throw-inf", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[events]\nmax_throw_s = inf\n")],
      says=("cfg.toml", "max_throw_s")),
    C("preprocess-drag-inf", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[target]\ndrag_k = inf\n")],
      says=("cfg.toml", "drag_k")),
    C("preprocess-gravity-nan", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[events]\ngravity = nan\n")],
      says=("cfg.toml", "gravity")),
    C("preprocess-z-up-string", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, '[bodies]\nz_up = "yes"\n')],
      says=("cfg.toml", "z_up")),
    C("preprocess-missing-body", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, '[bodies]\neffector = "/nope"\n'), "--no-figures"],
      code=0, says=("s.bag", "not found", "inferred"), new=("o",)),
    C("preprocess-no-demo-kept", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(d / "o"), "--config",
                    _toml(d, "[split]\ndatum_xy = [5.0, 5.0]\n")],
      says=("s.bag", "datum_xy")),
    C("preprocess-all-files-bad", "preprocess",
      lambda w, d: ["preprocess", str(_write(d / "a.bag", b"junk")),
                    str(_write(d / "b.csv", "x\n")), "--out", str(d / "o")],
      says=("a.bag", "b.csv", "no recording could be read")),
    C("preprocess-batch-one-bad", "preprocess",
      lambda w, d: ["preprocess", str(_truncate(w.bag, d / "cut.bag", 0.3)), str(w.bag),
                    "--out", str(d / "o"), "--no-figures"],
      code=0, says=("cut.bag", "file skipped"), new=("o",), stdout=("1 of 2 files skipped",)),
    C("preprocess-batch-crafted-c3d", "preprocess",
      lambda w, d: ["preprocess", str(_rotation_zero(w, d, 0.5)), str(w.bag),
                    "--out", str(d / "o"), "--no-figures"],
      code=0, says=("rot0.c3d", "file skipped"), new=("o",), stdout=("1 of 2 files skipped",),
      mem=True),
    C("preprocess-millimetres", "preprocess",
      lambda w, d: ["preprocess", str(_bag_with(w, d, "mm.bag", _scale(1000.0))),
                    "--out", str(d / "o")],
      says=("mm.bag", "millimetres")),
    C("preprocess-motive-units-line-wrong", "preprocess",
      lambda w, d: ["preprocess", str(_motive_units_lie(w, d)), "--out", str(d / "o")],
      says=("lie.csv", "millimetres")),
    C("preprocess-duplicate-stems", "preprocess",
      lambda w, d: ["preprocess", str(_copy(w.bag, d / "s.bag")), str(w.bag), "--out",
                    str(d / "o")],
      says=("stem",)),
    C("preprocess-stamp-zero", "preprocess",
      lambda w, d: ["preprocess", str(_bag_with(w, d, "z.bag", _one_stamp(value=0.0))),
                    "--out", str(d / "o"), "--no-figures"],
      code=0, says=("z.bag", "dropped"), new=("z.bag", "o"), mem=True),
    C("preprocess-stamp-jump", "preprocess",
      lambda w, d: ["preprocess", str(_bag_with(w, d, "j.bag", _one_stamp(shift=1e6))),
                    "--out", str(d / "o"), "--no-figures"],
      code=0, says=("j.bag", "dropped"), new=("j.bag", "o"), mem=True),
    C("preprocess-read-only-out", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(_read_only(d) / "o")],
      says=("ro", "not writable"), root=False),
    C("preprocess-out-under-a-file", "preprocess",
      lambda w, d: ["preprocess", str(w.bag), "--out", str(_write(d / "f", "x") / "o")],
      says=("f",)),
    # --- train --------------------------------------------------------------------------------
    C("train-hidden-huge", "train",
      lambda w, d: ["train", str(w.ds), "--hidden", "200000", "--epochs", "1",
                    "--out", str(d / "r")],
      says=("hidden", "200000"), mem=True),
    # an existing run is replaced only with --overwrite (it would lose its evaluation, issue 21)
    C("train-out-existing-run", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "1", "--out", str(_copy(w.run, d / "r"))],
      says=("already exists", "--overwrite")),
    C("train-hidden-zero", "train",
      lambda w, d: ["train", str(w.ds), "--hidden", "0", "--out", str(d / "r")],
      says=("hidden",)),
    C("train-epochs-zero", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "0", "--out", str(d / "r")],
      says=("epochs",)),
    C("train-lr-nan", "train",
      lambda w, d: ["train", str(w.ds), "--lr", "nan", "--out", str(d / "r")], says=("lr",)),
    C("train-model-unknown", "train",
      lambda w, d: ["train", str(w.ds), "--model", "transformer9", "--out", str(d / "r")],
      says=("transformer9",)),
    C("train-out-user-folder", "train",
      lambda w, d: ["train", str(w.ds), "--epochs", "1", "--out", _user_folder(d)],
      says=("mine", "not a mimic run")),
    C("train-out-the-dataset", "train",
      lambda w, d: ["train", (ds := str(_copy(w.ds, d / "ds"))), "--epochs", "1", "--out", ds],
      says=("ds", "is the input")),
    C("train-out-a-file", "train",
      lambda w, d: ["train", str(w.ds), "--out", str(_write(d / "r.txt", "x"))],
      says=("r.txt", "not a mimic run")),
    C("train-dataset-missing", "train",
      lambda w, d: ["train", str(d / "nods"), "--out", str(d / "r")], says=("nods",)),
    C("train-dataset-not-a-dataset", "train",
      lambda w, d: ["train", _user_folder(d), "--out", str(d / "r")],
      says=("mine", "not a mimic dataset")),
    C("train-dataset-json-corrupt", "train",
      lambda w, d: ["train", _ds_corrupt_json(w, d), "--out", str(d / "r")],
      says=("dataset.json",)),
    C("train-dataset-no-demos", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.pop("demos")), "--out",
                    str(d / "r")],
      says=("dataset.json", "demos")),
    C("train-dataset-no-id", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.pop("dataset_id")), "--out",
                    str(d / "r")],
      says=("dataset.json", "dataset_id")),
    C("train-dataset-schema-version", "train",
      lambda w, d: ["train", _ds_with(w, d, meta=lambda m: m.update(schema_version=99)),
                    "--out", str(d / "r")],
      says=("dataset.json", "schema_version")),
    C("train-steps-missing-column", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: s.drop(columns=["qw"])),
                    "--out", str(d / "r")],
      says=("steps.parquet", "qw")),
    C("train-steps-text-cell", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=_text_cell),
                    "--out", str(d / "r")],
      says=("steps.parquet", "x")),
    C("train-steps-nan", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: _set(s, 5, "y", np.nan)),
                    "--out", str(d / "r")],
      says=("steps.parquet", "NaN")),
    C("train-steps-row-lost", "train",
      lambda w, d: ["train", _ds_with(w, d, steps=lambda s: s.drop(index=7)), "--out",
                    str(d / "r")],
      says=("steps.parquet", "rows lost")),
    C("train-steps-missing", "train",
      lambda w, d: ["train", _ds_no_steps(w, d), "--out", str(d / "r")],
      says=("steps.parquet", "missing")),
    # --- rollout ------------------------------------------------------------------------------
    C("rollout-steps-huge", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--steps",
                    "100000000", "--out", str(d / "p.csv")],
      says=("--steps", "100000000"), mem=True),
    C("rollout-steps-negative", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--steps", "-3",
                    "--out", str(d / "p.csv")],
      says=("steps",)),
    C("rollout-target-far", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "1e6", "0", "-1", "--out",
                    str(d / "p.csv")],
      says=("target", "training", "--force")),
    C("rollout-target-far-forced", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "20", "0", "-1", "--force", "--out",
                    str(d / "p.csv")],
      code=0, says=("target", "training"), new=("p.csv",)),
    C("rollout-target-a-little-outside", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", *_just_outside(w), "--out",
                    str(d / "p.csv")],
      code=0, says=("target", "training"), new=("p.csv",)),
    C("rollout-target-nan", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "nan", "0", "-1", "--out",
                    str(d / "p.csv")],
      says=("target",)),
    C("rollout-zero-quaternion", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0",
                    "--start-orientation", "0", "0", "0", "0", "--out", str(d / "p.csv")],
      says=("orientation",)),
    C("rollout-out-is-a-folder", "rollout",
      lambda w, d: ["rollout", str(w.run), "--target", "-1.6", "0.1", "-1.0", "--out",
                    _user_folder(d)],
      says=("mine", "folder")),
    C("rollout-run-missing", "rollout",
      lambda w, d: ["rollout", str(d / "norun"), "--target", "-1.6", "0.1", "-1.0", "--out",
                    str(d / "p.csv")],
      says=("norun",)),
    C("rollout-run-json-corrupt", "rollout",
      lambda w, d: ["rollout", _run_corrupt_json(w, d), "--target", "-1.6", "0.1", "-1.0",
                    "--out", str(d / "p.csv")],
      says=("run.json", "corrupt")),
    C("rollout-run-format-version", "rollout",
      lambda w, d: ["rollout", _run_with(w, d, info=lambda i: i.update(format_version=7)),
                    "--target", "-1.6", "0.1", "-1.0", "--out", str(d / "p.csv")],
      says=("run.json", "version")),
    C("rollout-weights-pickled", "rollout",
      lambda w, d: ["rollout", _run_with(w, d, weights=_pickle_bytes()), "--target", "-1.6",
                    "0.1", "-1.0", "--out", str(d / "p.csv")],
      says=("weights.safetensors",)),
    C("rollout-weights-missing", "rollout",
      lambda w, d: ["rollout", _run_no_weights(w, d), "--target", "-1.6", "0.1", "-1.0",
                    "--out", str(d / "p.csv")],
      says=("weights.safetensors", "missing")),
    # --- evaluate -----------------------------------------------------------------------------
    C("evaluate-run-missing", "evaluate",
      lambda w, d: ["evaluate", str(d / "norun"), "--dataset", str(w.ds)], says=("norun",)),
    C("evaluate-dataset-missing", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(d / "nods")], says=("nods",)),
    C("evaluate-dataset-not-a-dataset", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _user_folder(d)],
      says=("mine", "dataset")),
    C("evaluate-bad-split", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--split", "test"],
      says=("test",)),
    # the dataset and split are checked against run.json (issue 21, item 9)
    C("evaluate-val-resplit-same-id", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _ds_with(w, d, meta=_all_val())],
      says=("ds", "'val' demonstrations", "training demonstrations", "train_demos", "--split all")),
    C("evaluate-val-resplit-new-id", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset",
                    _ds_with(w, d, meta=_all_val(new_id="0123456789abcdef"))],
      says=("ds", "training demonstrations", "train_demos")),
    C("evaluate-resplit-split-all", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset",
                    _ds_with(w, d, meta=_all_val(new_id="0123456789abcdef")), "--split", "all"],
      code=0, says=("ds", "0123456789abcdef", "not the one", "run", "another dataset's 'all'"),
      new=("ds",)),
    C("evaluate-another-sessions-dataset", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", _other_session_ds(d)],
      code=0, says=("other", "is not the one", "run", "not the run's val metrics"),
      new=("other", "other.bag", "other.bag.truth.json")),
    C("evaluate-out-is-a-folder", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--out", _user_folder(d)],
      says=("mine", "folder")),
    C("evaluate-csv-beside-is-a-folder", "evaluate",
      lambda w, d: ["evaluate", str(w.run), "--dataset", str(w.ds), "--out",
                    str(Path(_user_folder(d, "m_per_demo.csv")).with_name("m.json"))],
      says=("m_per_demo.csv", "folder")),
    # --- sweep --------------------------------------------------------------------------------
    C("sweep-spec-missing", "sweep",
      lambda w, d: ["sweep", str(d / "none.toml"), "--out", str(d / "o")],
      says=("none.toml",)),
    C("sweep-spec-typo", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, extra="gird = { hidden = [8] }\n")),
                    "--out", str(d / "o")],
      says=("spec.toml", "gird")),
    C("sweep-epochs-text", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, settings='model = "gru", epochs = "three"')),
                    "--out", str(d / "o")],
      says=("spec.toml", "epochs")),
    C("sweep-unknown-setting", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, settings='model = "gru", hiden = 8')),
                    "--out", str(d / "o")],
      says=("hiden",)),
    C("sweep-spec-nested-too-deeply", "sweep",
      lambda w, d: ["sweep", _spec(d, "a = " + "[" * 3000 + "1" + "]" * 3000 + "\n"), "--out",
                    str(d / "o")],
      says=("spec.toml", "nested too deeply")),
    C("sweep-grid-a-million-runs", "sweep",
      lambda w, d: ["sweep", _spec(d, _sweep_spec(w, extra="grid = { seed = ["
                                                   + ", ".join(map(str, range(1000)))
                                                   + "], hidden = ["
                                                   + ", ".join(map(str, range(8, 1008)))
                                                   + "] }\n")), "--out", str(d / "o")],
      says=("spec.toml", "1e+06 runs", "100000"), mem=True),
    C("sweep-spec-binary", "sweep",
      lambda w, d: ["sweep", str(_write(d / "spec.toml", bytes(range(256)))), "--out",
                    str(d / "o")],
      says=("spec.toml",)),
    # names from a spec are single path components: nothing is written outside --out (issue 21)
    C("sweep-dataset-name-climbs-out", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec("../../../X")), "--out",
                    str(d / "o")],
      says=("spec.toml", "../../../X", "path separator")),
    C("sweep-dataset-name-absolute", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec(str(d / "abs"))), "--out",
                    str(d / "o")],
      says=("spec.toml", "dataset name", "path separator")),
    C("sweep-dataset-name-dotdot", "sweep",
      lambda w, d: ["sweep", _spec(d, _named_dataset_spec("..")), "--out", str(d / "o")],
      says=("spec.toml", "'..'", "starts with")),
    # --- report -------------------------------------------------------------------------------
    C("report-missing", "report",
      lambda w, d: ["report", str(d / "nosweep")], says=("nosweep",)),
    C("report-no-metric-columns", "report",
      lambda w, d: ["report", _results_csv(d, "run_id,status\na,ok\n"), "--out", str(d / "r")],
      says=("results.csv",)),
    C("report-empty-table", "report",
      lambda w, d: ["report", _results_csv(d, ""), "--out", str(d / "r")],
      says=("results.csv",)),
    C("report-unknown-metric", "report",
      lambda w, d: ["report", _results_csv(d, "run_id,status\na,ok\n"), "--metric", "vibes",
                    "--out", str(d / "r")],
      says=()),
    # --- place --------------------------------------------------------------------------------
    C("place-missing-dataset", "place",
      lambda w, d: ["place", str(d / "nods"), "--no-check"], says=("nods",)),
    C("place-not-a-dataset", "place",
      lambda w, d: ["place", _user_folder(d), "--no-check"], says=("dataset",)),
    C("place-out-is-a-folder", "place",
      lambda w, d: ["place", str(w.ds), "--out", _user_folder(d)], says=("mine", "folder")),
    # --- plan ---------------------------------------------------------------------------------
    C("plan-time-jump", "plan",
      lambda w, d: ["plan", _plan_with(w, d, _time_jump), "--method", "exact",
                    "--out", str(d / "t.json")],
      says=("plan.csv", "time"), mem=True),
    C("plan-time-jump-retime", "plan",
      lambda w, d: ["plan", _plan_with(w, d, _time_jump), "--out", str(d / "t.json")],
      says=("plan.csv", "time"), mem=True),
    C("plan-text-cell", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 3, "x", "oops")),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "x")),
    C("plan-nan-cell", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 3, "qw", np.nan)),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "NaN")),
    C("plan-missing-column", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: df.drop(columns=["release"])),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "release")),
    C("plan-one-row", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: df.iloc[:1]), "--out",
                    str(d / "t.json")],
      says=("plan.csv", "two waypoints")),
    C("plan-times-not-increasing", "plan",
      lambda w, d: ["plan", _plan_with(w, d, lambda df: _set(df, 5, "time", 0.0)),
                    "--out", str(d / "t.json")],
      says=("plan.csv", "time")),
    C("plan-binary", "plan",
      lambda w, d: ["plan", str(_write(d / "plan.csv", bytes(range(256)) * 4)), "--out",
                    str(d / "t.json")],
      says=("plan.csv",)),
    C("plan-velocity-nan", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\nvelocity_deg_s = [nan, 180, 180, 180, 180, 180]\n")],
      says=("cfg.toml", "velocity_deg_s")),
    C("plan-velocity-text", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, '[limits]\nvelocity_deg_s = ["180", 180, 180, 180, 180, 180]\n')],
      says=("cfg.toml", "velocity_deg_s")),
    C("plan-check-rate-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\ncheck_rate_hz = 1e9\n")],
      says=("cfg.toml", "check_rate_hz"), mem=True),
    C("plan-check-rate-tiny", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[limits]\ncheck_rate_hz = 1e-3\n")],
      says=("cfg.toml", "check_rate_hz")),
    C("plan-controller-rate-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[controller]\nrate_hz = 1e9\n")],
      says=("cfg.toml", "rate_hz"), mem=True),
    C("plan-release-tolerance-huge", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config",
                    _toml(d, "[release]\ntolerance_rad = 1e9\n")],
      says=("cfg.toml", "tolerance")),
    C("plan-config-directory", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--config", str(d)],
      says=("config",)),
    C("plan-bad-method", "plan",
      lambda w, d: ["plan", str(w.plan), "--method", "yolo", "--out", str(d / "t.json")],
      says=("yolo",)),
    C("plan-out-is-a-folder", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", _user_folder(d)], says=("mine", "folder")),
    C("plan-urscript-is-a-folder", "plan",
      lambda w, d: ["plan", str(w.plan), "--out", str(d / "t.json"), "--urscript",
                    _user_folder(d)],
      says=("mine", "folder")),
    # the arm's own limits bound every exported program (issue 21, item 3): nothing written
    C("plan-limits-raised-past-the-arm", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nvelocity_deg_s = [291, 291, 291, 291, 291, 291]\n"),
      says=("cfg.toml", "limits.velocity_deg_s[0]", "291 deg/s", "UR5e's datasheet 180 deg/s")),
    C("plan-joint-range-raised-for-a-1116-deg-base-move", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nposition_lower_deg = [-1200, -360, -180, -360, "
                              "-360, -360]\nposition_upper_deg = [1200, 360, 180, 360, 360, 360]\n"
                              "[placement]\nstart_joints_deg = [1116, -60, 108, 120, 90, 0]\n"),
      says=("cfg.toml", "limits.position_upper_deg[0]", "1200 deg", "datasheet 360 deg")),
    C("plan-start-1116-deg-outside-the-range", "plan",
      lambda w, d: _plan_argv(w, d, "[placement]\nstart_joints_deg = [1116, -60, 108, 120, 90, 0]"
                              "\n"),
      says=("cfg.toml", "placement.start_joints_deg[0]", "1116 deg", "[-360, 360]")),
    C("plan-movej-a1000-v1000", "plan",
      lambda w, d: _plan_argv(w, d, "[controller]\napproach_speed_rad_s = 1000\n"
                              "approach_acceleration_rad_s2 = 1000\n"),
      says=("cfg.toml", "approach_speed_rad_s = 1000", "approach_acceleration_rad_s2 = 1000")),
    C("plan-acceleration-raised-past-the-ceiling", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\nacceleration_deg_s2 = [1e5, 300, 300, 300, 300, 300]"
                              "\n"),
      says=("cfg.toml", "limits.acceleration_deg_s2[0]", "100000 deg/s^2", "ceiling 2291.83")),
    C("plan-tool-speed-raised", "plan",
      lambda w, d: _plan_argv(w, d, "[limits]\ntool_speed = 9\n"),
      says=("cfg.toml", "limits.tool_speed = 9 m/s", "5 m/s")),
    C("plan-ur10e-at-ur5e-speeds", "plan",
      lambda w, d: _plan_argv(w, d, '[robot]\narm = "ur10e"\n[limits]\n'
                              "velocity_deg_s = [180, 180, 180, 180, 180, 180]\n"),
      says=("cfg.toml", "velocity_deg_s[0]", "UR10e's datasheet 120 deg/s")),
    C("plan-servoj-period-below-a-control-cycle", "plan",
      lambda w, d: _plan_argv(w, d, "[controller]\nrate_hz = 2000\n"),
      says=("cfg.toml", "controller.rate_hz = 2000", "500 Hz")),
    C("plan-missing-file", "plan",
      lambda w, d: ["plan", str(d / "none.csv"), "--out", str(d / "t.json")],
      says=("none.csv",)),
    # --- sim-throw ----------------------------------------------------------------------------
    C("sim-throw-time-jump", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_time_jump)],
      says=("traj.json",), mem=True),
    C("sim-throw-3x-speed", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_fast(3.3)), "--out", str(d / "r.json")],
      says=("traj.json", "velocity")),
    C("sim-throw-beyond-the-robot", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_fast_with_limits), "--out",
                    str(d / "r.json")],
      says=("traj.json", "UR5e")),
    C("sim-throw-stored-limits-raised", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_limits(velocity_deg_s=[291.0] * 6)),
                    "--out", str(d / "r.json")],
      says=("traj.json", "robot_config.limits.velocity_deg_s[0]", "291 deg/s", "datasheet 180")),
    C("sim-throw-3e6-points", "sim-throw",
      lambda w, d: ["sim-throw", _traj_points(w, d, 3_000_000), "--out", str(d / "r.json")],
      says=("traj.json", "MiB", "64 MiB", "50000 points"), mem=True),
    C("sim-throw-60000-points", "sim-throw",
      lambda w, d: ["sim-throw", _traj_points(w, d, 60_000), "--out", str(d / "r.json")],
      says=("traj.json", "60000 points", "bound of 50000 points"), mem=True),
    C("sim-throw-nan-limit", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_limits(
          velocity_deg_s=[float("nan")] * 6)), "--out", str(d / "r.json")],
      says=("traj.json", "limits")),
    C("sim-throw-torque-saturating-jerk", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_saturating), "--out", str(d / "r.json")],
      says=("traj.json", "robot_config.limits.acceleration_deg_s2[0]", "ceiling 2291.83")),
    C("sim-throw-trigger-never-fires", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_release_far), "--out",
                    str(d / "r.json")],
      says=("trigger", "r.json"), new=("r.json",)),
    C("sim-throw-no-release", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, _traj_no_release), "--out",
                    str(d / "r.json")],
      says=("traj.json", "release")),
    C("sim-throw-version", "sim-throw",
      lambda w, d: ["sim-throw", _traj_with(w, d, lambda t: t.update(version=42))],
      says=("traj.json", "version")),
    C("sim-throw-not-json", "sim-throw",
      lambda w, d: ["sim-throw", str(_write(d / "traj.json", b"\x89PNG\x00\xff" * 20))],
      says=("traj.json",)),
    C("sim-throw-missing", "sim-throw",
      lambda w, d: ["sim-throw", str(d / "none.json")], says=("none.json",)),
    C("sim-throw-out-is-a-folder", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--out", _user_folder(d)], says=("mine", "folder")),
    C("sim-throw-negative-delay", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--gripper-delay", "-1"],
      says=("--gripper-delay",)),
    C("sim-throw-target-nan", "sim-throw",
      lambda w, d: ["sim-throw", str(w.traj), "--target", "nan", "0", "0"], says=("target",)),
    # --- export -------------------------------------------------------------------------------
    C("export-a-plan-csv", "export",
      lambda w, d: ["export", str(w.plan), "--out", str(d / "lr")],
      says=("not a mimic dataset", "Cartesian plan CSV")),
    C("export-missing", "export",
      lambda w, d: ["export", str(d / "none"), "--out", str(d / "lr")], says=("none", "no such")),
    C("export-unknown-format", "export",
      lambda w, d: ["export", str(w.ds), "--format", "rlds", "--out", str(d / "lr")],
      says=("--format", "lerobot")),
    C("export-over-a-user-folder", "export",
      lambda w, d: ["export", str(w.ds), "--out", _user_folder(d)],
      says=("mine", "not a LeRobot dataset")),
    C("export-into-the-dataset", "export",
      lambda w, d: ["export", str(w.ds), "--out", str(w.ds)], says=("is the input",)),
    # --- view ---------------------------------------------------------------------------------
    C("view-a-plan-csv", "view",
      lambda w, d: ["view", str(w.plan), "--out", str(d / "p.rrd")],
      says=("Cartesian plan CSV", "`mimic view` shows")),
    C("view-missing", "view",
      lambda w, d: ["view", str(d / "none.json"), "--out", str(d / "p.rrd")],
      says=("none.json", "no such")),
    C("view-out-not-rrd", "view",
      lambda w, d: ["view", str(w.traj), "--out", str(d / "t.txt")], says=("t.txt", ".rrd")),
    C("view-out-is-a-folder", "view",
      lambda w, d: ["view", str(w.traj), "--out", _user_folder(d, "mine.rrd")],
      says=("mine.rrd", "folder")),
    # --- demo ---------------------------------------------------------------------------------
    C("demo-out-a-file", "demo",
      lambda w, d: ["demo", "--quick", "--out", str(_write(d / "demo-out", "x"))],
      says=("demo-out", "not a mimic demo folder")),
    C("demo-out-under-a-file", "demo",
      lambda w, d: ["demo", "--quick", "--out", str(_write(d / "f", "x") / "sub")],
      says=("f",)),
    C("demo-out-another-seeds-demo", "demo",
      lambda w, d: ["demo", "--quick", "--seed", "3", "--out", _demo_folder(d, seed=0)],
      says=("demo", "other settings", "seed 0 (asked 3)", "another --out")),
    C("demo-out-quick-over-a-full-demo", "demo",
      lambda w, d: ["demo", "--quick", "--out", _demo_folder(d, seed=0, quick=False)],
      says=("demo", "other settings", "compact_demos 50 (asked 24)")),
    C("demo-out-older-demo-without-settings", "demo",
      lambda w, d: ["demo", "--quick", "--out", _demo_folder(d, seed=None)],
      says=("demo", "settings unknown", "another --out")),
    C("demo-out-user-folder", "demo",
      lambda w, d: ["demo", "--quick", "--out", _user_folder(d)],
      says=("mine", "not a mimic demo")),
]
# fmt: on


# --- case helpers that need a name (used above) ----------------------------------------------


def _scale(factor: float) -> Callable[[dict], None]:
    def change(tracks: dict) -> None:
        for tr in tracks.values():
            tr.positions *= factor

    return change


def _motive_frame(w: World, d: Path, frame: int) -> Path:
    """The Motive take with one data row's frame number set to ``frame``."""
    lines = w.csv.read_text().split("\n")
    row = next(i for i, ln in enumerate(lines) if ln.startswith("Frame,")) + 10
    cells = lines[row].split(",")
    cells[0] = str(frame)
    lines[row] = ",".join(cells)
    return _write(d / "frame.csv", "\n".join(lines))


def _rotation_zero(w: World, d: Path, frac: float) -> Path:
    """The C3D take with ROTATION:DATA_START = 0, cut to ``frac`` of its length."""
    from tests.helpers.c3d_bytes import cut, set_int_parameter

    return cut(set_int_parameter(w.c3d, d / "rot0.c3d", "ROTATION", "DATA_START", 0), frac)


def _header_word(w: World, d: Path, word: int, value: int) -> Path:
    """The C3D take with header word ``word`` (zero-based 16-bit words) set to ``value``."""
    data = bytearray(w.c3d.read_bytes())
    data[2 * word : 2 * word + 2] = value.to_bytes(2, "little")
    return _write(d / "hdr.c3d", bytes(data))


def _header_byte(w: World, d: Path, index: int, value: int) -> Path:
    data = bytearray(w.c3d.read_bytes())
    data[index] = value
    return _write(d / "hdr.c3d", bytes(data))


def _motive_units_lie(w: World, d: Path) -> Path:
    """The Motive take with millimetre numbers under a header that says Meters."""
    from mimic.recording import read_recording
    from mimic.recording.motive_csv import write_motive_csv

    rec = read_recording(w.csv)
    tracks = list(rec.bodies.values())
    for tr in tracks:
        tr.positions *= 1000.0
    path = d / "lie.csv"
    write_motive_csv(path, tracks, frame_rate=120.0)
    return path


def _text_cell(df: pd.DataFrame) -> pd.DataFrame:
    df["x"] = df["x"].astype(str)
    df.loc[5, "x"] = "oops"
    return df


def _read_only(d: Path) -> Path:
    ro = d / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    return ro


def _ds_corrupt_json(w: World, d: Path) -> str:
    ds = _copy(w.ds, d / "ds")
    (ds / "dataset.json").write_text('{"format": "mimic-dataset", ')
    return str(ds)


def _ds_no_steps(w: World, d: Path) -> str:
    ds = _copy(w.ds, d / "ds")
    (ds / "steps.parquet").unlink()
    return str(ds)


def _run_corrupt_json(w: World, d: Path) -> str:
    run = _copy(w.run, d / "run")
    (run / "run.json").write_text("{not json")
    return str(run)


def _run_no_weights(w: World, d: Path) -> str:
    run = _copy(w.run, d / "run")
    (run / "weights.safetensors").unlink()
    return str(run)


def _pickle_bytes() -> bytes:
    import pickle

    return pickle.dumps({"weight": [1.0, 2.0]})


def _just_outside(w: World) -> list[str]:
    info = json.loads((w.run / "run.json").read_text())["rollout_defaults"]
    lo, hi = np.array(info["target_min"]), np.array(info["target_max"])
    t = (lo + hi) / 2
    t[0] = hi[0] + 0.2
    return [f"{v:.4f}" for v in t]


def _traj_fast_with_limits(data: dict) -> None:
    """3.3x too fast, with the stored limits raised to match: the UR5e's own still refuse it."""
    _traj_fast(3.3)(data)
    data["robot_config"]["limits"]["velocity_deg_s"] = [1000.0] * 6
    data["robot_config"]["limits"]["acceleration_deg_s2"] = [1e5] * 6


# --- running a case ---------------------------------------------------------------------------


def _snapshot(root: Path) -> dict[str, str]:
    """relative path -> sha256 of every file (folders as '<dir>')."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        out[rel] = "<dir>" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def _run_subprocess(argv: list[str], cwd: Path) -> tuple[int, str, str]:
    def limit() -> None:  # runs in the child only
        resource.setrlimit(resource.RLIMIT_AS, (MEM_LIMIT, MEM_LIMIT))

    env = dict(os.environ, COLUMNS="60")  # a narrow terminal width must not wrap error lines
    proc = subprocess.run(
        [sys.executable, "-m", "mimic.cli", *argv],
        cwd=cwd,
        capture_output=True,
        text=True,
        preexec_fn=limit,
        env=env,
        timeout=120,
    )
    return proc.returncode, proc.stdout, proc.stderr


def _run_in_process(argv: list[str]) -> tuple[int, str, str]:
    res = CliRunner().invoke(app, argv)
    if res.exception is not None and not isinstance(res.exception, SystemExit):
        import traceback

        tb = "".join(traceback.format_exception(res.exception))
        pytest.fail(f"uncaught {type(res.exception).__name__}:\n{tb}")
    return res.exit_code, res.stdout, res.stderr


@pytest.fixture(scope="module")
def world_snapshot(world: World) -> dict[str, str]:
    return _snapshot(world.root)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    if not case.root and os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    d = tmp_path / "case"
    d.mkdir()
    try:
        argv = case.setup(world, d)
        before = _snapshot(d)
        run = _run_subprocess if case.mem else (lambda a, _cwd: _run_in_process(a))
        code, out, err = run(argv, d)
    finally:
        for p in d.rglob("*"):  # the read-only case: make it removable again
            if p.is_dir():
                p.chmod(0o755)
    text = out + err
    assert "Traceback" not in text, text
    assert code == case.code, f"exit {code}, expected {case.code}:\n{text}"
    kind = "error:" if case.code != 0 else "warning:"
    lines = [ln for ln in err.splitlines() if ln.startswith(kind)]
    if case.code != 0:
        assert len(lines) == 1, f"expected one {kind} line:\n{err}"
        assert err.strip().splitlines()[-1] == lines[0], f"the error line goes on:\n{err}"
        assert lines[0].isprintable(), f"unprintable bytes in {lines[0]!r}"
    if case.says:
        hits = [ln for ln in lines if all(s.lower() in ln.lower() for s in case.says)]
        assert hits, f"no {kind} line names {case.says}:\n{err}"
    for s in case.stdout:
        assert s in out, f"stdout lacks {s!r}:\n{out}"
    # nothing lost or half-written: the folder holds what it held, plus the declared outputs
    after = _snapshot(d)
    new = {k for k in after if any(k == n or k.startswith(n + "/") for n in case.new)}
    for n in case.new:
        assert n in after, f"{n} was not written"
    assert {k: v for k, v in after.items() if k not in new} == {
        k: v for k, v in before.items() if k not in new
    }, "files changed, appeared or disappeared"
    assert _snapshot(world.root) == world_snapshot, "a shared input was changed"


def test_catalogue_covers_every_command() -> None:
    from collections import Counter

    counts = Counter(c.cmd for c in CASES)
    commands = set(typer.main.get_command(app).commands)  # type: ignore[attr-defined]
    assert set(counts) == commands, commands - set(counts)
    assert len(CASES) >= 80
    assert len({c.id for c in CASES}) == len(CASES)


# --- weak patterns of issue 12 that are not one command's exit code ------------------------------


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
