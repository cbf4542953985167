"""The live viewer's two servers: the page on the port the user asked for, the scene on another.

viser serves its client page and the scene's websocket on one port, and its page cannot be
changed; this viewer's page (:mod:`planning.view.page`: render settings, tooltip) is served by
:class:`PageServer` on ``--port`` and tells the client where viser's websocket is (the same
host, a free port chosen by the system).
"""

from __future__ import annotations

import contextlib
import gzip
import io
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

PORT_TRIES = 100  # the next free port is tried this many times when one is taken


class PageServer:
    """Serves one HTML page at every path of ``http://host:port`` (the next free port when
    taken; 0: any free port), from a thread of its own until :meth:`stop`."""

    def __init__(self, host: str, port: int, html: str = ""):
        self._body = b""
        self._gzipped = b""
        self.set_html(html)
        self._http = _bind(host, port, self._handler())
        self.host = host
        self.port = int(self._http.server_address[1])
        self._thread = threading.Thread(
            target=self._http.serve_forever, name="view-page", daemon=True
        )
        self._thread.start()

    @property
    def url(self) -> str:
        """The page's address (``http://host:port``)."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def set_html(self, html: str) -> None:
        """Serve ``html`` from now on."""
        body = html.encode()
        self._body, self._gzipped = body, gzip.compress(body, compresslevel=6)

    def stop(self) -> None:
        """Stop serving and close the port."""
        self._http.shutdown()
        self._http.server_close()
        self._thread.join(timeout=5.0)

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        page = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 (the stdlib's name)
                gz = "gzip" in self.headers.get("Accept-Encoding", "")
                body = page._gzipped if gz else page._body
                self.send_response(200)
                self.send_header("Content-Type", "text/html; charset=utf-8")
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                if gz:
                    self.send_header("Content-Encoding", "gzip")
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, format: str, *args: object) -> None:  # noqa: A002
                pass  # library code does not print

        return Handler


def _bind(host: str, port: int, handler: type[BaseHTTPRequestHandler]) -> ThreadingHTTPServer:
    """An HTTP server on ``host:port`` or the next free port (OSError when none is free)."""
    error: OSError | None = None
    for k in range(PORT_TRIES if port else 1):
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                server = _server_class(host)((host, port + k), handler)
        except OSError as e:
            error = e
            continue
        server.daemon_threads = True
        return server
    assert error is not None
    raise error


def _server_class(host: str) -> type[ThreadingHTTPServer]:
    if ":" not in host:
        return ThreadingHTTPServer
    import socket

    class V6(ThreadingHTTPServer):
        address_family = socket.AF_INET6

    return V6
