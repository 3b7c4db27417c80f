"""A simulated session on disk: the recording (ROS 1/2 bag, Motive CSV, C3D) plus
``<out>.truth.json``, written as a pair; the format chosen from the output's name; the refusal
to replace what ``mimic simulate`` did not write; the one-line summary of what it wrote."""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from mimic.errors import ConfigError, MimicError
from mimic.io_utils import atomic_path, json_text
from mimic.mocap_sim.config import SimConfig, sim_config
from mimic.mocap_sim.families import family_format, resolve_family
from mimic.mocap_sim.session import (
    DEFAULT_EPOCH,
    FORMATS,
    MOTIVE_NAMES,
    ODOMETRY,
    TOPICS,
    SimulatedSession,
    simulate_session,
)
from mimic.mocap_sim.truth import TruthFile
from mimic.physics import Bottle
from mimic.recording.c3d import write_c3d_bodies
from mimic.recording.model import BodyTrack
from mimic.recording.motive_csv import write_motive_csv
from mimic.recording.rosbag_write import write_bag

#: Output format of a recording by its suffix (a suffix-less path is a ROS 2 bag folder).
SUFFIX_FORMATS = {
    ".bag": "ros1",
    ".db3": "ros2",
    ".mcap": "ros2-mcap",
    ".csv": "motive-csv",
    ".c3d": "c3d",
}
#: formats on the camera's frame grid (every body in every frame, NaN where lost)
GRID_FORMATS = ("motive-csv", "c3d")


def truth_path(out: str | os.PathLike[str]) -> Path:
    """``<out>.truth.json`` beside the recording (a bag folder's name without trailing slash)."""
    p = Path(out)
    return p.with_name(p.name + ".truth.json")


def output_format(
    out: str | os.PathLike[str], fmt: str | None, family_fmt: str | None = None
) -> str:
    """The recording format: ``fmt`` if given, else from ``out``'s suffix; a suffix-less path (a
    ROS 2 bag folder) is ros2 or the family's ROS 2 storage; else the family's, else ros1."""
    if fmt is not None:
        return fmt
    path = Path(out)
    by_suffix = SUFFIX_FORMATS.get(path.suffix.lower())
    if by_suffix is not None:
        return by_suffix
    if path.suffix == "":
        return family_fmt if family_fmt in ("ros2", "ros2-mcap") else "ros2"
    return family_fmt or "ros1"


def session_format(out: str | os.PathLike[str], config: SimConfig) -> str:
    """The format :func:`write_session` writes ``config``'s session to ``out`` in."""
    return output_format(out, config.format, family_format(config.family))


def check_output(out: str | os.PathLike[str], force: bool) -> None:
    """Refuse to replace ``out`` unless ``force``, and even then unless it is a recording
    ``mimic simulate`` wrote (its ``.truth.json`` beside it): MimicError naming the path."""
    out = Path(out)
    if out.exists() and not force:
        raise MimicError(f"{out}: already exists (pass --force to overwrite it)")
    if out.exists() and not truth_path(out).is_file():  # --force replaces only its own output
        raise MimicError(
            f"{out}: exists and is not a recording mimic simulate wrote (no {truth_path(out).name}"
            " beside it); not overwriting it"
        )


def _check_format(fmt: str, config: SimConfig) -> None:
    """The format and the settings that apply to some formats only (ConfigError)."""
    if fmt not in FORMATS:
        raise ConfigError(f"unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    if config.y_up and fmt != "motive-csv":
        raise ConfigError("y_up applies to the motive-csv format only")
    if fmt in GRID_FORMATS and config.forward_fill_hz is not None:
        raise ConfigError(f"forward_fill_hz applies to bags, not to {fmt} (a camera frame grid)")


def _recording_truth(truth: TruthFile, out: Path, fmt: str, config: SimConfig) -> None:
    """The truth's ``recording`` keys: the file, its format and what its stamps are."""
    truth["recording"] = {"path": out.name, "format": fmt}
    if fmt in GRID_FORMATS:
        truth["recording"]["stamps"] = "camera frame grid"
    else:
        truth["recording"]["msgtype"] = config.msgtype
        ff = truth["delivery"]["forward_fill_hz"]
        truth["recording"]["stamps"] = (
            truth["stamp_clock"] if ff is None else f"forward-filled {ff:g} Hz grid"
        )
    if fmt == "motive-csv":
        truth["recording"]["y_up"] = bool(config.y_up)


def _write_recording(
    out: Path, fmt: str, session: SimulatedSession, config: SimConfig, grid: list[BodyTrack]
) -> None:
    """The recording itself (atomically, by the format's writer); ``grid``: the frame-grid
    tracks of a Motive CSV or C3D file."""
    rate = session.truth["camera_rate_hz"]
    if fmt == "motive-csv":
        write_motive_csv(out, grid, frame_rate=rate, y_up=config.y_up)
    elif fmt == "c3d":
        write_c3d_bodies(out, grid, rate=rate)
    else:
        write_bag(
            out,
            list(session.tracks.values()),
            fmt=fmt,
            msgtype=config.msgtype,
            record_times=session.record_times,
        )


def write_session(
    config: SimConfig,
    out: str | os.PathLike[str],
    *,
    topics: Mapping[str, str] | None = None,
    bottle: Bottle | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TruthFile:
    """Simulate ``config``'s session and write it to ``out`` in its format (``config.format``,
    else from ``out``'s suffix, else the family's), plus ``<out>.truth.json``; return the truth.

    Bags get one message of ``config.msgtype`` per delivered sample (lost frames are not
    published) with the transport's record times. A Motive CSV export has every body on the
    shared frame grid (the camera's clock) with empty cells where tracking was lost (``y_up``:
    Motive's default Y-up axes; read it with ``z_up=True``). A C3D file has four markers
    ``<Body>:m1..m4`` per rigid body, centred on the published pivot, on the same frame grid
    (hidden where lost). Frame-grid formats ignore ``stamp_clock`` and count time from 0.
    """
    config = resolve_family(config)
    out = Path(out)
    fmt = session_format(out, config)
    _check_format(fmt, config)
    epoch = 0.0 if fmt in GRID_FORMATS else DEFAULT_EPOCH  # Motive's Time counts from the take
    session = simulate_session(config, topics=topics, epoch=epoch, bottle=bottle, progress=progress)
    truth = session.truth
    grid: list[BodyTrack] = []
    if fmt in GRID_FORMATS:  # the bodies by their Motive names, in the file and in the truth
        grid = session.frame_grid_tracks({truth["topics"][k]: MOTIVE_NAMES[k] for k in TOPICS})
        truth["topics"] = {k: MOTIVE_NAMES[k] for k in TOPICS}
    _recording_truth(truth, out, fmt, config)
    # the pair: the truth file is written under its temporary name first, then the recording
    # (atomically), then the truth file is renamed: a full disk in either leaves both as they were
    with atomic_path(truth_path(out)) as truth_tmp:
        truth_tmp.write_text(json_text(truth))
        _write_recording(out, fmt, session, config, grid)
    return truth


def simulate_to_file(
    out: str | os.PathLike[str],
    n_demos: int,
    seed: int,
    style: str = "compact",
    fmt: str = "ros1",
    msgtype: str = ODOMETRY,
    *,
    topics: Mapping[str, str] | None = None,
    bottle: Bottle | None = None,
    progress: Callable[[int, int], None] | None = None,
    **settings: Any,
) -> TruthFile:
    """:func:`write_session` from keywords: ``n_demos``, ``seed``, ``style``, ``fmt`` (the
    format, whatever ``out``'s suffix), ``msgtype`` and any other :class:`SimConfig` key
    (``drag_k=0.2``, ``geometry=SessionGeometry(...)``); a wrong key, type or bound is a
    ConfigError. ``simulate_to_file(out, n, seed, **family_options(name))`` writes a family."""
    config = sim_config(
        demos=n_demos, seed=seed, style=style, format=fmt, msgtype=msgtype, **settings
    )
    return write_session(config, out, topics=topics, bottle=bottle, progress=progress)
