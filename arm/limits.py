"""Joint limits of an arm: positions, velocities, accelerations and (optionally) jerks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from arm.errors import InvalidInput, check_finite_vector


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, every array of shape (dof,).

    Attributes:
        lower: lowest joint position [rad].
        upper: highest joint position [rad].
        velocity: largest |qd| [rad/s].
        acceleration: largest |qdd| [rad/s^2].
        jerk: largest |qddd| [rad/s^3], or None when the arm states none.
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray | None = None

    def __post_init__(self) -> None:
        dof = np.asarray(self.lower).shape[0] if np.ndim(self.lower) == 1 else -1
        names = ("lower", "upper", "velocity", "acceleration") + (
            ("jerk",) if self.jerk is not None else ()
        )
        for name in names:
            array = check_finite_vector(f"limits.{name}", getattr(self, name), dof)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        bad = np.flatnonzero(self.lower > self.upper)
        if bad.size:
            j = int(bad[0])
            raise InvalidInput(
                f"limits[{j}]", [self.lower[j], self.upper[j]], "lower <= upper [rad]"
            )
        for name in names[2:]:
            array = getattr(self, name)
            bad = np.flatnonzero(array <= 0)
            if bad.size:
                j = int(bad[0])
                raise InvalidInput(f"limits.{name}[{j}]", array[j], "a positive limit")

    @property
    def dof(self) -> int:
        """Number of joints."""
        return int(self.lower.shape[0])

    def within(self, q: np.ndarray, tolerance: float = 0.0) -> np.ndarray:
        """True where the joint vector(s) lie within the position limits.

        Args:
            q: joint positions [rad], shape (dof,) or (N, dof).
            tolerance: slack allowed beyond each limit [rad].

        Returns:
            bool, shape () or (N,).
        """
        q = np.asarray(q, dtype=float)
        ok = (q >= self.lower - tolerance) & (q <= self.upper + tolerance)
        return ok.all(axis=-1)

    def scaled(self, velocity: float = 1.0, acceleration: float = 1.0) -> JointLimits:
        """A copy with velocity and acceleration (and jerk) limits scaled by the given factors."""
        return JointLimits(
            lower=self.lower,
            upper=self.upper,
            velocity=self.velocity * velocity,
            acceleration=self.acceleration * acceleration,
            jerk=None if self.jerk is None else self.jerk * acceleration,
        )


def check_joint_limits(
    field: str,
    q: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    degrees: bool,
    fix: str = "add --deg",
) -> np.ndarray:
    """Return ``q`` [rad] when it lies within [lower, upper], else InvalidInput naming the joint.

    The message shows the value as the user typed it (degrees with ``--deg``) and, when the
    numbers would fit the limits read as degrees, says so: ``fk ur5e 0 -90 90 ...`` without
    ``--deg`` is the usual slip.

    Args:
        field: flag or file field for the message (``--ref``, ``mount.q``).
        q: joint positions [rad], shape (dof,).
        lower, upper: joint position limits [rad], shape (dof,).
        degrees: the user gave degrees (only changes how the value is shown).
        fix: what the message tells the user to do about degrees (a file field: "convert to
            rad").

    The field's index counts joints from 1, as the message does.
    """
    outside = np.flatnonzero(~((q >= lower) & (q <= upper)))  # NaN is outside too
    if outside.size == 0:
        return q
    j = int(outside[0])
    shown = float(np.degrees(q[j])) if degrees else float(q[j])
    expected = f"within joint {j + 1}'s limits [{lower[j]:.6g}, {upper[j]:.6g}] rad"
    as_degrees = np.radians(q)
    if not degrees and np.all((as_degrees >= lower) & (as_degrees <= upper)):
        expected += f" (these look like degrees: {fix})"
    raise InvalidInput(f"{field}[{j + 1}]", round(shown, 6), expected)
