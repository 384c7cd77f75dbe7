"""The dashboard on a socket: in the foreground (`embevo dashboard`) or on a thread beside
a run (`embevo run --dashboard`).

The socket is bound here, before uvicorn starts, so that a port in use is a one-line error
and a port of 0 gets a free one whose number is then known. Loopback unless told otherwise.
"""

from __future__ import annotations

import contextlib
import socket
import threading
from pathlib import Path

import uvicorn

from embevo.monitor.dashboard import HOST, PORT
from embevo.monitor.dashboard.app import LOOPBACK_NAMES, create_app

SHUTDOWN_GRACE = 1.0
"""Seconds a stopping server gives open pages and live sockets before it closes them:
the first Ctrl-C stops it promptly."""
WILDCARDS = ("0.0.0.0", "::", "")


def host_names(host: str) -> tuple[str, ...]:
    """The names a request may address the server by: loopback's, `host` itself, and on
    a wildcard address this machine's own names and addresses."""
    names = {*LOOPBACK_NAMES, host, f"[{host}]" if ":" in host else host}
    if host in WILDCARDS:
        machine = {socket.gethostname(), socket.getfqdn()}
        names |= machine
        for name in machine:
            with contextlib.suppress(OSError):
                names |= {info[4][0] for info in socket.getaddrinfo(name, None)}
    return tuple(sorted(n for n in names if n))


class ServeError(OSError):
    """The dashboard's socket cannot be had; the message is one line."""


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on host:port (port 0: any free one)."""
    try:
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((host, port))
        sock.listen(128)
    except OSError as error:
        raise ServeError(f"cannot serve on {host}:{port}: {error.strerror or error}") from None
    return sock


class Dashboard:
    """A dashboard app with its socket and its uvicorn server, not yet started."""

    def __init__(self, folder: Path, host: str = HOST, port: int = PORT) -> None:
        self.app = create_app(Path(folder), host_names(host))
        self.socket = bind(host, port)
        self.host = host
        self.port = self.socket.getsockname()[1]
        config = uvicorn.Config(self.app, log_level="warning", lifespan="off",
                                ws_ping_interval=None,
                                timeout_graceful_shutdown=SHUTDOWN_GRACE)
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    def serve(self) -> None:
        """Serve until Ctrl-C."""
        self.server.run(sockets=[self.socket])

    def start(self) -> Dashboard:
        """Serve from a daemon thread; returns once the server accepts connections."""
        self._thread = threading.Thread(target=self.server.run,
                                        kwargs={"sockets": [self.socket]},
                                        name="embevo-dashboard", daemon=True)
        self._thread.start()
        while not self.server.started and self._thread.is_alive():
            self._thread.join(0.01)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        if self._thread is not None:
            self._thread.join(5)
        self.socket.close()
