"""Stage lines on stderr for commands that run for seconds without a progress bar."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


def stage_printer(command: str) -> Callable[[str], None]:
    """A function printing ``command: stage... (t s)`` on stderr, t from its creation [s]."""
    start = time.perf_counter()

    def say(text: str) -> None:
        sys.stderr.write(f"{command}: {text}... ({time.perf_counter() - start:.1f} s)\n")
        sys.stderr.flush()

    return say
