"""Say so on screen while numba compiles kernels (first use on a machine, or after an upgrade).

numba raises a ``numba:compile`` event only when a kernel is not in its disk cache, so a warm
machine sees nothing. On the first such event one line goes to stderr; on a terminal a spinner
with the elapsed seconds follows it while compiles go on, and the line is closed with the time
taken. ``harvest-arm warmup`` compiles everything once, ahead of time.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

#: Compiling every kernel a first ``demo`` needs, one core (2 cores, shared machine); see the
#: README's "First use" figures. Other commands compile a subset.
FIRST_USE_SECONDS = 50
SPINNER = "|/-\\"
QUIET_AFTER = 1.0  # [s] without a compile before the spinner line is closed


def _isatty(stream: TextIO) -> bool:
    try:
        return stream.isatty()
    except (ValueError, OSError):
        return False


class CompileNotice:
    """A numba event listener writing the notice to ``stream`` (stderr by default).

    Use :func:`install_compile_notice`; ``close()`` ends the line (the CLI calls it on exit).
    """

    def __init__(self, stream: TextIO | None = None, *, spinner: bool | None = None):
        self._stream = stream  # None: sys.stderr at the time of writing (it may be replaced)
        self.spinner = _isatty(self.stream) if spinner is None else spinner
        self.compiles = 0
        self.started: float | None = None
        self._depth = 0
        self._last = 0.0
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._open = False

    @property
    def stream(self) -> TextIO:
        return self._stream or sys.stderr

    def _write(self, text: str) -> None:
        try:  # a notice must never break the command (a closed or replaced stream)
            self.stream.write(text)
            self.stream.flush()
        except (ValueError, OSError):
            pass

    # numba.core.event.Listener protocol (duck-typed subclass below)
    def on_start(self, event) -> None:
        with self._lock:
            self._depth += 1
            self.compiles += 1
            if self.started is None:
                self.started = time.monotonic()
                self._announce()

    def on_end(self, event) -> None:
        with self._lock:
            self._depth = max(0, self._depth - 1)
            self._last = time.monotonic()

    def _announce(self) -> None:
        text = (
            f"compiling numba kernels (first use: up to about {FIRST_USE_SECONDS} s, cached "
            "after that; `harvest-arm warmup` compiles them all ahead of time)..."
        )
        self._open = True
        if not self.spinner:
            self._write(text + "\n")
            self._open = False
            return
        self._text = text
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        k = 0
        while True:
            with self._lock:
                if not self._open:
                    return
                idle = self._depth == 0 and time.monotonic() - self._last > QUIET_AFTER
                elapsed = time.monotonic() - (self.started or time.monotonic())
                if idle:
                    self._finish_line(elapsed)
                    return
                self._write(f"\r{self._text} {SPINNER[k % 4]} {elapsed:.0f} s")
            k += 1
            time.sleep(0.25)

    def _finish_line(self, elapsed: float) -> None:
        self._write(f"\r{self._text} done in {elapsed:.0f} s\n")
        self._open = False

    def close(self) -> None:
        """End the spinner line (if one is open) and stop listening (when installed)."""
        with self._lock:
            if self._open and self.started is not None:
                self._finish_line(time.monotonic() - self.started)
        if self in _INSTALLED:
            from numba.core import event

            event.unregister("numba:compile", self)
            _INSTALLED.remove(self)


_INSTALLED: list[CompileNotice] = []


class _Borrowed:
    """What a nested install gets: the outer notice stays open until its owner closes it."""

    def close(self) -> None:
        pass


def install_compile_notice(stream: TextIO | None = None) -> CompileNotice | _Borrowed:
    """Register a :class:`CompileNotice` for numba's compile events and return it (once per
    process: a nested call, such as ``warmup`` running ``demo``, shares the first one)."""
    if _INSTALLED:
        return _Borrowed()
    from numba.core import event

    class _Listener(CompileNotice, event.Listener):
        pass

    notice = _Listener(stream)
    event.register("numba:compile", notice)
    _INSTALLED.append(notice)
    return notice
