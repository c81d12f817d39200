"""RTDE server (port 30004), protocol version 2, for several clients at once.

Per connection: protocol negotiation (V), controller version (v), output recipes
(O: frequency + names -> recipe id + types, NOT_FOUND refuses the recipe), input
recipes (I: ids 1, 2, ... in set-up order, IN_USE when another client already
owns a field, NOT_FOUND for unknown names), start (S) / pause (P), input data
packages (U) decoded by the recipe ids handed out, text messages (M).  Output
recipes stream after every control cycle at their own frequency (at most the
controller's).  A malformed message is answered with an error text message and
ignored; an impossible header size (the stream cannot be re-synchronised)
drops that client only.  A dropped client frees the input fields it owned.
An output recipe whose data package would not fit RTDE's 16-bit size field is
refused.  Any other fault in handling a message is logged and answered with an
error text message; a fault while streaming to one client never starves the others.
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time
from dataclasses import dataclass, field

from . import rtde_protocol as proto
from .controller import UrController
from .netutil import TcpService
from .program import describe_error

log = logging.getLogger(__name__)

RTDE_PORT = 30004
MAX_RECIPES = 255
SEND_TIMEOUT_S = 0.5
SETTLE_TIMEOUT_S = 0.25


@dataclass
class _OutputStream:
    recipe: proto.Recipe
    period: float
    next_due: float = 0.0


@dataclass
class RtdeClient:
    """Server-side state of one RTDE connection."""

    sock: socket.socket
    peer: str
    protocol_version: int = proto.PROTOCOL_VERSION
    started: bool = False
    outputs: dict[int, _OutputStream] = field(default_factory=dict)
    inputs: dict[int, proto.Recipe] = field(default_factory=dict)
    send_lock: threading.Lock = field(default_factory=threading.Lock)
    alive: bool = True
    handling: bool = False

    def send(self, msg_type: int, payload: bytes = b"") -> None:
        with self.send_lock:
            self.sock.sendall(proto.pack_message(msg_type, payload))


class RtdeServer:
    """Serves RTDE to any number of clients off one ``UrController``."""

    def __init__(self, ctrl: UrController, host: str, port: int = RTDE_PORT):
        self.ctrl = ctrl
        self.service = TcpService("rtde", host, port, self._serve)
        self._clients_lock = threading.Lock()
        self._clients: list[RtdeClient] = []
        self._owners: dict[str, RtdeClient] = {}
        ctrl.add_listener(self._broadcast)
        ctrl.add_settle_hook(self.wait_inputs_read)

    @property
    def clients(self) -> list[RtdeClient]:
        with self._clients_lock:
            return list(self._clients)

    def start(self) -> None:
        self.service.start()

    def stop(self) -> None:
        self.service.stop()

    def wait_inputs_read(self, timeout: float = SETTLE_TIMEOUT_S) -> None:
        """Wait (bounded) until no client socket holds unread or half-handled input.

        Quiet must be seen twice, a GIL switch interval apart, to cover a reader
        thread that has just returned from ``recv`` but not yet flagged itself.
        """
        deadline = time.monotonic() + timeout
        quiet = 0
        while quiet < 2 and time.monotonic() < deadline:
            clients = [c for c in self.clients if c.alive]
            try:
                readable = select.select([c.sock for c in clients], [], [], 0)[0] if clients else []
            except (OSError, ValueError):
                return
            quiet = quiet + 1 if not readable and not any(c.handling for c in clients) else 0
            time.sleep(0.005)

    # ----- connection --------------------------------------------------------
    def _serve(self, conn: socket.socket, stop: threading.Event) -> None:
        conn.settimeout(SEND_TIMEOUT_S)
        client = RtdeClient(conn, "{}:{}".format(*conn.getpeername()[:2]))
        with self._clients_lock:
            self._clients.append(client)
        buffer = bytearray()
        try:
            while not stop.is_set() and client.alive:
                try:
                    data = conn.recv(65536)
                except TimeoutError:
                    continue
                if not data:
                    break
                client.handling = True
                try:
                    buffer += data
                    try:
                        messages = proto.split_messages(buffer)
                    except proto.ProtocolError as exc:
                        log.warning("rtde: dropping %s: %s", client.peer, exc)
                        self._text(client, f"malformed header, closing: {exc}", proto.ERROR_MESSAGE)
                        break
                    for msg_type, payload in messages:
                        self._handle(client, msg_type, payload)
                finally:
                    client.handling = False
        finally:
            self._drop(client)

    def _drop(self, client: RtdeClient) -> None:
        client.alive = False
        client.started = False
        with self._clients_lock:
            if client in self._clients:
                self._clients.remove(client)
            for name in [n for n, owner in self._owners.items() if owner is client]:
                del self._owners[name]

    def _text(self, client: RtdeClient, message: str, level: int = proto.INFO_MESSAGE) -> None:
        try:
            client.send(proto.TEXT_MESSAGE, proto.encode_text_message(message, "ur_sim", level))
        except OSError:
            client.alive = False

    # ----- messages ----------------------------------------------------------
    def _handle(self, client: RtdeClient, msg_type: int, payload: bytes) -> None:
        try:
            if msg_type == proto.REQUEST_PROTOCOL_VERSION:
                version = proto.decode_protocol_request(payload)
                accepted = version == proto.PROTOCOL_VERSION
                if accepted:
                    client.protocol_version = version
                client.send(msg_type, proto.encode_bool_reply(accepted))
            elif msg_type == proto.GET_URCONTROL_VERSION:
                client.send(msg_type, proto.encode_controller_version(*self.ctrl.version))
            elif msg_type == proto.CONTROL_PACKAGE_SETUP_OUTPUTS:
                self._setup_outputs(client, payload)
            elif msg_type == proto.CONTROL_PACKAGE_SETUP_INPUTS:
                self._setup_inputs(client, payload)
            elif msg_type == proto.CONTROL_PACKAGE_START:
                with client.send_lock:
                    ok = bool(client.outputs or client.inputs)
                    if ok:
                        client.started = True
                        for stream in client.outputs.values():
                            stream.next_due = 0.0
                    client.sock.sendall(proto.pack_message(msg_type, proto.encode_bool_reply(ok)))
            elif msg_type == proto.CONTROL_PACKAGE_PAUSE:
                with client.send_lock:
                    client.started = False
                    client.sock.sendall(proto.pack_message(msg_type, proto.encode_bool_reply(True)))
            elif msg_type == proto.DATA_PACKAGE:
                self._input_package(client, payload)
            elif msg_type == proto.TEXT_MESSAGE:
                message, source, level = proto.decode_text_message(payload)
                self.ctrl.log(f"RTDE text from {source or client.peer} (level {level}): {message}")
            else:
                self._text(client, f"unknown message type {msg_type}", proto.ERROR_MESSAGE)
        except proto.ProtocolError as exc:
            self._text(client, f"refused message type {msg_type}: {exc}", proto.ERROR_MESSAGE)
        except OSError:
            raise
        except Exception as exc:  # a fault in one message must not cost the client its connection
            log.exception("rtde: message type %d from %s failed", msg_type, client.peer)
            self._text(client, f"could not handle message type {msg_type}: {describe_error(exc)}", proto.ERROR_MESSAGE)

    def _setup_outputs(self, client: RtdeClient, payload: bytes) -> None:
        frequency, names = proto.decode_output_setup(payload)
        types = [proto.OUTPUT_FIELDS.get(name, proto.NOT_FOUND) for name in names]
        size = 0 if proto.NOT_FOUND in types else proto.HEADER_SIZE + proto.recipe_payload_size(types)
        fits = size <= proto.MAX_MESSAGE_SIZE
        ok = (
            bool(names)
            and proto.NOT_FOUND not in types
            and fits
            and not client.started
            and frequency > 0.0
            and len(client.outputs) < MAX_RECIPES
        )
        if not ok and client.started:
            self._text(client, "output setup refused while synchronisation runs", proto.ERROR_MESSAGE)
        if not fits:
            self._text(
                client,
                f"output setup refused: a data package of {len(names)} fields would exceed "
                f"{proto.MAX_MESSAGE_SIZE} bytes",
                proto.ERROR_MESSAGE,
            )
        recipe_id = 0
        if ok:
            recipe_id = len(client.outputs) + 1
            rate = min(frequency, self.ctrl.frequency)
            client.outputs[recipe_id] = _OutputStream(
                proto.Recipe(recipe_id, tuple(names), tuple(types), rate), 1.0 / rate
            )
        client.send(proto.CONTROL_PACKAGE_SETUP_OUTPUTS, proto.encode_setup_reply(recipe_id, types))

    def _setup_inputs(self, client: RtdeClient, payload: bytes) -> None:
        names = proto.decode_input_setup(payload)
        with self._clients_lock:
            types = []
            for name in names:
                owner = self._owners.get(name)
                if name not in proto.INPUT_FIELDS:
                    types.append(proto.NOT_FOUND)
                elif owner is not None and owner is not client:
                    types.append(proto.IN_USE)
                else:
                    types.append(proto.INPUT_FIELDS[name])
            ok = (
                bool(names)
                and proto.NOT_FOUND not in types
                and proto.IN_USE not in types
                and not client.started
                and len(client.inputs) < MAX_RECIPES
            )
            recipe_id = 0
            if ok:
                for name in names:
                    self._owners[name] = client
                recipe_id = len(client.inputs) + 1
                client.inputs[recipe_id] = proto.Recipe(recipe_id, tuple(names), tuple(types))
        if not ok and client.started:
            self._text(client, "input setup refused while synchronisation runs", proto.ERROR_MESSAGE)
        client.send(proto.CONTROL_PACKAGE_SETUP_INPUTS, proto.encode_setup_reply(recipe_id, types))

    def _input_package(self, client: RtdeClient, payload: bytes) -> None:
        if not payload:
            raise proto.ProtocolError("empty data package")
        recipe = client.inputs.get(payload[0])
        if recipe is None:
            raise proto.ProtocolError(f"unknown input recipe id {payload[0]}")
        # Applied whether or not synchronisation was started: ur_rtde's RTDEIOInterface
        # never sends start and relies on the controller taking its inputs anyway.
        self.ctrl.write_inputs(recipe.names, recipe.unpack(payload))

    # ----- streaming ---------------------------------------------------------
    def _broadcast(self, now: float) -> None:
        """Send each due output recipe; called by the controller after every cycle."""
        for client in self.clients:
            if not client.started or not client.outputs:
                continue
            try:
                self._stream(client, now)
            except Exception as exc:  # one client's fault must not starve the others
                log.exception("rtde: streaming to %s failed, dropping it", client.peer)
                self._text(client, f"output stream failed, closing: {describe_error(exc)}", proto.ERROR_MESSAGE)
                _drop(client)

    def _stream(self, client: RtdeClient, now: float) -> None:
        """Send ``client``'s due output recipes."""
        slack = 0.5 * self.ctrl.period
        due = [s for s in client.outputs.values() if now + slack >= s.next_due]
        if not due:
            return
        with self.ctrl.lock:
            packets = [s.recipe.pack(self.ctrl.read_outputs(s.recipe.names)) for s in due]
        for stream in due:
            stream.next_due += stream.period
            if stream.next_due < now - stream.period:
                stream.next_due = now + stream.period
        frames = b"".join(proto.pack_message(proto.DATA_PACKAGE, p) for p in packets)
        if not client.send_lock.acquire(timeout=SEND_TIMEOUT_S):
            return
        try:
            if client.started:
                client.sock.sendall(frames)
        except TimeoutError:
            log.warning("rtde: client %s stopped reading, dropping it", client.peer)
            _drop(client)
        except OSError:
            log.debug("rtde: client %s went away", client.peer)
            _drop(client)
        finally:
            client.send_lock.release()


def _drop(client) -> None:
    """Mark a streaming client dead and shut its socket (its own loop then closes it)."""
    client.alive = False
    try:
        client.sock.shutdown(socket.SHUT_RDWR)
    except OSError:
        pass
