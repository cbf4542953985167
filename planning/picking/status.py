"""Statuses of a fruit (and of a stage) in a plan: the plan contract's
:class:`arm.plan_document.FruitStatus` (members compare equal to their JSON strings)."""

from __future__ import annotations

from arm.plan_document import FruitStatus

PLANNED = FruitStatus.PLANNED
UNREACHABLE = FruitStatus.UNREACHABLE
IN_COLLISION = FruitStatus.IN_COLLISION
REJECTED = FruitStatus.REJECTED
FAILED = FruitStatus.FAILED

STATUSES = tuple(FruitStatus)
