"""Inverse kinematics: closed form for UR-type arms, numeric (LM) for any arm, one ``ik()``.

>>> from arm.model import load_arm
>>> from arm.ik import ik
>>> arm = load_arm("ur5e")
>>> result = ik(arm, arm.fk([0.1, -1.2, 1.3, -1.6, -1.5, 0.2]))
>>> result.solver, result.solutions.shape[1]
('analytic', 6)
"""

from arm.ik.analytic import AnalyticSolver
from arm.ik.geometry import UrGeometry, ur_geometry
from arm.ik.numeric import NumericIkOptions
from arm.ik.result import IkResult
from arm.ik.solve import IkBatchResult, analytic_solver, check_pose, ik, ik_batch

__all__ = [
    "AnalyticSolver",
    "IkBatchResult",
    "IkResult",
    "NumericIkOptions",
    "UrGeometry",
    "analytic_solver",
    "check_pose",
    "ik",
    "ik_batch",
    "ur_geometry",
]
