"""Which recorded body plays which role (effector, object, net): by the configured names, by
their path segments, else inferred from how the bodies move."""

from __future__ import annotations

import os

import numpy as np

from mimic.errors import RecordingError
from mimic.physics import GRAVITY
from mimic.preprocess.config import SessionConfig
from mimic.recording.model import BodyTrack

ROLES = ("effector", "object", "net")


def _name_candidates(name: str) -> list[str]:
    """``name`` and its path segments, so ``/mocap_node/Bottle/Odom`` matches a body ``Bottle``."""
    return [name] + [s for s in name.split("/") if s and s != name]


def read_bodies(
    path: str | os.PathLike[str], config: SessionConfig, notes: list[str] | None = None
) -> dict[str, BodyTrack]:
    """Read the effector, object and net tracks of one recording (role -> BodyTrack).

    The configured names are tried first; if one is missing, the file's bodies are matched by the
    names' path segments (a bag topic config then also reads the session's Motive CSV export);
    failing that, the roles are inferred from the motion (:func:`infer_roles`) and what was
    chosen is appended to ``notes``. With ``[bodies] markers`` the bodies are those marker sets
    (C3D and Qualisys 3D recordings only).
    """
    from mimic.recording import read_recording

    names = {role: getattr(config.bodies, role) for role in ROLES}
    if config.bodies.markers:
        rec = read_recording(path, bodies=_marker_sets(path, config))
        first = RecordingError(
            path, f"the marker sets {sorted(rec.bodies)} are not named {sorted(names.values())}"
        )
    else:
        try:
            rec = read_recording(path, bodies=list(names.values()), z_up=config.bodies.z_up)
            return {role: rec.bodies[n] for role, n in names.items()}
        except RecordingError as exc:
            first = exc
            try:
                rec = read_recording(path, z_up=config.bodies.z_up)
            except RecordingError:
                raise first from None
    return _match_roles(path, rec.bodies, names, first, config, notes)


def _marker_sets(path: str | os.PathLike[str], config: SessionConfig) -> dict[str, list[str]]:
    """``[bodies] markers``, for a recording whose markers they can name (else RecordingError)."""
    from mimic.recording.reader import detect_format

    kind = detect_format(path)
    if kind not in ("c3d", "qualisys-tsv"):
        raise RecordingError(
            path,
            f"[bodies] markers (--bodies) name the markers of C3D and Qualisys 3D recordings; "
            f"this {kind} recording names its bodies already",
        )
    return {name: [m.strip() for m in labels] for name, labels in config.bodies.markers.items()}


def _match_roles(
    path: str | os.PathLike[str],
    bodies: dict[str, BodyTrack],
    names: dict[str, str],
    first: RecordingError,
    config: SessionConfig,
    notes: list[str] | None,
) -> dict[str, BodyTrack]:
    """Roles by the names' path segments, else inferred from the motion (``first``: why the
    configured names did not do)."""
    out = {}
    for role, n in names.items():
        hit = next((c for c in _name_candidates(n) if c in bodies), None)
        if hit is None:
            break
        out[role] = bodies[hit]
    else:
        return out
    roles = infer_roles(bodies, config.events.gravity)
    if roles is None:
        raise RecordingError(
            path,
            f"{first.args[-1] if first.args else first}; the roles could not be inferred "
            "from the motion either: set [bodies] effector, object and net",
        ) from None
    if notes is not None:
        chosen = ", ".join(f"{role} = {roles[role]!r}" for role in ROLES)
        notes.append(
            f"{path}: configured bodies not found; inferred from the motion: {chosen} "
            "(set [bodies] to choose)"
        )
    return {role: bodies[roles[role]] for role in ROLES}


def infer_roles(bodies: dict[str, BodyTrack], gravity: float = GRAVITY) -> dict[str, str] | None:
    """Which body plays which role, from how it moves (None when fewer than three bodies move
    or rest as needed): the net is the most static body (smallest spread of its positions),
    the object the one that falls freely most often (samples whose acceleration is within
    3 m/s^2 of gravity at a speed above 1 m/s), the effector the remaining body that stays
    closest to the object (median distance)."""
    stats = {}
    h = 0.04  # s: differences over this baseline are immune to stamp jitter and bursts
    for name, tr in bodies.items():
        ok = tr.valid
        if ok.sum() < 50:
            continue
        t, p = tr.times[ok], tr.positions[ok]
        spread = float(np.linalg.norm(np.std(p, axis=0)))
        grid = np.arange(t[0], t[-1], h)
        if len(grid) < 5:
            continue
        q = np.column_stack([np.interp(grid, t, p[:, i]) for i in range(3)])
        v = (q[2:] - q[:-2]) / (2 * h)
        acc = (q[2:] - 2 * q[1:-1] + q[:-2]) / h**2
        falling = np.linalg.norm(acc + [0.0, 0.0, gravity], axis=1) < 3.0
        sp = np.linalg.norm(v, axis=1)
        stats[name] = (spread, float(np.mean(falling & (sp > 1.0))), tr)
    if len(stats) < 3:
        return None
    net = min(stats, key=lambda n: stats[n][0])
    movers = [n for n in stats if n != net]
    obj = max(movers, key=lambda n: stats[n][1])
    rest = [n for n in movers if n != obj]
    to = stats[obj][2]

    def median_distance(n: str) -> float:
        tr = stats[n][2]
        ok = tr.valid
        p = np.column_stack(
            [np.interp(to.times, tr.times[ok], tr.positions[ok, i]) for i in range(3)]
        )
        d = np.linalg.norm(p - to.positions, axis=1)
        return float(np.nanmedian(d))

    eff = min(rest, key=median_distance)
    return {"effector": eff, "object": obj, "net": net}
