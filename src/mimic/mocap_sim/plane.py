"""The catch net's plane (geometry only, no flight): the net kinds and their default slopes, and
:class:`NetPlane`, the plane :meth:`mimic.mocap_sim.config.SessionGeometry.net_plane` places.
Kept apart from :mod:`mimic.mocap_sim.net` (the catch dynamics, which need the flight model) so
that the settings module stays light to import: the command line builds its options from it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

NET_KINDS = ("flat", "slide", "drop")
#: a net kind's slope (deg) when the geometry gives none
DEFAULT_SLOPE_DEG = {"flat": 0.0, "slide": 35.0, "drop": 0.0}


@dataclass(frozen=True)
class NetPlane:
    """The catch net's plane in the throw frame (see the module docstring)."""

    net_x: float
    net_y: float
    net_z: float
    slope: float  # rad, > 0 rising away from the thrower (along -x), < 0 falling away
    length: float  # along the slope from the front edge
    half_width: float

    @property
    def normal(self) -> np.ndarray:
        return np.array([math.sin(self.slope), 0.0, math.cos(self.slope)])

    @property
    def along(self) -> np.ndarray:
        """Unit vector in the net surface away from the front edge."""
        return np.array([-math.cos(self.slope), 0.0, math.sin(self.slope)])

    @property
    def downhill(self) -> np.ndarray:
        """Unit vector down the slope in the surface (zero for a flat net)."""
        return -math.copysign(1.0, self.slope) * self.along if self.slope else np.zeros(3)

    @property
    def edge(self) -> np.ndarray:
        return np.array([self.net_x, self.net_y, self.net_z])

    def coordinate(self, p: np.ndarray) -> float:
        """Distance along the net from its front edge of the projection of ``p``."""
        return float((np.asarray(p) - self.edge) @ self.along)
