"""A small threaded TCP service: one accept thread, one thread per connection, clean stop."""

from __future__ import annotations

import logging
import socket
import threading
from collections.abc import Callable

log = logging.getLogger(__name__)

POLL_S = 0.2
#: Listen backlog: a burst of connects (a client pool, a test opening many sockets) is queued by the kernel
#: instead of dropped, which would make each dropped client retry its SYN after a 1 s timeout.
LISTEN_BACKLOG = max(socket.SOMAXCONN, 1024)


class TcpService:
    """Listens on ``(host, port)``; ``handler(sock, stop_event)`` serves each connection.

    ``stop()`` closes the listener and every open connection and joins all threads,
    so tests never leak sockets or threads.
    """

    def __init__(self, name: str, host: str, port: int, handler: Callable[[socket.socket, threading.Event], None]):
        self.name = name
        self.host = host
        self.port = port
        self._handler = handler
        self._stop = threading.Event()
        self._listener: socket.socket | None = None
        self._accept_thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._connections: dict[socket.socket, threading.Thread] = {}

    def start(self) -> None:
        listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            listener.bind((self.host, self.port))
        except OSError:
            listener.close()
            raise
        listener.listen(LISTEN_BACKLOG)
        listener.settimeout(POLL_S)
        self.port = listener.getsockname()[1]
        self._listener = listener
        self._stop.clear()
        self._accept_thread = threading.Thread(target=self._accept_loop, name=f"ur_sim-{self.name}-accept", daemon=True)
        self._accept_thread.start()

    def _accept_loop(self) -> None:
        assert self._listener is not None
        while not self._stop.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError as exc:  # closed by stop(), or e.g. out of file descriptors: wait, then accept again
                if self._stop.is_set():
                    break
                log.warning("%s: accept failed (%s); retrying", self.name, exc)
                self._stop.wait(POLL_S)
                continue
            try:
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                thread = threading.Thread(
                    target=self._serve, args=(conn,), name=f"ur_sim-{self.name}-conn", daemon=True
                )
                with self._lock:
                    self._connections[conn] = thread
                thread.start()
            except (OSError, RuntimeError) as exc:  # the peer already left, or no thread can be started
                log.warning("%s: could not serve a connection (%s)", self.name, exc)
                with self._lock:
                    self._connections.pop(conn, None)
                conn.close()

    def _serve(self, conn: socket.socket) -> None:
        try:
            self._handler(conn, self._stop)
        except OSError:
            pass
        except Exception:  # one broken connection must not take the service down
            log.exception("%s connection failed", self.name)
        finally:
            with self._lock:
                self._connections.pop(conn, None)
            try:
                conn.close()
            except OSError:
                pass

    def stop(self, timeout: float = 2.0) -> None:
        self._stop.set()
        if self._listener is not None:
            try:
                self._listener.shutdown(socket.SHUT_RDWR)  # wakes a blocked accept() on Linux
            except OSError:
                pass
            self._listener.close()
        if self._accept_thread is not None:
            self._accept_thread.join(timeout)
        with self._lock:
            connections = list(self._connections.items())
        for conn, _ in connections:
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        for _, thread in connections:
            thread.join(timeout)
        self._listener = None
        self._accept_thread = None


def recv_chunks(conn: socket.socket, stop: threading.Event, timeout_s: float = POLL_S):
    """Yield received byte chunks until EOF or ``stop``, polling every ``timeout_s`` so a stop is noticed."""
    conn.settimeout(timeout_s)
    while not stop.is_set():
        try:
            data = conn.recv(65536)
        except TimeoutError:
            continue
        if not data:
            return
        yield data


def recv_lines(conn: socket.socket, stop: threading.Event, max_line: int = 1 << 16):
    """Yield newline-terminated lines (without the newline) until EOF or stop.

    A line longer than ``max_line`` bytes is discarded up to its newline and
    yielded as ``None``, so the caller can refuse it and memory stays bounded.
    """
    buffer = bytearray()
    overlong = False
    for data in recv_chunks(conn, stop):
        buffer += data
        while True:
            end = buffer.find(b"\n")
            if end < 0:
                break
            line = bytes(buffer[:end])
            del buffer[: end + 1]
            if overlong:
                overlong = False
                yield None
            elif len(line) > max_line:
                yield None
            else:
                yield line.decode("utf-8", "replace").rstrip("\r")
        if len(buffer) > max_line:
            buffer.clear()
            overlong = True
