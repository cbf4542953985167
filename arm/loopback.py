"""Loopback addresses: where the UR controller simulator may listen.

Kept apart from the simulator so that ``harvest-arm sim-ur`` refuses another host before it
imports the controller (a second or more on a loaded machine).
"""

from __future__ import annotations

import ipaddress

from arm.errors import InvalidInput

__all__ = ["check_loopback"]


def check_loopback(host: str) -> str:
    """Return ``host`` if it is an IPv4 loopback address (127.x.y.z) or ``localhost`` (as
    127.0.0.1), else raise InvalidInput."""
    if host.strip().lower() == "localhost":
        return "127.0.0.1"
    try:
        address = ipaddress.IPv4Address(host)
    except (ipaddress.AddressValueError, ValueError):
        raise InvalidInput(
            "host", host, "localhost or an IPv4 loopback address 127.x.y.z"
        ) from None
    if not address.is_loopback:
        raise InvalidInput(
            "host", host, "localhost or an IPv4 loopback address 127.x.y.z (never another host)"
        )
    return host
