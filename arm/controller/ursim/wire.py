"""RTDE framing on port 30004: a big-endian ``>HB`` header (total size, type) and a payload."""

from __future__ import annotations

import socket
import struct

HEADER = struct.Struct(">HB")

REQUEST_PROTOCOL_VERSION = ord("V")
GET_URCONTROL_VERSION = ord("v")
TEXT_MESSAGE = ord("M")
DATA_PACKAGE = ord("U")
SETUP_OUTPUTS = ord("O")
SETUP_INPUTS = ord("I")
START = ord("S")
PAUSE = ord("P")


class ConnectionClosed(Exception):
    """The peer closed the connection (or it broke) while a message was being read."""


def frame(kind: int, payload: bytes = b"") -> bytes:
    """One RTDE message: header with the total size (header included) and ``kind``."""
    return HEADER.pack(HEADER.size + len(payload), kind) + payload


def _read_exactly(sock: socket.socket, n: int) -> bytes:
    chunks = []
    while n > 0:
        chunk = sock.recv(n)
        if not chunk:
            raise ConnectionClosed
        chunks.append(chunk)
        n -= len(chunk)
    return b"".join(chunks)


def read_message(sock: socket.socket) -> tuple[int, bytes]:
    """Block until one whole message arrived; returns (type, payload).

    Raises:
        ConnectionClosed: the peer closed the socket or sent a malformed header.
    """
    size, kind = HEADER.unpack(_read_exactly(sock, HEADER.size))
    if size < HEADER.size:
        raise ConnectionClosed
    return kind, _read_exactly(sock, size - HEADER.size)
