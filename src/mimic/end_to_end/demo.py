"""``mimic demo``: the whole pipeline in one command, from a simulated session to simulated throws.

Steps (each prints what it wrote where; a failure names the step and the reason):
1. simulate a compact session (the main data set) and a small wide one;
2. pre-process both into datasets (with per-demo figures);
3. train one MLP and one GRU on the compact data set;
4. evaluate both on the train and validation splits;
5. roll the GRU out to three new targets inside the training range, plan them for the UR5e
   with ``--method throw`` (and, for comparison, the paper's ``retime``), and throw them in the
   MuJoCo simulation (30 ms gripper delay, 5 ms jitter);
6. write ``index.html`` with the tables, the figures and a 3D view of the planned throws.
"""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from rich.console import Console
from rich.markup import escape as rich_escape

from mimic.errors import MimicError
from mimic.io_utils import write_json_atomic

if TYPE_CHECKING:
    from mimic.dataset import Dataset
    from mimic.policies.progress import TrainProgress

#: ``run_demo(..., train_progress=)``: makes, per training run, a context yielding the callback
#: that training reports its epochs to (``mimic demo``: the CLI's training bar)
ProgressFactory = Callable[[], contextlib.AbstractContextManager["TrainProgress | None"]]


class DemoStepFailed(MimicError):
    """A step of ``mimic demo`` failed; the message names the step and the reason."""


@dataclass(frozen=True)
class DemoSettings:
    """Sizes of the demo run. ``quick`` is for tests and a first look (about two minutes)."""

    compact_demos: int = 50
    wide_demos: int = 16
    mlp_hidden: int = 512
    mlp_epochs: int = 60
    mlp_lr: float = 1e-3
    gru_hidden: int = 256
    gru_epochs: int = 300
    gru_lr: float = 1e-3
    #: Pose input noise during training (in input std units). Not in the paper; on the demo's
    #: compact session it lifts the release rate of both models to 1.0 and cuts the GRU's
    #: validation throw error from 0.10 m to 0.06 m (and the MLP's from infinite to 0.31 m).
    input_noise: float = 0.02
    throw_targets: int = 3
    seed: int = 0

    @classmethod
    def quick(cls, seed: int = 0) -> DemoSettings:
        return cls(
            compact_demos=24,
            wide_demos=8,
            mlp_hidden=256,
            mlp_epochs=15,
            gru_hidden=128,
            gru_epochs=60,
            seed=seed,
        )


@dataclass
class DemoResult:
    """Everything the demo produced, for the HTML page and for tests."""

    out: Path
    datasets: dict[str, Any] = field(default_factory=dict)
    preprocess_summaries: dict[str, pd.DataFrame] = field(default_factory=dict)
    runs: dict[str, Path] = field(default_factory=dict)
    metrics: pd.DataFrame | None = None
    throws: pd.DataFrame | None = None
    trajectories: list[Any] = field(default_factory=list)
    figures: dict[str, list[Path]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    training_notes: list[str] = field(default_factory=list)  # a validation loss that rose
    eval_notes: list[str] = field(default_factory=list)  # why a metric is inf
    index: Path | None = None


def _step(console: Console, result: DemoResult, name: str, func: Callable[[], None]) -> None:
    """Run one step, time it, and turn any failure into DemoStepFailed naming the step."""
    console.rule(f"[bold]{name}")
    t0 = time.perf_counter()
    try:
        func()
    except Exception as exc:  # every failure becomes one clear line naming the step
        raise DemoStepFailed(f"step '{name}' failed: {exc}") from exc
    result.timings[name] = time.perf_counter() - t0
    console.print(f"[green]done[/] in {result.timings[name]:.1f} s")


def _print_table(
    console: Console,
    df: pd.DataFrame,
    title: str,
    key: int = 1,
    units: dict[str, str] | None = None,
    notes: list[str] | None = None,
) -> None:
    """``df`` as tables that fit the console (mimic.terminal): fewer columns per table, the first
    ``key`` columns repeated in each, no number cut; a column's unit (``units``) in its header."""
    from mimic.terminal import print_table

    units = units or {}
    headers = [f"{c} ({units[c]})" if units.get(str(c)) else str(c) for c in df.columns]
    rows = [[f"{v:.4g}" if isinstance(v, float) else str(v) for v in row] for row in df.values]
    print_table(console, headers, rows, title=title, key=key, notes=notes or [])


def _metric_units() -> dict[str, str]:
    """The units of the metrics as headers show them: "m", "rad"; none for ratios and shares."""
    from mimic.evaluation.evaluate import METRIC_UNITS

    return {k: u for k, u in METRIC_UNITS.items() if u in ("m", "rad", "nats")}


def check_demo_folder(out: str | Path) -> None:
    """The demo adds to its own folder (reusing what is there), never to a user's: OutputError
    unless ``out`` is missing, empty or a mimic demo folder."""
    from mimic.io_utils import check_output_dir

    check_output_dir(
        Path(out),
        own=lambda p: any(
            (p / name).exists() for name in ("sessions", "datasets", "runs", SETTINGS_FILE)
        ),
        kind="a mimic demo folder",
    )


#: The settings a demo folder was made with (its sessions, datasets and runs are reused only
#: by a demo with the same ones).
SETTINGS_FILE = "demo-settings.json"


def check_demo_settings(out: Path, settings: DemoSettings) -> None:
    """OutputError when ``out`` holds a demo made with other settings (another ``--seed``, or
    ``--quick`` against the full sizes) or by a mimic that did not record them: its sessions,
    datasets and runs would be reused as if they were this demo's."""
    from mimic.errors import OutputError

    made = out / SETTINGS_FILE
    want = asdict(settings)
    has_demo = any((out / name).exists() for name in ("sessions", "datasets", "runs"))
    if not made.exists():
        if has_demo:
            raise OutputError(
                f"{out}: holds a demo without {SETTINGS_FILE} (made by an older mimic, settings "
                "unknown): its data would be reused for this one; use another --out or remove it"
            )
        return
    try:
        have = json.loads(made.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OutputError(f"{made}: unreadable ({exc}); use another --out") from None
    diff = [f"{k} {have.get(k)!r} (asked {v!r})" for k, v in want.items() if have.get(k) != v]
    if diff:
        raise OutputError(
            f"{out}: holds a demo made with other settings: {', '.join(diff)}; its sessions, "
            "datasets and runs would be reused for this one; use another --out or remove it"
        )


def run_demo(
    out: str | Path,
    settings: DemoSettings | None = None,
    console: Console | None = None,
    train_progress: ProgressFactory | None = None,
) -> DemoResult:
    """Run the whole pipeline into ``out`` and return what it made. A folder made by an earlier
    demo is resumed (its sessions, datasets and runs reused) only when its settings
    (``demo-settings.json``) are these (:func:`check_demo_settings`). ``train_progress``: what
    presents each training run's epochs (None: nothing)."""
    bars = train_progress or (lambda: contextlib.nullcontext(None))
    settings = settings or DemoSettings()
    console = console or Console()
    out = Path(out)
    check_demo_settings(out, settings)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / SETTINGS_FILE, asdict(settings))
    res = DemoResult(out=out)
    _step(console, res, "1 simulate sessions", lambda: _simulate(out, settings, console))
    _step(console, res, "2 pre-process", lambda: _preprocess(out, settings, res, console))
    _step(console, res, "3 train policies", lambda: _train(out, settings, res, console, bars))
    _step(console, res, "4 evaluate", lambda: _evaluate(res, console))
    _step(console, res, "5 plan and throw", lambda: _throw(out, settings, res, console))
    _step(console, res, "6 write report", lambda: _report(out, settings, res, console))
    return res


def _session_path(out: Path, name: str) -> Path:
    return out / "sessions" / f"{name}.bag"


def _simulate(out: Path, s: DemoSettings, console: Console) -> None:
    from mimic.mocap_sim import simulate_to_file

    for name, n, seed in (("compact", s.compact_demos, s.seed), ("wide", s.wide_demos, s.seed + 1)):
        path = _session_path(out, name)
        if path.exists():
            console.print(f"reusing {path}")
            continue
        simulate_to_file(
            path,
            n_demos=n,
            seed=seed,
            style=name,
            fmt="ros1",
            aborted_fraction=0.05,
            occluded_fraction=0.05,
        )
        console.print(f"wrote {path} and {path}.truth.json ({n} demonstrations, {name})")


def _med_worst_cm(x: pd.Series) -> str:
    """ "median / worst" of a column of metres, in cm ("-" where there is none): the trust
    figures of a kept throw's target (docs/preprocessing.md, "Trusting a target")."""
    v = pd.to_numeric(x, errors="coerce").dropna()
    return f"{100 * v.median():.1f} / {100 * v.max():.1f}" if len(v) else "-"


def _preprocess(out: Path, s: DemoSettings, res: DemoResult, console: Console) -> None:
    from mimic.dataset import load_dataset
    from mimic.preprocess import preprocess

    for name in ("compact", "wide"):
        ds_dir = out / "datasets" / name
        ds: Dataset | None
        if (ds_dir / "dataset.json").exists():
            ds = load_dataset(ds_dir)
            console.print(f"reusing {ds_dir}")
        else:
            result = preprocess(
                [_session_path(out, name)], out=ds_dir, seed=s.seed, overwrite=False
            )
            ds = result.dataset
        if ds is None:
            raise MimicError(f"no demonstration of the {name} session was kept")
        res.datasets[name] = ds
        rows = pd.DataFrame(
            [
                {
                    "id": d.id,
                    "status": d.status,
                    "reason": d.extra.get("reason_code") or d.reason.split(":")[0],
                    "split": d.split or "",
                    "steps": d.n_steps,
                    "sigma": d.extra.get("target_sigma_m"),
                    "tail": d.extra.get("flight_tail_error_m"),
                }
                for d in ds.demos
            ]
        )
        summary = (
            rows.assign(reason=rows["reason"].replace("", "-"))
            .groupby(["status", "reason"], as_index=False)
            .agg(demos=("id", "size"), sigma=("sigma", _med_worst_cm), tail=("tail", _med_worst_cm))
            .rename(
                columns={
                    "sigma": "target std. error cm (median / worst)",
                    "tail": "flight tail error cm (median / worst)",
                }
            )
        )
        res.preprocess_summaries[name] = summary
        _print_table(
            console, summary, f"{name}: {len(ds.kept())} kept of {len(ds.demos)} found", key=2
        )
        figs = sorted((ds_dir / "figures").glob("*.png"))
        res.figures[f"pre-processing ({name})"] = figs[:4]
        console.print(f"dataset in {ds_dir} ({len(figs)} figures in {ds_dir / 'figures'})")


def _train(
    out: Path, s: DemoSettings, res: DemoResult, console: Console, bars: ProgressFactory
) -> None:
    from mimic.evaluation.report_training import run_loss_notes
    from mimic.policies import TrainConfig, train

    ds_dir = res.datasets["compact"].path
    for model, hidden, epochs, lr, batch in (
        ("mlp", s.mlp_hidden, s.mlp_epochs, s.mlp_lr, 64),
        ("gru", s.gru_hidden, s.gru_epochs, s.gru_lr, 32),
    ):
        run_dir = out / "runs" / f"{model}-{hidden}"
        if (run_dir / "run.json").exists():
            console.print(f"reusing {run_dir}")
        else:
            cfg = TrainConfig(
                model=model,
                hidden=hidden,
                epochs=epochs,
                lr=lr,
                batch_size=batch,
                seed=s.seed,
                input_noise=s.input_noise,
            )
            with bars() as progress:  # ships the best validation epoch
                r = train(ds_dir, cfg, run_dir, progress=progress)
            console.print(
                f"trained {model}-{hidden} in {r.train_seconds:.1f} s, shipping epoch "
                f"{r.best_epoch} of {r.epochs} (lowest validation loss) -> {run_dir}"
            )
        res.runs[model] = run_dir
        for note in run_loss_notes(run_dir):
            res.training_notes.append(note)
            console.print(f"note: {note}", markup=False, highlight=False)
        loss_png = run_dir / "loss.png"
        if loss_png.exists():
            res.figures.setdefault("training", []).append(loss_png)


def _evaluate(res: DemoResult, console: Console) -> None:
    from mimic.evaluation import evaluate, write_result
    from mimic.policies import load

    ds = res.datasets["compact"]
    rows = []
    notes: list[str] = []  # why a metric is inf, below the table
    for model, run_dir in res.runs.items():
        policy = load(run_dir)
        for split in ("train", "val"):
            if not ds.kept(split):
                continue
            ev = evaluate(policy, ds, split)
            write_result(ev, run_dir / f"metrics-{split}.json")
            rows.append({"model": model, "split": split, **ev.metrics})
            notes += [f"{model} {split}: {why}" for why in ev.infinite_reasons()]
            console.print(f"wrote {run_dir / f'metrics-{split}.json'}")
    keep = [
        "model",
        "split",
        "cosine",
        "position_error",
        "rotation_error",
        "release_error",
        "release_rate",
        "throw_error",
        "throw_error_released",
        "throw_error_robust",
        "target_miss",
        "target_miss_demo",
    ]
    df = pd.DataFrame(rows)
    res.metrics = df[[c for c in keep if c in df.columns]]
    res.eval_notes = notes
    _print_table(
        console,
        res.metrics,
        "Evaluation (paper Section 5.5)",
        key=2,
        units=_metric_units(),
        notes=notes,
    )


def new_targets(ds: Any, n: int, seed: int) -> np.ndarray:
    """``n`` targets (relative to motion start) inside the training range, not equal to any demo's.

    Drawn uniformly inside the middle 80 % of the training targets' bounding box.
    """
    from mimic.features import TARGET

    t = np.array([seq[0, TARGET] for seq in ds.sequences("train")])
    lo, hi = np.percentile(t, 10, axis=0), np.percentile(t, 90, axis=0)
    rng = np.random.default_rng(seed)
    return lo + (hi - lo) * rng.random((n, 3))


def _throw(out: Path, s: DemoSettings, res: DemoResult, console: Console) -> None:
    from mimic.plan import plan_from_features, write_plan_csv
    from mimic.policies import load
    from mimic.robot import RobotConfig, plan_trajectory, write_trajectory_json
    from mimic.robot_sim import simulate_throw

    ds = res.datasets["compact"]
    policy = load(res.runs["gru"])
    targets = new_targets(ds, s.throw_targets, s.seed)
    steps = max(len(seq) for seq in ds.sequences("train")) - 1
    initial = policy.initial_features(targets)  # mean training start orientation
    rollouts = policy.rollout(initial, steps)
    robot = RobotConfig()
    rows = []
    throw_dir = out / "throws"
    from mimic.robot.siting import targets_in_base

    base_targets = targets_in_base(np.asarray(targets, dtype=np.float64), robot)
    for i, feats in enumerate(rollouts):
        plan = plan_from_features(feats, dt=policy.dt)
        plan_csv = throw_dir / f"plan-{i}.csv"
        write_plan_csv(plan, plan_csv)
        # target and landing in one frame: the robot base frame (the target the policy was
        # commanded is relative to the motion start, mocap axes: placed like the plan)
        row: dict[str, Any] = {
            "throw": i,
            "frame": "robot base (m)",
            "target_x": base_targets[i][0],
            "target_y": base_targets[i][1],
            "target_z": base_targets[i][2],
        }
        # the throw-aware planner throws; the paper's retime is shown beside it
        for method in ("throw", "retime"):
            mrow = dict(row, method=method)
            suffix = "" if method == "throw" else f"-{method}"
            try:
                extra: dict[str, Any] = {"dataset": res.runs["gru"]} if method == "throw" else {}
                traj = plan_trajectory(plan, robot, method=method, **extra)
                traj_json = throw_dir / f"traj-{i}{suffix}.json"
                write_trajectory_json(traj, traj_json)
                result = simulate_throw(traj_json, record=True)
                write_json_atomic(throw_dir / f"result-{i}{suffix}.json", result.to_dict())
                landing = result.landing_point or [float("nan")] * 3
                mrow.update(
                    status=result.outcome,
                    landed_x=landing[0],
                    landed_y=landing[1],
                    landed_z=landing[2],
                    miss_m=result.miss_distance,
                    release_s=result.release_time,
                    release_speed=traj.summary.get("release_speed"),
                    reason="",
                )
                res.trajectories.append(_trajectory_3d(f"throw {i} ({method})", traj, result))
                miss = "-" if result.miss_distance is None else f"{result.miss_distance:.3f} m"
                console.print(
                    f"throw {i} ({method}): plan {plan_csv}, trajectory {traj_json}, "
                    f"{result.outcome} at {np.round(landing, 3)}, miss {miss}"
                )
            except MimicError as exc:
                mrow.update(status="refused", reason=str(exc))
                console.print(
                    f"[yellow]throw {i} ({method}) not executed[/]: {rich_escape(str(exc))}"
                )
            rows.append(mrow)
    res.throws = pd.DataFrame(rows)
    shown = res.throws.drop(columns=["reason", "frame"])
    shown = shown[["throw", "method", *[c for c in shown.columns if c not in ("throw", "method")]]]
    metres = {c: "m" for c in shown.columns if c[:-1] in ("target_", "landed_") or c == "miss_m"}
    units = {**metres, "release_s": "s", "release_speed": "m/s", "miss_m": ""}
    _print_table(console, shown, "Throws to new targets", key=2, units=units)
    for r in rows:
        if r["status"] == "refused":
            console.print(
                f"refused: throw {r['throw']} ({r['method']}): {r['reason']}",
                markup=False,
                highlight=False,
            )


def _trajectory_3d(name: str, traj: Any, result: Any) -> Any:
    from mimic.end_to_end.html_report import Trajectory3D

    q = np.asarray(traj.positions)
    tool = traj.config.tool.matrix()
    arm = traj.config.arm()
    tcp = arm.fk(q, tool)[..., :3, 3]
    rel = None
    if result.release_time is not None:
        rel = int(np.searchsorted(traj.times, result.release_time))
        rel = min(rel, len(q) - 1)
    # the arm (FK: base, joint origins, flange, TCP) at the start, the wind-up (farthest back
    # along the throw before the release), the release and the end
    poses = []
    picks = [0, len(q) - 1]
    if rel is not None:
        ahead = tcp[: rel + 1, :2] @ (tcp[rel, :2] / max(float(np.linalg.norm(tcp[rel, :2])), 1e-9))
        picks = [0, int(np.argmin(ahead)), rel, len(q) - 1]
    for k in picks:
        frames = arm.link_frames(q[k])[0]
        pts = np.vstack([frames[:, :3, 3], (frames[6] @ tool)[:3, 3]])
        poses.append(pts)
    flight = None
    hist = getattr(result, "history", None)
    if hist is not None and len(hist.get("bottle", [])):
        free = ~np.asarray(hist["held"], dtype=bool)
        b = np.asarray(hist["bottle"])[free]
        if result.landing_time is not None and len(b):
            t = np.asarray(hist["t"])[free]
            b = b[t <= result.landing_time + 1e-9]
        flight = b[::10] if len(b) else None
        if flight is not None and result.landing_point is not None:
            flight = np.vstack([flight, result.landing_point])
    target = traj.target
    landing = result.landing_point
    return Trajectory3D(
        name=name,
        positions=tcp,
        release_index=rel,
        target=None if target is None else np.asarray(target),
        landing=None if landing is None else np.asarray(landing),
        arm_poses=poses,
        flight=flight,
        table_z=float(traj.config.collision.table_z),
    )


#: What the evaluation table's throw columns mean (docs/evaluation.md has more).
EVAL_TEXT = (
    "target_miss (m): how far each rollout's bottle lands from the target it was commanded "
    "(robust release velocity at the bottle, the session's drag): the number to trust for the "
    "throw; target_miss_demo is the same for the demonstrations themselves (the floor the data "
    "sets). throw_error_robust compares the rollout's landing with the demo's, same estimator. "
    "throw_error is the paper's Eq. 21-25 (one-step velocity of the tool marker, no drag), kept "
    "for comparison: a millimetre of mocap noise moves it by decimetres."
)


def _report(out: Path, s: DemoSettings, res: DemoResult, console: Console) -> None:
    from mimic.end_to_end.html_report import ReportSection, write_report

    sections = []
    for name, summary in res.preprocess_summaries.items():
        sections.append(
            ReportSection(
                f"Pre-processing: {name} session",
                tables=[(f"Demonstrations ({name} session)", summary)],
                figures=res.figures.get(f"pre-processing ({name})", []),
            )
        )
    sections.append(
        ReportSection(
            "Training",
            text="Training and validation loss per epoch; each run ships the epoch of its "
            "lowest validation loss.",
            notes=res.training_notes,
            figures=res.figures.get("training", []),
        )
    )
    if res.metrics is not None:
        sections.append(
            ReportSection(
                "Evaluation",
                text=EVAL_TEXT,
                notes=res.eval_notes,
                tables=[("Metrics (errors and misses in m, rotation in rad)", res.metrics)],
            )
        )
    if res.throws is not None:
        refused = res.throws[res.throws["status"] == "refused"]
        text = (
            "Targets and landings are in the robot base frame (m): the commanded target "
            "(relative to the motion start, mocap axes) placed like the plan. miss_m is the "
            "horizontal distance of the simulated landing from the target."
        )
        # a refusal's reason is a sentence: below the table, not in a cell
        notes = [f"refused: throw {r.throw} ({r.method}): {r.reason}" for r in refused.itertuples()]
        shown = res.throws.drop(columns=["reason", "frame"])
        sections.append(
            ReportSection(
                "Throws to new targets",
                text=text,
                notes=notes,
                tables=[("Throws (robot base frame: m; release_s in s, speed in m/s)", shown)],
            )
        )
    timings = pd.DataFrame([{"step": k, "seconds": v} for k, v in res.timings.items()])
    sections.append(ReportSection("Timings", tables=[("Step timings", timings)]))
    res.index = write_report(out / "index.html", "mimic demo", sections, res.trajectories)
    console.print(f"wrote {res.index}")
