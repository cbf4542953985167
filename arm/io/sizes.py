"""Upper bounds on every size a user can ask for, checked before any work starts.

Each bound keeps a rejected request far below 1 GB of memory and a few seconds of work; each
is stated in the ``--help`` of the flag or command it limits. File bounds are in bytes.
"""

from __future__ import annotations

import math

from arm.errors import InvalidInput

#: Bytes of an input file, per kind of file.
MAX_FILE_BYTES = {
    "arm spec": 1 << 20,
    "URDF": 16 << 20,
    "scene": 16 << 20,
    "MoveIt scene": 16 << 20,
    "MoveIt request": 1 << 20,
    "detections": 16 << 20,
    "targets": 16 << 20,
    "calibration samples": 16 << 20,
    "calibration": 1 << 20,
    "plan": 128 << 20,
    "trajectory": 128 << 20,
    "point cloud": 64 << 20,
}
#: Default bound for a text file of a kind not listed above [bytes].
DEFAULT_FILE_BYTES = 16 << 20

#: YAML: aliases (``*name``) per document, and nodes they may add once expanded.
MAX_YAML_ALIASES = 100
MAX_YAML_ALIAS_NODES = 10_000

#: Largest magnitude of a number in a scene or targets file (positions [m], sizes [m], angles
#: [rad]): 10,000 km holds any map coordinate; beyond 1e154 squares overflow.
MAX_MAGNITUDE = 1e7

#: Entries of the lists inside input files.
MAX_DETECTIONS = 10_000
MAX_FRUITS = 10_000
MAX_OBSTACLES = 20_000
MAX_POINTS = 2_000_000
MAX_CALIBRATION_SAMPLES = 10_000

#: ``demo --fruits``; ``bench orchard --scenes`` and ``--trees`` (``--fruits``: MAX_FRUITS).
MAX_DEMO_FRUITS = 1_000
MAX_BENCH_SCENES = 1_000
MAX_BENCH_TREES = 100

#: ``workspace --samples``.
MAX_WORKSPACE_SAMPLES = 100_000_000
#: ``workspace --spot-check`` voxels (each an IK solve per direction and roll).
MAX_SPOT_CHECK = 10_000
#: Points of a workspace fruit zone grid (``--zone``, ``--zone-spacing``).
MAX_ZONE_POINTS = 2_000_000
#: Base positions of the workspace base-placement search (``--place-step``).
MAX_PLACE_CELLS = 40_000
#: ``trajectory``: total duration [s], ``--rate`` [Hz] and samples written (rate x duration).
MAX_TRAJECTORY_DURATION = 600.0
MAX_TRAJECTORY_RATE = 10_000.0
MAX_TRAJECTORY_SAMPLES = 500_000
MAX_VIA_POINTS = 1_000
#: ``execute --rate`` [Hz] and control cycles of one run (rate x plan duration).
MIN_CONTROL_RATE = 1.0
MAX_CONTROL_RATE = 5_000.0
MAX_CONTROL_CYCLES = 20_000_000


def file_limit(what: str) -> str:
    """``"16 MiB"``: the size bound of an input file of kind ``what``, for ``--help``."""
    return f"{MAX_FILE_BYTES.get(what, DEFAULT_FILE_BYTES) / (1 << 20):g} MiB"


def check_count(field: str, count: int, maximum: int, what: str = "entries") -> int:
    """``count`` if it is at most ``maximum``, else InvalidInput naming ``field``."""
    if count > maximum:
        raise InvalidInput(field, f"{count:,} {what}", f"at most {maximum:,} {what}")
    return count


def check_range(field: str, value: float, low: float, high: float, unit: str = "") -> float:
    """``value`` if it is finite and within [low, high], else InvalidInput naming ``field``."""
    if not (isinstance(value, (int, float)) and math.isfinite(value) and low <= value <= high):
        suffix = f" {unit}" if unit else ""
        raise InvalidInput(field, value, f"a number in [{low:g}, {high:g}]{suffix}")
    return float(value)
