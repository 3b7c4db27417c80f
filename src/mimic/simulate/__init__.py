"""Physically grounded simulator of mocap throwing sessions with ground truth.

``simulate_session`` returns the mocap output in memory; ``simulate_to_file`` writes it as a ROS 1/2
bag or a Motive CSV export plus ``<out>.truth.json``.
"""

from mimic.simulate.bottle import BottleModel, simulate_flight, solve_release_velocity
from mimic.simulate.session import (
    FORMATS,
    MOTIVE_NAMES,
    TOPICS,
    SessionGeometry,
    SimulatedSession,
    simulate_session,
    simulate_to_file,
    truth_path,
)
from mimic.simulate.transport import TransportConfig

__all__ = [
    "FORMATS",
    "MOTIVE_NAMES",
    "TOPICS",
    "BottleModel",
    "SessionGeometry",
    "SimulatedSession",
    "TransportConfig",
    "simulate_flight",
    "simulate_session",
    "simulate_to_file",
    "solve_release_velocity",
    "truth_path",
]
