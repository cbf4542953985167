"""Statuses of a fruit (and of a stage) in a plan, as in DESIGN.md's plan JSON."""

from __future__ import annotations

PLANNED = "planned"
UNREACHABLE = "unreachable"
IN_COLLISION = "in_collision"
REJECTED = "rejected"
FAILED = "failed"

STATUSES = (PLANNED, UNREACHABLE, IN_COLLISION, REJECTED, FAILED)
