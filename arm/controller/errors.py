"""Errors of the controller: a backend that cannot be reached or refuses a command.

Execution outcomes (a stop on a fault, a refused trajectory) are returned as values in an
:class:`arm.controller.result.ExecutionResult`; these exceptions are for setup problems.
"""

from __future__ import annotations

from arm.errors import HarvestArmError


class ControllerError(HarvestArmError):
    """Base class of the controller's errors."""


class BackendUnavailable(ControllerError):
    """The arm (or its simulator) cannot be reached, or the connection was lost for good."""


class NotConnected(ControllerError):
    """A backend method that needs a connection was called before ``connect()``."""
