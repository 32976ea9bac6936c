"""The simulator's truth, for the bench when the simulator runs in its own
process: a Unix socket answering ``{"cmd": "truth"}`` with the true axis
angles (deg, encoder frame) and velocities (deg/s) at the simulated time.
Nothing on the antenna's bus carries this; only the bench asks."""

from __future__ import annotations

import contextlib
import json
import os
import socketserver
import threading
from typing import Any

from .simulator import Simulator


class _Handler(socketserver.StreamRequestHandler):
    server: Any

    def handle(self) -> None:
        sim: Simulator = self.server.sim
        for line in self.rfile:
            try:
                req = json.loads(line)
            except ValueError:
                req = None
            if not isinstance(req, dict) or req.get("cmd") != "truth":
                reply: dict[str, Any] = {"ok": False, "error": 'expected {"cmd": "truth"}'}
            else:
                reply = {
                    "ok": True,
                    "t": sim.t,
                    "az": sim.position("az"),
                    "el": sim.position("el"),
                    "vaz": sim.velocity("az"),
                    "vel": sim.velocity("el"),
                }
            self.wfile.write((json.dumps(reply) + "\n").encode())
            self.wfile.flush()


class _Server(socketserver.ThreadingUnixStreamServer):
    daemon_threads = True


class TruthServer:
    def __init__(self, sim: Simulator, path: str) -> None:
        with contextlib.suppress(OSError):
            os.unlink(path)
        self.path = path
        self.server = _Server(path, _Handler)
        self.server.sim = sim  # type: ignore[attr-defined]
        self.thread = threading.Thread(target=self.server.serve_forever, name="truth", daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()
        with contextlib.suppress(OSError):
            os.unlink(self.path)
