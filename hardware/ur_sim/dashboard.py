"""Dashboard server (port 29999): UR's line-based text protocol, with the controller's replies.

ur_rtde compares several replies verbatim ("Starting program", "Stopped",
"Pausing program", "Protective stop releasing") and extracts the PolyScope
version with a ``\\d+.\\d+.\\d+.\\d+`` regex, so those strings match PolyScope 5.

A program that ended with a runtime error shows as ``programState`` ``STOPPED
<name>`` (as on PolyScope); ``get last runtime error`` (a ur_sim extension, not
a PolyScope command) names the error, where PolyScope would show a popup.
"""

from __future__ import annotations

import logging
import socket
import threading

from .controller import UrController
from .netutil import TcpService, recv_lines
from .states import ROBOT_MODE_NAMES, RUNTIME_PAUSED, RUNTIME_PLAYING, RUNTIME_STATE_NAMES, SAFETY_MODE_NAMES

log = logging.getLogger(__name__)

WELCOME = "Connected: Universal Robots Dashboard Server"
DASHBOARD_PORT = 29999
#: Longest command line (bytes) answered; a longer one is discarded and refused.
MAX_COMMAND_BYTES = 4096


def polyscope_version_line(version: tuple[int, int, int, int]) -> str:
    """What ``PolyscopeVersion`` answers, e.g. ``URSoftware 5.11.1.108318 (Nov 01 2021)``."""
    return f"URSoftware {'.'.join(str(v) for v in version)} (Nov 01 2021)"


class DashboardHandler:
    """Answers dashboard commands against a controller (socket-free, for unit tests too)."""

    def __init__(self, ctrl: UrController):
        self.ctrl = ctrl

    # PolyScope's dashboard commands with their verbatim replies, one branch each: a flat table, past 60 lines.
    def reply(self, line: str) -> str:
        """The reply line to one command line; ``quit`` replies ``Disconnected``."""
        ctrl = self.ctrl
        text = line.strip()
        cmd = text.lower()
        with ctrl.lock:
            if cmd == "polyscopeversion":
                return polyscope_version_line(ctrl.version)
            if cmd == "version":
                return ".".join(str(v) for v in ctrl.version)
            if cmd == "get serial number":
                return ctrl.serial_number
            if cmd == "get robot model":
                return ctrl.robot_model
            if cmd == "is in remote control":
                return "true"
            if cmd == "robotmode":
                return f"Robotmode: {ROBOT_MODE_NAMES.get(ctrl.robot_mode, 'RUNNING')}"
            if cmd == "safetystatus":
                return f"Safetystatus: {SAFETY_MODE_NAMES.get(ctrl.safety_mode, 'NORMAL')}"
            if cmd == "safetymode":
                return f"Safetymode: {SAFETY_MODE_NAMES.get(ctrl.safety_mode, 'NORMAL')}"
            if cmd == "programstate":
                return f"{RUNTIME_STATE_NAMES[ctrl.runtime_state]} {ctrl.loaded_program_name}"
            if cmd == "running":
                return f"Program running: {'true' if ctrl.runtime_state == RUNTIME_PLAYING else 'false'}"
            if cmd == "get last runtime error":
                error = ctrl.last_runtime_error
                return "No runtime error" if error is None else f"Runtime error in {error}"
            if cmd == "get loaded program":
                if ctrl.program is None and ctrl.loaded_program_name == "<unnamed>":
                    return "No program loaded"
                return f"Loaded program: {ctrl.loaded_program_name}"
            if cmd == "isprogramsaved":
                return f"true {ctrl.loaded_program_name}"
            if cmd.startswith("load "):
                return f"File not found: {text[5:].strip()}"
            if cmd == "play":
                if ctrl.runtime_state == RUNTIME_PAUSED and ctrl.resume_program():
                    return "Starting program"
                if ctrl.runtime_state == RUNTIME_PLAYING:
                    return "Starting program"
                return "Failed to execute: play"
            if cmd == "stop":
                ctrl.stop_program()
                return "Stopped"
            if cmd == "pause":
                return "Pausing program" if ctrl.pause_program() else "Failed to execute: pause"
            if cmd == "power on":
                ctrl.power_on()
                return "Powering on"
            if cmd == "power off":
                ctrl.power_off()
                return "Powering off"
            if cmd == "brake release":
                ctrl.brake_release()
                return "Brake releasing"
            if cmd == "unlock protective stop":
                return ctrl.unlock_protective_stop()
            if cmd == "close safety popup":
                return "closing safety popup"
            if cmd == "close popup":
                return "closing popup"
            if cmd.startswith("popup"):
                return "showing popup"
            if cmd == "restart safety":
                return "Restarting safety"
            if cmd.startswith("addtolog"):
                ctrl.log(text[8:].strip())
                return "Added log message"
            if cmd.startswith("setuserrole"):
                return f"Setting user role: {text[11:].strip()}"
            if cmd == "get operational mode":
                return "NONE"
            if cmd.startswith("set operational mode"):
                return f"Operational mode '{text[20:].strip()}' is set"
            if cmd == "clear operational mode":
                return "No longer controlling the operational mode. Current operational mode: 'MANUAL'."
            if cmd == "shutdown":
                return "Shutting down"
            if cmd == "quit":
                return "Disconnected"
        return f"could not understand: '{text}'"


class DashboardServer:
    """TCP front end of ``DashboardHandler``."""

    def __init__(self, ctrl: UrController, host: str, port: int = DASHBOARD_PORT):
        self.handler = DashboardHandler(ctrl)
        self.service = TcpService("dashboard", host, port, self._serve)

    def _serve(self, conn: socket.socket, stop: threading.Event) -> None:
        conn.sendall((WELCOME + "\n").encode())
        for line in recv_lines(conn, stop, MAX_COMMAND_BYTES):
            if line is None:
                answer = f"could not understand: command longer than {MAX_COMMAND_BYTES} bytes"
            elif not line.strip():
                continue
            else:
                answer = self._answer(line)
            conn.sendall((answer + "\n").encode())
            if answer == "Disconnected":
                break

    def _answer(self, line: str) -> str:
        try:
            return self.handler.reply(line)
        except Exception:  # one failing command must not close the connection
            log.exception("ur_sim dashboard: command %r failed", line[:200])
            return f"Failed to execute: {line.strip()[:200]}"

    def start(self) -> None:
        self.service.start()

    def stop(self) -> None:
        self.service.stop()
