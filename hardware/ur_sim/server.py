"""``UrSimServer``: dashboard, script and RTDE servers around one simulated controller.

ur_rtde connects to fixed ports (29999 dashboard, 30003 script, 30004 RTDE), so
parallel simulators use distinct loopback addresses (127.0.0.2, 127.0.0.3, ...)
rather than distinct ports; the ports can still be overridden for other clients.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Sequence

from .arm import BoxEnvelope, KinematicArm, SimArm
from .controller import UrController
from .dashboard import DASHBOARD_PORT, DashboardServer
from .rtde_server import RTDE_PORT, RtdeServer
from .script_server import SCRIPT_PORTS, ScriptServer

#: Environment variable through which :class:`SubprocessServer` tells its child the parent's pid.
PARENT_ENV = "MJX_PUSH_UR_SIM_PARENT"

DEFAULT_PORTS = {"dashboard": DASHBOARD_PORT, "script": SCRIPT_PORTS, "rtde": RTDE_PORT}


class UrSimServer:
    """A UR5 controller stand-in on ``host``; use ``start()``/``stop()`` or ``with``."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        arm: SimArm | None = None,
        frequency: float = 500.0,
        ports: dict | None = None,
        unlock_delay_s: float = 5.0,
        version: tuple[int, int, int, int] = (5, 11, 1, 108318),
    ):
        ports = {**DEFAULT_PORTS, **(ports or {})}
        self.host = host
        self.controller = UrController(arm=arm, frequency=frequency, version=version, unlock_delay_s=unlock_delay_s)
        self.dashboard = DashboardServer(self.controller, host, ports["dashboard"])
        self.script = ScriptServer(self.controller, host, ports["script"])
        self.rtde = RtdeServer(self.controller, host, ports["rtde"])
        self._running = False

    @property
    def arm(self) -> SimArm:
        return self.controller.arm

    def start(self) -> UrSimServer:
        """Start the control loop, then RTDE, script and dashboard (last: it answering means all are up)."""
        if self._running:
            return self
        self.controller.start()
        started = []
        try:
            for part in (self.rtde, self.script, self.dashboard):
                part.start()
                started.append(part)
        except OSError:
            for part in reversed(started):
                part.stop()
            self.controller.stop()
            raise
        self._running = True
        return self

    def stop(self) -> None:
        if not self._running:
            return
        self._running = False
        self.rtde.stop()
        self.script.stop()
        self.dashboard.stop()
        self.controller.stop()

    def __enter__(self) -> UrSimServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mjx-push ur-sim",
        description="Simulated UR5 controller: dashboard, script and RTDE servers for ur_rtde.",
    )
    parser.add_argument("--host", default="127.0.0.1", help="loopback address to serve on (default 127.0.0.1)")
    parser.add_argument(
        "--frequency", type=float, default=500.0, help="control cycle and maximum RTDE rate in Hz (default 500)"
    )
    parser.add_argument(
        "--envelope",
        type=BoxEnvelope.parse,
        default=None,
        metavar="XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX",
        help="TCP workspace box in metres (base frame); leaving it raises a protective stop",
    )
    parser.add_argument(
        "--arm",
        default=None,
        metavar="MODULE:FACTORY",
        help="build the arm with FACTORY() from MODULE (e.g. a physics twin) instead of the kinematic UR5",
    )
    parser.add_argument(
        "--unlock-delay", type=float, default=5.0, help="seconds before a protective stop may be unlocked (default 5)"
    )
    parser.add_argument("--verbose", action="store_true", help="log controller messages")
    twin = parser.add_argument_group(
        "MuJoCo twin (--twin OBJECT)",
        "back the arm with the C MuJoCo push scene: the TacTip on the tool pushes OBJECT on planar foam, and the "
        "simulated TacTip's frames are served on --tactip-port (see hardware/README.md)",
    )
    twin.add_argument(
        "--twin",
        default=None,
        metavar="OBJECT",
        help="object to push: a built-in name (blue_square) or an object file "
        "(scenes/examples/objects/t_block.yaml; docs/objects.md)",
    )
    twin.add_argument(
        "--twin-start",
        default="0,0,0,0,0,0",
        metavar="POSE",
        help="work-frame start pose the object is placed in front of (mm, deg; default start 1). "
        "Pass the same --start to mjx-push deploy",
    )
    twin.add_argument(
        "--twin-placement",
        default="face",
        choices=("face", "corner", "yaw"),
        help="which side of the object faces the tip (default face)",
    )
    twin.add_argument("--twin-offset-mm", type=float, default=0.0, help="contact offset along the face (mm)")
    twin.add_argument("--twin-angle-deg", type=float, default=0.0, help="contact angle (deg)")
    twin.add_argument(
        "--twin-lift-mm",
        type=float,
        default=40.0,
        help="the arm starts with the sensor this far above the start pose (mm, default 40)",
    )
    twin.add_argument(
        "--twin-mount-pose",
        default=None,
        metavar="POSE",
        help="physical sensor mount ^F p_S (mm, deg); default the robot config's assumed "
        "right-angle mount 0,-80,50,90,90,0",
    )
    twin.add_argument(
        "--twin-max-force-n",
        type=float,
        default=40.0,
        help="tip-object force (N) that raises a protective stop (default 40)",
    )
    twin.add_argument(
        "--twin-max-indent-mm",
        type=float,
        default=3.0,
        help="how far the tip may dip into the foam before a protective stop (mm, default 3)",
    )
    twin.add_argument(
        "--tactip-port", type=int, default=None, help="port of the simulated TacTip frame server (default 30100)"
    )
    twin.add_argument("--seed", type=int, default=0, help="seed of the rendered frames' nuisance (default 0)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the simulator until interrupted (``mjx-push ur-sim`` / ``python -m mjx_push.hardware.ur_sim``)."""
    _die_with_parent()
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(message)s")
    tactip = None
    if args.arm is not None and args.twin is not None:
        parser.error("--arm and --twin are alternatives: pick one")
    if args.twin is None and (args.tactip_port is not None):
        parser.error("--tactip-port needs --twin OBJECT")
    if args.arm is not None:
        if args.envelope is not None:
            parser.error(
                "--envelope applies to the default kinematic arm and the twin only; configure your arm's own envelope"
            )
        arm = load_arm_factory(args.arm)()
    elif args.twin is not None:
        # the twin's MuJoCo, MJX and JAX load only with --twin: the kinematic ur-sim starts in a fraction of a second
        from .twin_arm import build_twin  # noqa: PLC0415 - heavy, and only for --twin

        try:
            arm, tactip = build_twin(args)
        except ValueError as e:  # bad --twin-* values (a ConfigError is a ValueError)
            parser.error(str(e))
    else:
        arm = KinematicArm(envelope=args.envelope)
    server = UrSimServer(args.host, arm=arm, frequency=args.frequency, unlock_delay_s=args.unlock_delay)
    done = threading.Event()
    previous = signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        if tactip is not None:
            tactip.start()  # before the dashboard answers: SubprocessServer waits for that
        with server:
            extra = f", TacTip frames {tactip.service.port}" if tactip is not None else ""
            what = f"MuJoCo twin pushing {args.twin}" if tactip is not None else "UR5 controller stand-in"
            print(f"ur_sim: {what} on {args.host} (dashboard 29999, script 30002/30003, RTDE 30004{extra})", flush=True)
            try:
                while not done.wait(0.1):
                    pass
            except KeyboardInterrupt:
                pass
    finally:
        if tactip is not None:
            tactip.stop()
        signal.signal(signal.SIGTERM, previous)
    return 0


def load_arm_factory(spec: str):
    """The callable named by ``"package.module:factory"``."""
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise ValueError(f"--arm needs MODULE:FACTORY, got {spec!r}")
    return getattr(importlib.import_module(module_name), attr)


class SubprocessServer:
    """Runs the simulator in a child process (``python -m mjx_push.hardware.ur_sim``).

    ur_rtde's Python constructors block on the network while holding the GIL, so
    a ``UrSimServer`` in the same interpreter as an ``RTDEControlInterface`` or
    ``RTDEReceiveInterface`` deadlocks; clients in Python use this instead.
    """

    def __init__(self, host: str, args: Sequence[str] = (), startup_timeout: float = 15.0):
        self.host = host
        self.args = list(args)
        self.startup_timeout = startup_timeout
        self.process: subprocess.Popen | None = None

    def start(self) -> SubprocessServer:
        cmd = [sys.executable, "-m", "mjx_push.hardware.ur_sim", "--host", self.host, *self.args]
        # No preexec_fn: running Python in a forked child of a multithreaded parent (JAX, ur_rtde) can
        # deadlock; the child arms its own parent-death signal instead (see _die_with_parent).
        env = dict(os.environ, **{PARENT_ENV: str(os.getpid())})
        self.process = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, env=env)
        deadline = time.monotonic() + self.startup_timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"ur_sim exited with code {self.process.returncode}")
            if _dashboard_answers(self.host, DASHBOARD_PORT):
                return self
            time.sleep(0.05)
        self.stop()
        raise TimeoutError(f"ur_sim did not come up on {self.host} within {self.startup_timeout} s")

    def stop(self) -> None:
        if self.process is None:
            return
        self.process.terminate()
        try:
            self.process.wait(5.0)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(5.0)
        self.process = None

    def __enter__(self) -> SubprocessServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def _die_with_parent() -> None:
    """In a child of :class:`SubprocessServer`: ask Linux to SIGTERM us when the parent dies (no orphans).

    Called by :func:`main` after exec when :data:`PARENT_ENV` names the parent; if the parent is
    already gone by then, exit at once.
    """
    parent = os.environ.pop(PARENT_ENV, None)
    if parent is None:
        return
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != int(parent):
        sys.exit(0)


def _dashboard_answers(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.5) as sock:
            sock.settimeout(0.5)
            return sock.recv(256).startswith(b"Connected")
    except OSError:
        return False
