"""Randomised throwing sessions for property-based checks of pre-processing (issue 29 item 2).

One seed draws one session (:func:`draw_session`): which generator writes it (mimic's own
simulator across its options and families, or the independent generator of
``shared/tools/independent_session.py`` in its standard or paper mode), the generator's options,
and the perturbations applied to the files it wrote (a rotation about z, dropped stretches, a
forward fill or its undoing, a static net body, a truncated file, short visible flights, shifted
stamps). :func:`write_draw` writes the session's files, :func:`check_preprocessing` pre-processes
them with mimic's public API and lists what breaks the property: an exception escaping, a file
lost, a demonstration rejected as ``internal_error`` (a bug contained) or with a code that is not
one of :data:`KNOWN_CODES`. The seed alone reproduces a draw; :meth:`SessionDraw.describe` says
what it drew. Shared by ``tests/preprocess/test_property_sessions.py`` (a short budget) and
``benchmarks/bench_property_sessions.py`` (a long one).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
import traceback
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from mimic.errors import MimicError
from mimic.mocap_sim.families import FAMILIES, resolve_family
from mimic.preprocess import preprocess
from mimic.preprocess.config import SessionConfig
from mimic.preprocess.pipeline import analyse_recording, read_bodies
from mimic.recording import read_recording
from mimic.recording.model import BodyTrack
from mimic.recording.paper_csv import write_paper_csv
from mimic.recording.rosbag_layout import POSE_LAYOUTS, normalize_msgtype
from mimic.recording.rosbag_write import write_bag
from mimic.recording.stale import drop_repeats

REPO = Path(__file__).resolve().parents[2]
GENERATOR = REPO.parent / "shared" / "tools" / "independent_session.py"

#: Every reason code pre-processing rejects a demonstration with (``EventError(``,
#: ``TargetError(`` and ``reject(`` in src/mimic/preprocess), ``internal_error`` excepted: that
#: one says a bug was contained, which the property forbids.
KNOWN_CODES = frozenset(
    {
        "bad_flight_fit",
        "cut_off",
        "fit_failed",
        "flight_occluded",
        "net_not_passed",
        "no_motion",
        "no_plane_crossing",
        "no_release",
        "release_unexplained",
        "tracking_lost",
    }
)

#: The generators a draw picks from: mimic's simulator, the independent one in its standard mode
#: and in its paper mode (one CSV per window, or a bag of the distinct samples).
KINDS = ("sim", "independent", "paper-csv", "paper-bag")
#: The perturbations a draw may apply to the files written (see :func:`perturb`).
PERTURBATIONS = (
    "rotate",
    "drop_stretches",
    "distinct_only",
    "forward_fill",
    "static_net",
    "truncate",
    "short_flights",
    "restamp",
)
_SIM_FORMATS = {"ros1": "s.bag", "ros2": "s_ros2", "ros2-mcap": "s.mcap",
                "motive-csv": "s.csv", "c3d": "s.c3d"}  # fmt: skip
_BAGS = ("ros1", "ros2", "ros2-mcap")
_MSGTYPES = (
    "nav_msgs/msg/Odometry",
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/TransformStamped",
)


@dataclass
class SessionDraw:
    """One drawn session: the generator (``kind``, one of :data:`KINDS`), its options, the
    perturbations (name and parameters, applied in order) and the pre-processing config's
    keys (``session``: a :class:`SessionConfig` dict; empty: the defaults)."""

    seed: int
    kind: str
    options: dict[str, Any]
    perturbations: list[tuple[str, dict[str, Any]]] = field(default_factory=list)
    session: dict[str, Any] = field(default_factory=dict)

    def describe(self) -> str:
        """One line that says what was drawn and how to reproduce it."""
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        pert = "; ".join(f"{n}({', '.join(f'{k}={v!r}' for k, v in p.items())})"
                         for n, p in self.perturbations)  # fmt: skip
        cfg = f" session={self.session}" if self.session else ""
        return f"draw_session({self.seed}): {self.kind}({opts}) | {pert or 'as written'}{cfg}"


# --- drawing ------------------------------------------------------------------------------------


def draw_session(seed: int, kind: str | None = None) -> SessionDraw:
    """The session seed ``seed`` draws (``kind``: force the generator, else drawn too)."""
    rng = np.random.default_rng(seed)
    if kind is None:
        kind = str(rng.choice(KINDS, p=[0.55, 0.25, 0.1, 0.1]))
    if kind not in KINDS:
        raise ValueError(f"unknown kind {kind!r} (choose from {KINDS})")
    session: dict[str, Any] = {}
    if kind == "sim":
        options = _draw_sim(rng)
        if options.get("y_up"):
            session = {"bodies": {"z_up": True}}
    elif kind == "independent":
        options = _draw_independent(rng)
    else:
        options = {"seed": int(rng.integers(1, 2**31)), "demos": int(rng.integers(4, 7))}
    n = int(rng.choice([0, 1, 1, 2, 3]))
    names = [str(x) for x in rng.choice(PERTURBATIONS, size=n, replace=False)] if n else []
    perturbations = [(name, _draw_perturbation(name, rng)) for name in names]
    return SessionDraw(seed, kind, options, perturbations, session)


def _maybe(rng: np.random.Generator, p: float = 0.35) -> bool:
    return bool(rng.random() < p)


def _draw_sim(rng: np.random.Generator) -> dict[str, Any]:
    """SimConfig keys across the simulator's parameter space (a family, then options over it)."""
    family = rng.choice([None, None, None, *FAMILIES])
    fmt = str(rng.choice(list(_SIM_FORMATS), p=[0.4, 0.15, 0.15, 0.15, 0.15]))
    o: dict[str, Any] = {"demos": int(rng.integers(4, 7)), "seed": int(rng.integers(0, 2**31))}
    if family is not None:
        o["family"] = str(family)
    o["format"] = fmt
    if _maybe(rng, 0.5):
        o["camera_rate_hz"] = float(round(math.exp(rng.uniform(math.log(20), math.log(400)))))
    if fmt in _BAGS and _maybe(rng, 0.5):
        o["msgtype"] = str(rng.choice(_MSGTYPES))
    if _maybe(rng):
        o["style"] = str(rng.choice(["compact", "wide", "paper"]))
    if _maybe(rng):
        o["aborted_fraction"] = float(rng.choice([0.0, 0.15, 0.3]))
    if _maybe(rng):
        o["occluded_fraction"] = float(rng.choice([0.0, 0.15, 0.3]))
    if _maybe(rng):
        o["dropout_rate"] = float(round(rng.uniform(0.0, 0.05), 4))
    if _maybe(rng):
        o["occlusions_per_min"] = float(round(rng.uniform(0.0, 8.0), 2))
    if _maybe(rng, 0.25):
        o["position_noise_m"] = float(round(rng.uniform(0.0, 0.002), 5))
    if _maybe(rng, 0.25):
        o["orientation_noise_rad"] = float(round(rng.uniform(0.0, 0.01), 4))
    if _maybe(rng):
        if _maybe(rng, 0.5):
            o["drag_k"] = float(round(rng.uniform(0.05, 0.6), 3))
        else:
            lo = float(round(rng.uniform(0.05, 0.4), 3))
            o["drag_k"] = (lo, float(round(lo + rng.uniform(0.0, 0.3), 3)))
            o["drag_k_distribution"] = str(rng.choice(["uniform", "lognormal"]))
    if _maybe(rng, 0.3):
        o["net"] = str(rng.choice(["flat", "slide", "drop"]))
    if fmt in _BAGS and _maybe(rng):
        o["stamp_clock"] = str(rng.choice(["exposure", "arrival"]))
    if _maybe(rng, 0.25):
        o["clock_drift_ppm"] = float(round(rng.uniform(-200, 200), 1))
    if _maybe(rng, 0.25):
        o["marker_offset_m"] = float(round(rng.uniform(0.0, 0.03), 4))
    if _maybe(rng, 0.25):
        o["grip_distance_m"] = float(round(rng.uniform(0.03, 0.3), 3))
    if fmt in _BAGS and _maybe(rng, 0.25):
        o["forward_fill_hz"] = float(rng.choice([50.0, 100.0, 200.0]))
        if _maybe(rng, 0.6):
            lo = float(round(rng.uniform(0.005, 0.03), 3))
            o["burst_interval_s"] = (lo, float(round(lo + rng.uniform(0.0, 0.04), 3)))
    if _maybe(rng, 0.25):
        o["window_s"] = float(round(rng.uniform(1.5, 3.0), 2))
        lo = float(round(rng.uniform(0.0, 0.3), 2))
        o["window_lead_s"] = (lo, float(round(lo + rng.uniform(0.0, 0.3), 2)))
    if _maybe(rng, 0.2):
        o["tumbling"] = True
    if _maybe(rng):
        geo: dict[str, Any] = {"throw_axis": str(rng.choice(["-x", "+x", "+y", "-y"]))}
        if _maybe(rng, 0.5):
            geo["world_datum_xy"] = tuple(float(round(v, 2)) for v in rng.uniform(-3, 3, 2))
        o["geometry"] = geo
    if fmt == "motive-csv" and _maybe(rng, 0.3):
        o["y_up"] = True
    resolved = resolve_family(_sim_config(o))
    if resolved.forward_fill_hz is not None and fmt not in _BAGS:  # a forward fill needs a bag
        o["format"] = "ros1"
        o.pop("y_up", None)
    return o


def _sim_config(options: dict[str, Any]) -> Any:
    from mimic.mocap_sim.config import SessionGeometry, SimConfig

    o = dict(options)
    if "geometry" in o:
        o["geometry"] = SessionGeometry.model_validate(o["geometry"])
    return SimConfig.model_validate(o)


def _draw_independent(rng: np.random.Generator) -> dict[str, Any]:
    """The independent generator's standard-mode options across their range."""
    o: dict[str, Any] = {
        "seed": int(rng.integers(1, 2**31)),
        "demos": int(rng.integers(4, 7)),
        "rate": float(round(math.exp(rng.uniform(math.log(20), math.log(400))))),
        "msg": str(rng.choice(["pose", "odom"])),
        "yaw": float(round(rng.uniform(0, 180), 1)),  # the start yaw's half-range
    }
    if _maybe(rng, 0.3):
        o["names"] = str(rng.choice(["Hand,PET,Bin", "tool,bottle,net", "Gripper,Bottle,Net"]))
    if _maybe(rng, 0.3):
        o["prefix"] = str(rng.choice(["/v/{}", "/mocap/{}/pose", "/natnet_ros/{}/pose"]))
    return o


def _draw_perturbation(name: str, rng: np.random.Generator) -> dict[str, Any]:
    """The parameters of perturbation ``name``."""
    if name == "rotate":
        return {"deg": int(rng.choice([90, 180, 270])),
                "shift_xy": [float(round(v, 2)) for v in rng.uniform(-2, 2, 2)]}  # fmt: skip
    if name == "drop_stretches":
        return {"n": int(rng.integers(1, 6)), "body": str(rng.choice(["effector", "object",
                "net", "all"])), "max_s": float(round(rng.uniform(0.05, 0.8), 2)),
                "seed": int(rng.integers(0, 2**31))}  # fmt: skip
    if name == "forward_fill":
        return {"hz": float(rng.choice([60.0, 100.0, 120.0]))}
    if name == "truncate":
        return {"after_release_s": float(round(rng.uniform(0.0, 0.6), 3))}
    if name == "short_flights":
        visible = float(round(rng.uniform(0.02, 0.25), 3))
        share = float(rng.choice([0.5, 1.0]))
        return {"visible_s": visible, "share": share, "seed": int(rng.integers(0, 2**31))}
    if name == "restamp":
        return {"start": float(rng.choice([0.0, 1e4, 1.7e9]))}
    return {}


# --- writing ------------------------------------------------------------------------------------


def write_draw(draw: SessionDraw, folder: Path) -> list[Path]:
    """Write ``draw``'s session under ``folder`` (created), perturbed; return its files."""
    folder.mkdir(parents=True, exist_ok=True)
    gen = folder / "generated"
    gen.mkdir(exist_ok=True)
    if draw.kind == "sim":
        from mimic.mocap_sim import write_session

        path = gen / _SIM_FORMATS[draw.options["format"]]
        truth = dict(write_session(_sim_config(draw.options), path))
        files = [path]
    elif draw.kind == "independent":
        path = gen / "s.bag"
        args = [f"--{k}={v}" for k, v in draw.options.items()]
        _run_generator(str(path), *args)
        truth = json.loads(Path(f"{path}.truth.json").read_text())
        files = [path]
    else:
        mode = draw.kind.split("-")[1]
        opts = [f"--{k}={v}" for k, v in draw.options.items()]
        _run_generator(str(gen), "--paper", mode, *opts)
        name = "truth.json" if mode == "csv" else "s.bag.truth.json"
        truth = json.loads((gen / name).read_text())
        files = sorted(gen.glob("*.csv")) if mode == "csv" else [gen / "s.bag"]
    if not draw.perturbations:
        return files
    releases = [float(d["release_time"]) for d in truth["demos"] if d.get("release_time")]
    roles = {v: k for k, v in (truth.get("topics") or {}).items()}
    out = folder / "perturbed"
    out.mkdir(exist_ok=True)
    return [_perturb_file(f, draw.perturbations, releases, roles, out) for f in files]


def _run_generator(*args: str) -> None:
    if not GENERATOR.exists():
        raise FileNotFoundError(f"independent generator not found at {GENERATOR}")
    cmd = [sys.executable, str(GENERATOR), *args]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode:
        last = (done.stderr.strip().splitlines() or [""])[-1]
        raise RuntimeError(f"{' '.join(cmd)} failed: {last}")


def _role(track: BodyTrack, roles: dict[str, str]) -> str:
    """effector, object or net: from the truth's topics, else from the body's name."""
    for key in (track.topic, track.name):
        if key in roles:
            return roles[key]
    low = (track.name or track.topic).lower()
    if "net" in low or "bin" in low:
        return "net"
    return "object" if "bottle" in low or "pet" in low else "effector"


def _perturb_file(
    path: Path,
    perturbations: Sequence[tuple[str, dict[str, Any]]],
    releases: list[float],
    roles: dict[str, str],
    out: Path,
) -> Path:
    """``path`` read, perturbed and written under ``out``: in the paper's CSV layout where it
    was one and its bodies still share their times, else as a ROS 1 bag."""
    rec = read_recording(path)
    tracks = {_role(t, roles): _finite(t) for t in rec.bodies.values()}
    lo = min(t.times[0] for t in tracks.values() if len(t.times))
    hi = max(t.times[-1] for t in tracks.values() if len(t.times))
    mine = [r for r in releases if lo <= r <= hi]
    for name, params in perturbations:
        tracks = perturb(name, params, tracks, mine)
    tracks = {r: t for r, t in tracks.items() if len(t.times)}
    stem = path.stem if path.suffix else path.name
    if rec.format == "paper-csv" and _shared_times(rec, tracks):
        target = out / f"{stem}.csv"
        grid = np.unique(np.concatenate([t.times for t in tracks.values()]))
        write_paper_csv(target, [_full_grid(grid, t) for t in tracks.values()])
        return target
    target = out / f"{stem}.bag"
    msg = next(iter(rec.bodies.values())).msgtype
    ros = _is_ros(msg)
    msg = msg if ros else "nav_msgs/msg/Odometry"
    bag_tracks = []
    for tr in tracks.values():  # a CSV's bodies on mocap_optitrack's topics, as the paper's bag
        topic = tr.topic if ros else f"/mocap_node/{tr.name}/Odom"
        bag_tracks.append(BodyTrack(topic, tr.times, tr.positions, tr.orientations, topic=topic))
    write_bag(target, bag_tracks, fmt="ros1", msgtype=msg)
    return target


def _is_ros(msgtype: str) -> bool:
    try:
        return normalize_msgtype(msgtype) in POSE_LAYOUTS
    except Exception:
        return False


def _finite(tr: BodyTrack) -> BodyTrack:
    """``tr`` without its untracked (NaN) samples, sorted by time."""
    ok = np.isfinite(tr.positions).all(axis=1) & np.isfinite(tr.orientations).all(axis=1)
    ok &= np.isfinite(tr.times)
    order = np.argsort(tr.times[ok], kind="stable")
    return _with(tr, tr.times[ok][order], tr.positions[ok][order], tr.orientations[ok][order])


def _with(tr: BodyTrack, times: np.ndarray, pos: np.ndarray, quat: np.ndarray) -> BodyTrack:
    return BodyTrack(tr.name, times, pos, quat, tr.source, tr.format, tr.topic, tr.msgtype)


def _keep(tr: BodyTrack, mask: np.ndarray) -> BodyTrack:
    return _with(tr, tr.times[mask], tr.positions[mask], tr.orientations[mask])


def _shared_times(rec: Any, tracks: dict[str, BodyTrack]) -> bool:
    """Whether every perturbed track's times are still stamps of the file's one time column
    (then the paper layout holds them, with empty cells where a body has no sample)."""
    grid = next(iter(rec.bodies.values())).times
    return all(np.isin(t.times, grid).all() for t in tracks.values())


def _full_grid(grid: np.ndarray, tr: BodyTrack) -> BodyTrack:
    """``tr`` on ``grid`` (a superset of its times), NaN where it has no sample, so that all
    tracks of a paper CSV share one time column."""
    pos = np.full((len(grid), 3), np.nan)
    quat = np.full((len(grid), 4), np.nan)
    idx = np.searchsorted(grid, tr.times)
    pos[idx], quat[idx] = tr.positions, tr.orientations
    return _with(tr, grid, pos, quat)


def perturb(
    name: str, params: dict[str, Any], tracks: dict[str, BodyTrack], releases: list[float]
) -> dict[str, BodyTrack]:
    """``tracks`` (role -> track) perturbed by ``name`` (one of :data:`PERTURBATIONS`);
    ``releases``: the release times of the throws they hold (the generator's truth).

    rotate: the whole recording about z by ``deg`` and moved by ``shift_xy`` (throws toward
    another axis); drop_stretches: ``n`` stretches of up to ``max_s`` removed from ``body`` (or
    all bodies); distinct_only: exact repeats dropped (a forward-filled stream as its distinct
    samples); forward_fill: every stream held onto a ``hz`` grid (exact repeats); static_net:
    the net's first pose repeated exactly at each of its stamps; truncate: the file ends
    ``after_release_s`` after its last throw's release; short_flights: the object lost
    ``visible_s`` after the release of a ``share`` of the throws, for a second; restamp: the
    stamps moved to start at ``start``."""
    if name == "rotate":
        rot = Rotation.from_euler("z", params["deg"], degrees=True)
        shift = np.array([*params["shift_xy"], 0.0])
        return {r: _with(t, t.times, rot.apply(t.positions) + shift,
                         (rot * Rotation.from_quat(t.orientations)).as_quat())
                for r, t in tracks.items()}  # fmt: skip
    if name == "drop_stretches":
        rng = np.random.default_rng(params["seed"])
        out = dict(tracks)
        span = [min(t.times[0] for t in tracks.values()), max(t.times[-1] for t in tracks.values())]
        for _ in range(params["n"]):
            t0 = rng.uniform(*span)
            t1 = t0 + rng.uniform(0.02, params["max_s"])
            for r in out if params["body"] == "all" else [params["body"]]:
                if r in out:
                    tr = out[r]
                    out[r] = _keep(tr, (tr.times < t0) | (tr.times > t1))
        return out
    if name == "distinct_only":
        return {r: drop_repeats(t)[0] for r, t in tracks.items()}
    if name == "forward_fill":
        out = {}
        for r, t in tracks.items():
            if len(t.times) < 2:
                out[r] = t
                continue
            grid = np.arange(math.ceil(t.times[0] * params["hz"]),
                             math.floor(t.times[-1] * params["hz"]) + 1) / params["hz"]  # fmt: skip
            i = np.clip(np.searchsorted(t.times, grid, side="right") - 1, 0, len(t.times) - 1)
            out[r] = _with(t, grid, t.positions[i], t.orientations[i])
        return out
    if name == "static_net":
        if "net" not in tracks or not len(tracks["net"].times):
            return tracks
        n = tracks["net"]
        k = len(n.times)
        pos, quat = np.tile(n.positions[0], (k, 1)), np.tile(n.orientations[0], (k, 1))
        return {**tracks, "net": _with(n, n.times, pos, quat)}
    if name == "truncate":
        if not releases:
            return tracks
        end = max(releases) + params["after_release_s"]
        return {r: _keep(t, t.times <= end) for r, t in tracks.items()}
    if name == "short_flights":
        if "object" not in tracks:
            return tracks
        rng = np.random.default_rng(params["seed"])
        obj = tracks["object"]
        keep = np.ones(len(obj.times), dtype=bool)
        for rel in releases:
            if rng.random() < params["share"]:
                t0 = rel + params["visible_s"]
                keep &= (obj.times < t0) | (obj.times > t0 + 1.0)
        return {**tracks, "object": _keep(obj, keep)}
    if name == "restamp":
        t0 = min(t.times[0] for t in tracks.values() if len(t.times))
        shift = params["start"] - t0
        return {r: _with(t, t.times + shift, t.positions, t.orientations)
                for r, t in tracks.items()}  # fmt: skip
    raise ValueError(f"unknown perturbation {name!r} (choose from {PERTURBATIONS})")


# --- checking -----------------------------------------------------------------------------------


@dataclass
class Outcome:
    """What pre-processing one session gave: demonstrations found and kept, the rejections by
    code, and the breaches of the property (``failures``: empty when it holds)."""

    found: int = 0
    kept: int = 0
    codes: Counter[str] = field(default_factory=Counter)
    failures: list[str] = field(default_factory=list)
    seconds: float = 0.0


def check_preprocessing(paths: Sequence[Path], config: SessionConfig | None = None) -> Outcome:
    """Pre-process ``paths`` as one session (``mimic.preprocess.preprocess``, no output) and
    check the property: nothing escapes but the documented "no demonstration kept" MimicError
    (then each file is analysed alone to see its demonstrations), every file is read, every
    demonstration is ok or rejected with a code of :data:`KNOWN_CODES` and a reason ``code:
    detail``, and the summary's rejection counts are the demonstrations'."""
    config = config or SessionConfig()
    out = Outcome()
    clock = time.perf_counter()
    summary_rejected = None
    try:
        res = preprocess(list(paths), config, figures=False)
        rows, infos = res.summary["files"], res.demos
        summary_rejected = res.summary["rejected"]
    except MimicError as exc:
        if not str(exc).startswith("no demonstration kept"):
            out.failures.append(f"preprocess raised {type(exc).__name__}: {exc}")
            out.seconds = time.perf_counter() - clock
            return out
        rows, infos = _analyse_each(paths, config)
    except Exception as exc:
        tb = "".join(traceback.format_exception(exc)[-3:]).strip()
        out.failures.append(f"exception escaped: {type(exc).__name__}: {exc}\n{tb}")
        out.seconds = time.perf_counter() - clock
        return out
    out.seconds = time.perf_counter() - clock
    for row in rows:
        if row["status"] != "ok":
            out.failures.append(f"file lost: {Path(row['path']).name}: {row['reason']}")
    for d in infos:
        out.found += 1
        if d.status == "ok":
            out.kept += 1
            continue
        code = d.extra.get("reason_code")
        out.codes[str(code)] += 1
        if d.status != "rejected":
            out.failures.append(f"{d.id}: status {d.status!r} (reason {d.reason!r})")
        elif code == "internal_error":
            out.failures.append(f"{d.id}: internal_error: {d.reason}")
        elif code not in KNOWN_CODES:
            out.failures.append(f"{d.id}: unknown reason code {code!r}: {d.reason}")
        elif not (d.reason or "").startswith(f"{code}: "):
            out.failures.append(f"{d.id}: reason {d.reason!r} does not start with {code!r}")
    if summary_rejected is not None and summary_rejected != dict(out.codes):
        out.failures.append(f"summary rejected {summary_rejected} != demos' {dict(out.codes)}")
    return out


def _analyse_each(paths: Sequence[Path], config: SessionConfig) -> tuple[list[dict], list]:
    """Each file's row and demonstrations when no demonstration was kept at all (the pipeline's
    own steps, its file-level containment mirrored)."""
    rows: list[dict] = []
    infos: list = []
    for p in paths:
        try:
            rec = analyse_recording(read_bodies(str(p), config, []), config, str(p))
        except MimicError as exc:
            rows.append({"path": str(p), "status": "error", "reason": str(exc)})
            continue
        except Exception as exc:
            reason = f"internal error: {type(exc).__name__}: {exc}"
            rows.append({"path": str(p), "status": "error", "reason": reason})
            continue
        rows.append({"path": str(p), "status": "ok", "reason": ""})
        infos += [d.info for d in rec.demos]
    return rows, infos


def run_draw(draw: SessionDraw, folder: Path) -> Outcome:
    """Write ``draw``'s session under ``folder`` and check its pre-processing; a failure to
    write the session is a failure of the draw too (reported, never raised)."""
    try:
        files = write_draw(draw, folder)
    except Exception as exc:
        return Outcome(failures=[f"writing the session failed: {type(exc).__name__}: {exc}"])
    config = SessionConfig.model_validate(draw.session) if draw.session else None
    return check_preprocessing(files, config)


__all__ = [
    "GENERATOR",
    "KINDS",
    "KNOWN_CODES",
    "PERTURBATIONS",
    "Outcome",
    "SessionDraw",
    "check_preprocessing",
    "draw_session",
    "perturb",
    "run_draw",
    "write_draw",
]
