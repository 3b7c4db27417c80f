"""Figures of the pre-processing (paper Fig. 3 and 4): one PNG per demonstration and a targets
overview. Drawn with matplotlib's Agg canvas directly (no pyplot state, safe without a display)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from mimic.preprocess.config import SessionConfig
from mimic.preprocess.events import AXES

if TYPE_CHECKING:
    from mimic.preprocess.analysis import DemoAnalysis, RecordingAnalysis


def _save(fig: Figure, path: Path) -> None:
    FigureCanvasAgg(fig)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)


def demo_figure(
    rec: RecordingAnalysis, demo: DemoAnalysis, config: SessionConfig, path: Path
) -> None:
    """Fig. 3 for one demonstration: positions, effector speed with the motion thresholds, the
    second derivative of the effector-object distance with the release threshold, the events, and
    (Fig. 4) the free-fall samples with both fitted flights and their targets."""
    ev, info = config.events, demo.info
    times = rec.grid.times
    seg = demo.segment
    ms = demo.motion_start if demo.motion_start is not None else seg.rest_start
    t0 = float(times[ms])
    e = demo.events
    lo = max(seg.rest_start, ms - int(0.5 * config.resample.rate_hz))
    hi = min(seg.end, (e.net_passed + int(0.5 * config.resample.rate_hz)) if e else seg.end)
    hi = min(hi, lo + int(8 * config.resample.rate_hz))
    sl = slice(lo, max(hi, lo + 2))
    t = times[sl] - t0
    pe = rec.grid.positions["effector"][sl]
    po = rec.grid.positions["object"][sl]

    fig = Figure(figsize=(11, 8.5), dpi=72)
    axs = fig.subplots(2, 2)
    fig.subplots_adjust(left=0.07, right=0.93, bottom=0.07, top=0.92, wspace=0.38, hspace=0.3)
    title = f"{info.id}  {info.status}" + (f" ({info.reason})" if info.reason else "")
    fig.suptitle(title if len(title) < 140 else title[:137] + "...", fontsize=12)

    ax = axs[0, 0]
    for j, (c, lab) in enumerate(zip("rgb", "xyz", strict=True)):
        ax.plot(t, pe[:, j], c, lw=1.2, label=f"effector {lab}")
        ax.plot(t, po[:, j], c + "--", lw=1.0, label=f"object {lab}")
    ax.set(xlabel="time since motion start (s)", ylabel="position (m)", title="positions")
    ax.legend(fontsize=9, ncol=2)

    ax = axs[0, 1]
    ax.plot(t, rec.speed[sl], "k", lw=1.2, label="effector speed")
    ax.axhline(
        ev.motion_speed_mps, color="tab:orange", ls=":", label=f"motion {ev.motion_speed_mps} m/s"
    )
    ax.axhline(ev.rest_speed_mps, color="tab:gray", ls=":", label=f"rest {ev.rest_speed_mps} m/s")
    ax.set(xlabel="time since motion start (s)", ylabel="speed (m/s)", title="Eq. 12: motion start")
    ax.legend(fontsize=9)

    ax = axs[1, 0]
    if "distance_dd" in demo.signals:
        loc = slice(sl.start - demo.signal_offset, sl.stop - demo.signal_offset)
        ax.plot(t, demo.signals["distance_dd"][loc], "k", lw=1.0, label="d''(effector, object)")
        ax.axhline(
            ev.release_accel_mps2, color="tab:red", ls=":", label=f"{ev.release_accel_mps2} m/s²"
        )
        ax.set_ylim(-4 * ev.release_accel_mps2, 8 * ev.release_accel_mps2)
        ax2 = ax.twinx()
        ax2.plot(t, demo.signals["distance"][loc], "tab:blue", lw=0.8)
        ax2.set_ylabel("distance (m)", color="tab:blue")
        ax.legend(fontsize=9, loc="upper left")
    ax.set(xlabel="time since motion start (s)", ylabel="m/s²", title="Eq. 13: release")

    for a in (axs[0, 0], axs[0, 1], axs[1, 0]):
        a.axvline(0.0, color="tab:green", lw=1, label="motion start")
        if info.release_time is not None:
            a.axvline(info.release_time - t0, color="tab:red", lw=1)
        if e is not None:
            a.axvspan(
                times[e.freefall[0]] - t0, times[e.freefall[1] - 1] - t0, color="0.85", zorder=0
            )
            a.axvline(e.net_passed_time - t0, color="tab:purple", lw=1)

    ax = axs[1, 1]
    axis = AXES[rec.throw_axis]
    ax.plot(po @ axis, po[:, 2], ".", ms=2, color="0.6", label="object")
    if e is not None:
        ff = rec.grid.positions["object"][e.freefall[0] : e.freefall[1]]
        ax.plot(ff @ axis, ff[:, 2], ".", ms=4, color="tab:blue", label="free fall (Eq. 14)")
        for name, style in (("parabola", "tab:orange"), ("drag", "tab:red")):
            fit = demo.fits.get(name)
            if fit is not None:
                ax.plot(
                    fit.curve_p @ axis, fit.curve_p[:, 2], color=style, lw=1, label=f"{name} fit"
                )
                ax.plot(fit.target @ axis, fit.target[2], "x", color=style, ms=8)
        net = rec.net_xyz @ axis
        ax.axvline(net, color="tab:purple", lw=1, label="net (Eq. 15)")
    ax.axhline(config.target.plane_z, color="k", lw=0.8, label="target plane")
    ax.set(
        xlabel=f"along throw axis {rec.throw_axis} (m)",
        ylabel="z (m)",
        title="Fig. 4: flight and target",
    )
    ax.legend(fontsize=9)
    _save(fig, path)


def targets_figure(recs: list[RecordingAnalysis], config: SessionConfig, path: Path) -> None:
    """Overview of all targets (world x, y) with the datum box and the net of each recording."""
    fig = Figure(figsize=(7, 6), dpi=90)
    ax = fig.subplots()
    for rec in recs:
        kept = [d for d in rec.demos if d.info.ok and d.info.target is not None]
        if kept:
            tg = np.array([d.info.target for d in kept])
            og = np.array([d.info.origin for d in kept])
            ax.plot(tg[:, 0], tg[:, 1], "o", ms=4, label=f"targets {Path(rec.source).name}")
            ax.plot(og[:, 0], og[:, 1], ".", ms=3, color="0.5")
        if np.isfinite(rec.net_xyz).all():
            ax.plot(rec.net_xyz[0], rec.net_xyz[1], "s", color="tab:purple", label="net")
    tx, ty = config.split.tolerance_xy_m
    for rec in recs:
        if rec.datum_xy is None:
            continue
        dx, dy = rec.datum_xy
        ax.add_patch(
            Rectangle(
                (dx - tx, dy - ty), 2 * tx, 2 * ty, fill=False, color="tab:green", label="datum box"
            )
        )
    ax.set(
        xlabel="x (m)",
        ylabel="y (m)",
        title=f"targets (world frame, plane z = {config.target.plane_z:g} m)",
    )
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=9)
    _save(fig, path)
