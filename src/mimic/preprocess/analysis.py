"""What pre-processing finds: per demonstration and per recording (for the dataset, the
figures and the summary), and what ``preprocess`` returns. Plain dataclasses with no logic, so
``figures`` and ``flight`` can import them without importing the pipeline."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mimic.dataset import Dataset, DemoInfo
from mimic.preprocess.events import Events
from mimic.preprocess.records import PreprocessSummary
from mimic.preprocess.resample import Grid
from mimic.preprocess.split import DwellSpot, Segment
from mimic.preprocess.target import FlightFit
from mimic.recording.clock import ClockReport


@dataclass
class DemoAnalysis:
    """Everything found about one demonstration (kept or rejected), for the dataset and figures."""

    info: DemoInfo
    segment: Segment
    code: str = "ok"
    events: Events | None = None
    motion_start: int | None = None
    fits: dict[str, FlightFit] = field(default_factory=dict)
    features: np.ndarray | None = None
    signals: dict[str, np.ndarray] = field(default_factory=dict)  # segment-local, for figures
    signal_offset: int = 0


@dataclass
class RecordingAnalysis:
    """One recording's grid and demonstrations."""

    source: str
    grid: Grid
    speed: np.ndarray
    net_xyz: np.ndarray
    demos: list[DemoAnalysis]
    warnings: list[str]
    drag_k: float | None  # the recording's estimate (1/m)
    datum_xy: tuple[float, float] | None = None  # the datum used (configured or found)
    throw_axis: str = "-x"  # the throw axis used (configured or found)
    clock: ClockReport | None = None
    spots: list[DwellSpot] = field(default_factory=list)
    drag_spread: float = 0.0  # between-throw standard deviation of k (1/m)
    split_mode: str = "datum"  # how demonstrations were split: "datum" or "windows"
    pivot_offset: list[float] | None = None  # tracked point from the object's centre of mass (m)


@dataclass
class PreprocessResult:
    """What ``preprocess`` returns: the written dataset (None without ``out``), every
    demonstration found (kept and rejected) and a summary (counts, reasons, files, timings)."""

    dataset: Dataset | None
    demos: list[DemoInfo]
    summary: PreprocessSummary
    analyses: list[RecordingAnalysis] = field(default_factory=list, repr=False)
