"""Physically grounded simulator of mocap throwing sessions with ground truth.

``simulate_session(SimConfig(...))`` returns the mocap output in memory; ``write_session`` (and
``simulate_to_file``, its keyword form) writes it as a ROS 1/2 bag, a Motive CSV export (z or Y
up) or a C3D marker file plus ``<out>.truth.json``. Sessions vary what real ones vary (per-throw
drag, net kind and placement, stamp clock and drift, camera rate, marker offsets, datum and throw
direction); ``families.FAMILIES`` names a few such sessions.

The names below load their module on first use (PEP 562), so that importing the settings
(:mod:`mimic.mocap_sim.config`, which the command line does to build its options) does not load
the simulator and SciPy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from mimic.lazy import lazy_getattr

#: public name -> the module that defines it
_EXPORTS = {
    "simulate_flight": "mimic.mocap_sim.bottle",
    "solve_release_velocity": "mimic.mocap_sim.bottle",
    "THROW_AXES": "mimic.mocap_sim.config",
    "SessionGeometry": "mimic.mocap_sim.config",
    "SimConfig": "mimic.mocap_sim.config",
    "load_sim_config": "mimic.mocap_sim.config",
    "sim_config": "mimic.mocap_sim.config",
    "FAMILIES": "mimic.mocap_sim.families",
    "family_options": "mimic.mocap_sim.families",
    "resolve_family": "mimic.mocap_sim.families",
    "simulate_to_file": "mimic.mocap_sim.files",
    "truth_path": "mimic.mocap_sim.files",
    "write_session": "mimic.mocap_sim.files",
    "NET_KINDS": "mimic.mocap_sim.plane",
    "FORMATS": "mimic.mocap_sim.session",
    "MOTIVE_NAMES": "mimic.mocap_sim.session",
    "STAMP_CLOCKS": "mimic.mocap_sim.session",
    "TOPICS": "mimic.mocap_sim.session",
    "SimulatedSession": "mimic.mocap_sim.session",
    "simulate_session": "mimic.mocap_sim.session",
    "TransportConfig": "mimic.mocap_sim.transport",
    "Bottle": "mimic.physics",
}

if TYPE_CHECKING:
    from mimic.mocap_sim.bottle import simulate_flight, solve_release_velocity
    from mimic.mocap_sim.config import (
        THROW_AXES,
        SessionGeometry,
        SimConfig,
        load_sim_config,
        sim_config,
    )
    from mimic.mocap_sim.families import FAMILIES, family_options, resolve_family
    from mimic.mocap_sim.files import simulate_to_file, truth_path, write_session
    from mimic.mocap_sim.plane import NET_KINDS
    from mimic.mocap_sim.session import (
        FORMATS,
        MOTIVE_NAMES,
        STAMP_CLOCKS,
        TOPICS,
        SimulatedSession,
        simulate_session,
    )
    from mimic.mocap_sim.transport import TransportConfig
    from mimic.physics import Bottle


__getattr__ = lazy_getattr(__name__, _EXPORTS)


__all__ = [
    "Bottle",
    "FAMILIES",
    "FORMATS",
    "MOTIVE_NAMES",
    "NET_KINDS",
    "STAMP_CLOCKS",
    "SessionGeometry",
    "SimConfig",
    "SimulatedSession",
    "THROW_AXES",
    "TOPICS",
    "TransportConfig",
    "family_options",
    "load_sim_config",
    "resolve_family",
    "sim_config",
    "simulate_flight",
    "simulate_session",
    "simulate_to_file",
    "solve_release_velocity",
    "truth_path",
    "write_session",
]
