"""A stand-in for socketcand on 127.0.0.1: a bus that another process reaches, with nothing on it.

python-can's `socketcand` interface connects to it as to the daemon (its greeting, `open`,
`rawmode`) and sends it frames, which it keeps; it sends none. So a service meets a silent wire
(no drive answers) and a `firmware-sim` in its own process is heard, where the kernel has no CAN
and the in-process buses are refused for both.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Any, Final

from tests.conftest import REPO
from tests.pipes import first_line

HOST: Final = "127.0.0.1"
CHANNEL: Final = "vcan0"  # the name socketcand would open; nothing here reads it
RECV_BYTES: Final = 4096
POLL_S: Final = 0.01
JOIN_S: Final = 5.0
START_S: Final = 10.0  # a process's interpreter start and imports, on a loaded machine
HEARD_S: Final = 5.0
STOP_S: Final = 5.0

Frames = list[tuple[int, bytes]]


class SocketcandSink:
    """Use it as a context manager: it listens from entry and closes every connection on exit."""

    def __init__(self) -> None:
        self._listener = socket.create_server((HOST, 0))
        self.port: int = self._listener.getsockname()[1]
        self._lock = threading.Lock()
        self._frames: list[tuple[int, bytes]] = []
        self._connections: list[socket.socket] = []  # the acceptor's, read once it has ended
        self._threads: list[threading.Thread] = []
        self._closed = threading.Event()

    @property
    def bus(self) -> dict[str, Any]:
        """The configuration's `bus` section that reaches it."""
        return {"interface": "socketcand", "channel": CHANNEL, "host": HOST, "port": self.port}

    def set_bus(self) -> tuple[str, str]:
        """`--set` and its value, for a command line."""
        settings = ", ".join(f"{k}: {v}" for k, v in self.bus.items())
        return "--set", f"bus={{{settings}}}"

    def frames(self) -> Frames:
        """(id, data) of every frame sent to it so far, in order of arrival."""
        with self._lock:
            return list(self._frames)

    def wait_for(self, found: Callable[[Frames], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not found(self.frames()):
            if time.monotonic() > deadline:
                return False
            time.sleep(POLL_S)
        return True

    def __enter__(self) -> SocketcandSink:
        self._acceptor = self._spawn(self._accept)
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._closed.set()
        self._acceptor.join(JOIN_S)  # no connection comes after this
        for conn in self._connections:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
            conn.close()
        for thread in self._threads:
            thread.join(JOIN_S)
            assert not thread.is_alive(), f"{thread.name} did not end"
        self._listener.close()

    def _spawn(self, target: Callable[..., None], *args: Any) -> threading.Thread:
        thread = threading.Thread(target=target, args=args, name="socketcand sink", daemon=True)
        self._threads.append(thread)
        thread.start()
        return thread

    def _accept(self) -> None:
        self._listener.settimeout(POLL_S)  # a close does not wake accept(): it looks this often
        while not self._closed.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:  # closed
                return
            conn.settimeout(None)
            self._connections.append(conn)
            self._spawn(self._serve, conn)

    def _serve(self, conn: socket.socket) -> None:
        """socketcand's handshake, one reply per command as the client waits for each, then
        every `< send ID DLC BYTES... >` kept."""
        buffer = ""
        try:
            conn.sendall(b"< hi >")
            while True:
                data = conn.recv(RECV_BYTES)
                if not data:
                    return
                buffer += data.decode("ascii")
                while (end := buffer.find(">")) != -1:
                    command, buffer = buffer[buffer.find("<") + 1 : end].split(), buffer[end + 1 :]
                    if command and command[0] in ("open", "rawmode"):
                        conn.sendall(b"< ok >")
                    elif command and command[0] == "send":
                        frame = (int(command[1], 16), bytes(int(b, 16) for b in command[3:]))
                        with self._lock:
                            self._frames.append(frame)
        except OSError:  # closed, by the client or on exit
            return


def firmware_sim_heard(args: Sequence[str], heard: Callable[[Frames], bool]) -> tuple[str, Frames]:
    """`firmware-sim ARGS` in a process of its own on a stand-in, until `heard` holds of the
    frames it sent, then SIGTERM, on which it must exit 0: its first line, and those frames."""
    with SocketcandSink() as wire:
        argv = [sys.executable, "-m", "firmware_sim.cli", *args, *wire.set_bus()]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        proc = subprocess.Popen(argv, cwd=REPO, env=env, stderr=subprocess.PIPE, text=True)
        try:
            assert proc.stderr is not None
            line = first_line(proc.stderr, START_S)
            assert wire.wait_for(heard, HEARD_S), wire.frames()
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=STOP_S) == 0
        finally:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=STOP_S)
            if proc.stderr is not None:
                proc.stderr.close()
        return line, wire.frames()
