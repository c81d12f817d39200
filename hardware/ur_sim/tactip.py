"""The twin's TacTip camera over loopback: a frame server in ``mjx-push ur-sim --twin`` and its client.

A real TacTip is a USB camera on the computer that runs the deploy loop, not
part of the UR controller; the simulated one lives in the ur-sim process,
next to the physics it images. So the server renders frames on request from
the twin's current sensor and object poses and sends them on
:data:`TACTIP_PORT` of the simulator's address, and :class:`UrSimTacTip` is a
frame source with the interface of :class:`mjx_push.hardware.camera.TacTipCamera`
(``latest(timeout_s, newer_than) -> (frame, t)``, ``close()``), which is all
the deploy loop uses. Rendering on request (not streaming) means a frame is
always taken after the request, so it can never be stale, and the simulator
spends no CPU on frames nobody reads.

Protocol (TCP, one request per line, any number per connection):

* ``FRAME`` -> a rendered frame of the sensor as it is now;
* ``STATE`` -> the same header without an image (poses for evaluation, as an
  object tracker would give on a real rig).

Each reply is ``b"TTIP"``, a big-endian ``uint32`` header length, a UTF-8 JSON
header and ``header["nbytes"]`` bytes of image (``uint8``, ``header["shape"]``,
row-major). The header holds ``t_sim`` (physics time, s), ``T_base_sensor``
and ``T_base_object`` (4x4, mm), ``contact`` (the true contact pose ^F p_S, mm /
deg), ``protective_stop`` and ``index`` (frames rendered so far); an unknown
request gets ``{"error": ...}`` and no image.
"""

from __future__ import annotations

import json
import logging
import socket
import struct
import threading
import time

import numpy as np

from mjx_push.hardware.camera import CameraError
from mjx_push.hardware.safety import FrameTimeout

from .netutil import TcpService, recv_lines

log = logging.getLogger(__name__)

#: Port of the simulated TacTip's frame server (next to the UR ports on the same address).
TACTIP_PORT = 30100
MAGIC = b"TTIP"


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(min(n - len(buf), 1 << 20))
        if not chunk:
            raise ConnectionError("the TacTip frame server closed the connection")
        buf += chunk
    return bytes(buf)


def encode_reply(header: dict, payload: bytes = b"") -> bytes:
    header = dict(header, nbytes=len(payload))
    h = json.dumps(header).encode()
    return MAGIC + struct.pack(">I", len(h)) + h + payload


class TacTipServer:
    """Serves frames of ``arm`` (a :class:`~.twin_arm.TwinArm`) rendered by ``renderer`` (a ``TacTipRenderer``)."""

    def __init__(self, arm, renderer, host: str = "127.0.0.1", port: int = TACTIP_PORT):
        self.arm = arm
        self.renderer = renderer
        self.index = 0
        self._lock = threading.Lock()  # one render at a time (keeps the nuisance sequence deterministic)
        self.service = TcpService("tactip", host, port, self._handle)

    def warm_up(self) -> None:
        """Compile the renderer and the contact pose (seconds on a CPU) before the first client asks."""
        T_BS, T_BO, _ = self.arm.snapshot()
        self.renderer.frame(T_BS, T_BO, 0)
        self.renderer.true_contact(T_BS, T_BO)

    def start(self) -> TacTipServer:
        self.service.start()
        return self

    def stop(self) -> None:
        self.service.stop()

    def reply(self, request: str) -> bytes:
        """The reply bytes to one request line (socket-free, for tests)."""
        cmd = request.strip().upper()
        if cmd not in ("FRAME", "STATE"):
            return encode_reply({"error": f"unknown request {request.strip()!r}; allowed: FRAME, STATE"})
        T_BS, T_BO, t_sim = self.arm.snapshot()
        header = {
            "t_sim": t_sim,
            "T_base_sensor": T_BS.tolist(),
            "T_base_object": T_BO.tolist(),
            "contact": self.renderer.true_contact(T_BS, T_BO).tolist(),
            "protective_stop": bool(self.arm.protective_stop),
        }
        if cmd == "STATE":
            return encode_reply(dict(header, index=self.index))
        with self._lock:
            self.index += 1
            img = np.ascontiguousarray(self.renderer.frame(T_BS, T_BO, self.index), np.uint8)
            index = self.index
        return encode_reply(dict(header, index=index, shape=list(img.shape), dtype="uint8"), img.tobytes())

    def _handle(self, conn: socket.socket, stop: threading.Event) -> None:
        for line in recv_lines(conn, stop, 1024):
            if line is None:
                conn.sendall(encode_reply({"error": "request longer than 1024 bytes; allowed: FRAME, STATE"}))
            elif line.strip():
                try:
                    reply = self.reply(line)
                except Exception as exc:  # a failed render answers an error; the connection serves on
                    log.exception("ur_sim tactip: request %r failed", line[:100])
                    reply = encode_reply({"error": f"{type(exc).__name__}: {str(exc)[:200]}"})
                conn.sendall(reply)


class UrSimTacTip:
    """Client of :class:`TacTipServer`: a frame source like ``TacTipCamera`` (``latest``, ``close``).

    ``latest`` asks for a frame rendered now; its stamp is the
    ``time.monotonic()`` at which the request was sent (the frame shows the
    twin at or after that moment). No reply within ``timeout_s`` raises
    :class:`mjx_push.hardware.safety.FrameTimeout`; a refused or dropped
    connection raises :class:`mjx_push.hardware.camera.CameraError`.
    ``last_info`` holds the reply header (ground truth) of the last frame.
    """

    def __init__(self, host: str, port: int = TACTIP_PORT, connect_timeout_s: float = 2.0):
        self.host = host
        self.port = int(port)
        self.connect_timeout_s = connect_timeout_s
        self.source = f"ur-sim TacTip at {host}:{port}"
        self._sock: socket.socket | None = None
        self.last_info: dict | None = None

    def _connect(self) -> socket.socket:
        if self._sock is None:
            try:
                self._sock = socket.create_connection((self.host, self.port), timeout=self.connect_timeout_s)
            except OSError as e:
                raise CameraError(
                    f"cannot reach the {self.source} (is `mjx-push ur-sim --twin ...` running?): {e}"
                ) from e
            self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        return self._sock

    def request(self, what: str, timeout_s: float = 2.0) -> tuple[dict, np.ndarray | None]:
        """Send ``FRAME`` or ``STATE``; returns ``(header, image or None)``."""
        sock = self._connect()
        sock.settimeout(timeout_s)
        try:
            sock.sendall(what.encode() + b"\n")
            head = _recv_exact(sock, 8)
            if head[:4] != MAGIC:
                raise CameraError(f"{self.source}: bad reply {head!r}")
            header = json.loads(_recv_exact(sock, struct.unpack(">I", head[4:])[0]))
            payload = _recv_exact(sock, int(header.get("nbytes", 0)))
        except TimeoutError:
            self.close()
            raise FrameTimeout(f"no frame from the {self.source} within {timeout_s:.3f} s") from None
        except (ConnectionError, OSError) as e:
            self.close()
            raise CameraError(f"{self.source}: {e}") from e
        if "error" in header:
            raise CameraError(f"{self.source}: {header['error']}")
        img = None
        if payload:
            img = np.frombuffer(payload, np.uint8).reshape(header["shape"]).copy()
        return header, img

    def latest(self, timeout_s: float = 1.0, newer_than: float | None = None) -> tuple[np.ndarray, float]:
        t = time.monotonic()
        header, img = self.request("FRAME", timeout_s)
        self.last_info = header
        return img, t

    def state(self, timeout_s: float = 2.0) -> dict:
        """The twin's poses now (``STATE``): ``T_base_sensor``, ``T_base_object`` (4x4 mm), ``contact``, ``t_sim``."""
        return self.request("STATE", timeout_s)[0]

    def close(self) -> None:
        if self._sock is not None:
            try:
                self._sock.close()
            except OSError:
                pass
            self._sock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
