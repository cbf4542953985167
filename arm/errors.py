"""The one exception hierarchy of harvest-arm.

Every error raised for bad input derives from :class:`HarvestArmError` and renders as one line
that names the field, the value and what was expected. The CLI prints ``str(error)`` and exits
with code 2 for :class:`InvalidInput` (and its subclasses), 1 for any other
:class:`HarvestArmError`.
"""

from __future__ import annotations

from typing import Any

import numpy as np


class HarvestArmError(Exception):
    """Base class of every error harvest-arm raises on purpose."""


def _short(value: Any, limit: int = 80) -> str:
    """A one-line rendering of ``value`` for error messages.

    Long arrays and lists are cut to ``limit`` characters; a string (a path, a flag's text) is
    kept whole up to 400 characters, since its end (the file name) is what the user needs.
    """
    if isinstance(value, str):
        limit = max(limit, 400)
    if isinstance(value, np.ndarray):
        text = np.array2string(value, precision=6, separator=", ", max_line_width=10_000)
    else:
        text = repr(value)
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class InvalidInput(HarvestArmError, ValueError):
    """Input that cannot be used: names the field, the value and what was expected.

    Attributes:
        field: dotted path of the offending field (``joints[2].limits``, ``detections[4].depth``).
        value: the value found.
        expected: what would have been accepted.
    """

    def __init__(self, field: str, value: Any, expected: str):
        self.field = field
        self.value = value
        self.expected = expected
        super().__init__(f"{field}: got {_short(value)}, expected {expected}")

    def renamed(self, old: str, new: str) -> InvalidInput:
        """The same error with the field's leading ``old`` replaced by ``new``.

        A callee that only knows its argument as ``q`` reports ``q[2]``; the caller that read it
        from ``samples[3].q`` re-raises ``error.renamed("q", "samples[3].q")``. Fields that do
        not start with ``old`` (followed by nothing, ``[`` or ``.``) are kept.
        """
        field = self.field
        if field == old or field.startswith((old + "[", old + ".")):
            field = new + field[len(old) :]
        return InvalidInput(field, self.value, self.expected)


class UnknownName(InvalidInput):
    """A name that is not one of the known ones; lists the valid names."""

    def __init__(self, field: str, value: Any, known: list[str] | tuple[str, ...]):
        self.known = tuple(known)
        super().__init__(field, value, "one of " + ", ".join(self.known))


class FileFormatError(InvalidInput):
    """A file that cannot be read or parsed; ``field`` is the file path (and key when known)."""


class NoSolution(HarvestArmError):
    """A computation that has no answer for valid input (e.g. IK of an unreachable pose).

    Library code that plans returns failures as values; this is for direct calls such as
    ``ik()`` where the caller asked for an answer that does not exist.
    """


def as_numbers(value: Any) -> np.ndarray:
    """``value`` as a float64 array; ValueError unless every entry is a number.

    ``np.asarray(["615"], dtype=float)`` quietly accepts a quoted number from a file; this
    refuses strings and bools (and ragged lists) instead.
    """
    raw = np.asarray(value)
    if raw.dtype.kind not in "iuf":
        raise ValueError(f"not numbers (dtype {raw.dtype})")
    return raw.astype(float)


def numeric_array(field: str, value: Any, expected: str) -> np.ndarray:
    """:func:`as_numbers`, or InvalidInput naming ``field`` and ``expected``."""
    try:
        return as_numbers(value)
    except (TypeError, ValueError):
        raise InvalidInput(field, value, expected) from None


def check_finite_vector(field: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a float64 vector, or raise :class:`InvalidInput` naming ``field``.

    Args:
        field: name used in the error message.
        value: anything convertible to a 1-D float array.
        size: required length, or None for any length.
    """
    array = numeric_array(field, value, "a vector of numbers")
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        want = f"a vector of {size} numbers" if size is not None else "a 1-D vector"
        raise InvalidInput(field, value, want)
    if not np.all(np.isfinite(array)):
        raise InvalidInput(field, value, "finite numbers (no NaN or inf)")
    return array


def check_joint_batch(field: str, value: Any, dof: int) -> np.ndarray:
    """Return ``value`` as an (N, dof) float64 array of finite joint vectors.

    A single vector of shape (dof,) is promoted to (1, dof).
    """
    array = numeric_array(field, value, f"an (N, {dof}) array of joint values")
    if array.ndim == 1:
        array = array[None, :]
    if array.ndim != 2 or array.shape[1] != dof:
        raise InvalidInput(field, f"shape {array.shape}", f"shape (N, {dof})")
    if not np.all(np.isfinite(array)):
        bad = int(np.argwhere(~np.isfinite(array))[0][0])
        raise InvalidInput(f"{field}[{bad}]", array[bad], "finite joint values")
    return array
