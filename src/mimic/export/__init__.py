"""Exports of mimic's data to other tools' formats: a LeRobot dataset (``lerobot``) and a rerun
recording (``rrd``). Each reads the stage outputs (dataset folder, recording, TRAJ.json) through
their own loaders and writes one atomic output."""

from __future__ import annotations

from mimic.export.lerobot import LeRobotExport, export_lerobot

__all__ = ["LeRobotExport", "export_lerobot"]
