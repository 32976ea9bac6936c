"""The control interface: JSON lines on a Unix socket (and optionally TCP on
127.0.0.1). One request line -> one response line; ``{"cmd": "subscribe"}``
turns the connection into a stream of status lines at the status rate.

The loop is driven by its own thread; requests reach it through
:meth:`Daemon.request`, which holds the loop's lock for the duration of one
command, so a request never sees half a cycle.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import socketserver
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

MAX_LINE = 1 << 20


class _Handler(socketserver.StreamRequestHandler):
    server: Any

    def handle(self) -> None:
        on_request: Callable[[Any], dict[str, Any]] = self.server.baldwin_request
        status: Callable[[], dict[str, Any]] = self.server.status
        period: float = self.server.status_period
        stopping: threading.Event = self.server.stopping
        while not stopping.is_set():
            try:
                line = self.rfile.readline(MAX_LINE + 1)
            except (OSError, ValueError):
                return
            if not line:
                return
            if len(line) > MAX_LINE:
                self._send({"ok": False, "error": f"request longer than {MAX_LINE} bytes"})
                return
            try:
                req = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError) as err:
                self._send({"ok": False, "error": f"not JSON: {err}"})
                continue
            if isinstance(req, dict) and req.get("cmd") == "subscribe":
                self._send({"ok": True, "subscribed": True})
                while not stopping.wait(period):
                    if not self._send({"ok": True, "status": status()}):
                        return
                return
            if not self._send(on_request(req)):
                return

    def _send(self, obj: dict[str, Any]) -> bool:
        try:
            self.wfile.write((json.dumps(obj, default=str) + "\n").encode())
            self.wfile.flush()
            return True
        except (OSError, ValueError):
            return False


class _UnixServer(socketserver.ThreadingUnixStreamServer):
    daemon_threads = True


class _TcpServer(socketserver.ThreadingTCPServer):
    daemon_threads = True
    allow_reuse_address = True


class ControlServer:
    """Serves ``handle_request`` on ``path`` (mode 0660) and optionally TCP."""

    def __init__(
        self,
        path: str,
        handle_request: Callable[[Any], dict[str, Any]],
        status: Callable[[], dict[str, Any]],
        status_period: float,
        tcp_port: int = 0,
    ) -> None:
        self.path = path
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        if os.path.exists(path):
            os.unlink(path)  # a stale socket from a killed daemon
        self.stopping = threading.Event()
        self.servers: list[socketserver.BaseServer] = []
        unix = _UnixServer(path, _Handler)
        os.chmod(path, 0o660)
        self.servers.append(unix)
        self.tcp_address: tuple[str, int] | None = None
        if tcp_port:
            tcp = _TcpServer(("127.0.0.1", tcp_port), _Handler)
            self.tcp_address = tcp.server_address  # type: ignore[assignment]
            self.servers.append(tcp)
        for srv in self.servers:
            srv.baldwin_request = handle_request  # type: ignore[attr-defined]
            srv.status = status  # type: ignore[attr-defined]
            srv.status_period = status_period  # type: ignore[attr-defined]
            srv.stopping = self.stopping  # type: ignore[attr-defined]
        self._started = False
        self.threads = [
            threading.Thread(target=s.serve_forever, name="control", daemon=True)
            for s in self.servers
        ]

    def start(self) -> None:
        for t in self.threads:
            t.start()
        self._started = True

    def close(self) -> None:
        self.stopping.set()
        for srv in self.servers:
            if self._started:
                srv.shutdown()  # waits for serve_forever: only once it runs
            srv.server_close()
        with contextlib.suppress(OSError):
            os.unlink(self.path)


def request(path: str, req: dict[str, Any], timeout: float = 5.0) -> dict[str, Any]:
    """Send one request to a daemon's socket and return its response."""
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        s.connect(path)
        s.sendall((json.dumps(req) + "\n").encode())
        data = b""
        while not data.endswith(b"\n"):
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    result: dict[str, Any] = json.loads(data)
    return result
