"""Loopback UR controller simulator for the real ur_rtde client (``harvest-arm sim-ur``).

:class:`URSimulator` runs the simulator in a child process (what tests use);
:class:`SimServer` runs it on threads of the calling process (what the CLI uses).
"""

from arm.controller.ursim.server import (
    SimOptions,
    SimServer,
    SimulatorError,
    check_loopback,
    parse_version,
)
from arm.controller.ursim.simulator import URSimulator

__all__ = [
    "SimOptions",
    "SimServer",
    "SimulatorError",
    "URSimulator",
    "check_loopback",
    "parse_version",
]
