"""The bad-input catalogue's machinery (issue 12): the shared inputs (``World``), the helpers
that make bad inputs from them, the ``Case`` record and ``check_case``, which runs one case and
asserts what every case asserts. The cases themselves sit in ``test_<command>.py`` beside this
file, one file per ``mimic`` command; ``all_cases`` gathers them for the coverage check.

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
import importlib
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


def build_world(root: Path) -> World:
    """Make the shared inputs in ``root`` (an empty folder): a simulated session in three formats,
    its dataset, a tiny GRU, a plan and its TRAJ.json."""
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


def check_case(case: Case, world: World, world_snapshot: dict, tmp_path: Path) -> None:
    """Run ``case`` in a folder of its own under ``tmp_path`` and assert everything the module
    docstring lists (exit code, the one error line, no traceback, nothing lost or half-written)."""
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


def all_cases() -> list[Case]:
    """Every case of the catalogue: the ``CASES`` of each ``test_<command>.py`` in this folder,
    so the coverage check sees the whole catalogue across the split files."""
    cases: list[Case] = []
    for path in sorted(Path(__file__).parent.glob("test_*.py")):
        module = importlib.import_module(f"{__package__}.{path.stem}")
        cases += getattr(module, "CASES", [])
    return cases


def command_of(module_file: str) -> str:
    """The command a ``test_<command>.py`` file holds the cases of (``test_sim_throw.py`` ->
    ``sim-throw``)."""
    return Path(module_file).stem.removeprefix("test_").replace("_", "-")
