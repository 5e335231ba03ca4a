"""A minimal controller-side shim for the dynid wire protocol -- adapt ``RobotIO`` to your rig.

Runs next to (or inside) your real-time controller.  It answers the
``NetworkBackend`` of dynid-env: one COMMAND in, one control period of torque
out, one STATE back.  Everything protocol-related is here; everything
robot-related is in the four methods of :class:`RobotIO`, which you replace
with calls into your drives (EtherCAT, CAN, a vendor SDK).

The demo ``RobotIO`` is a frictionless 1-joint pendulum integrated in pure
Python, so this file runs anywhere::

    python docs/examples/real_robot_shim.py --port 5555       # terminal 1
    python -c "from dynid_env.backends.network.backend import NetworkBackend as N; \\
               b = N(address='127.0.0.1:5555'); print(b.reset([0.0])); print(b.step([0.1]))"

Only ``dynid_env.backends.network.protocol`` is imported from dynid-env; it needs only
the standard library, so you can copy that one file to the controller PC.
Safety in this shim: drives start disabled; only the session opened by the
client's HELLO counts (random session id, sequence window, optional
HMAC-SHA256 key -- required beyond loopback); garbage, foreign, forged and
replayed datagrams are dropped and counted, never acted on; a watchdog fed
only by accepted messages disables the drives when the client falls silent,
and after it only a new HELLO and RESET re-arm them; a non-finite command
disables them; torques are clipped to the effort limits.
"""

from __future__ import annotations

import argparse
import ipaddress
import math
import socket
import time

from dynid_env.backends.network import protocol as P

TORQUE_SATURATED, DISABLED = 1, 32  # status bits (see dynid_env.plugins.backend.Status)


class RobotIO:
    """Your robot.  Replace the bodies; keep the signatures (lists of floats, SI units)."""

    name = "demo-pendulum"
    n_dof = 1
    control_dt = 0.001                 # s, your control period
    effort = [5.0]                     # N*m, torque limits

    def __init__(self) -> None:
        # Demo physics: I*ddq = tau - m*g*l*sin(q), point mass on a massless rod.
        self._inertia, self._mgl = 0.05, 0.5
        self._q, self._dq, self._t = [0.0], [0.0], 0.0

    def move_to(self, q0, dq0) -> None:
        """Bring the arm to rest at ``q0`` (your homing / position controller); block until there."""
        self._q, self._dq, self._t = list(q0), list(dq0), 0.0

    def apply_torque_for_one_period(self, tau) -> None:
        """Command joint torques ``tau`` and return after one control period (your RT cycle)."""
        for _ in range(10):  # demo: 10 semi-implicit Euler sub-steps per period
            h = self.control_dt / 10
            ddq = (tau[0] - self._mgl * math.sin(self._q[0])) / self._inertia
            self._dq[0] += h * ddq
            self._q[0] += h * self._dq[0]
        self._t += self.control_dt
        self._tau = list(tau)

    def read_sensors(self):
        """Return ``(t, q, dq, tau_measured)``: controller time (s), encoders, velocities, torque sensors."""
        return self._t, list(self._q), list(self._dq), list(getattr(self, "_tau", [0.0] * self.n_dof))

    def disable_drives(self) -> None:
        """Safe stop: torque off, brakes on (whatever your rig's safe state is)."""
        self._tau = [0.0] * self.n_dof


class Shim:
    """Serves one client at a time on UDP; see docs/real-robot.md for the rules it follows.

    Admission (session, sequence window, authentication) is ``P.ControllerGate``, the same
    code the loopback RobotServer runs: garbage, foreign, forged, replayed and out-of-window
    datagrams are dropped and counted in ``gate.stats``, never acted on, and do not feed the
    watchdog.  ``key`` (>= 16 bytes) turns on HMAC-SHA256; it is required beyond loopback.
    """

    def __init__(self, robot: RobotIO, host: str = "127.0.0.1", port: int = 5555, watchdog_s: float = 0.5,
                 key: bytes | None = None):
        if key is None and not ipaddress.ip_address(socket.gethostbyname(host)).is_loopback:
            raise ValueError(f"listening on {host} beyond loopback needs a shared key (--key-file or --key-env): "
                             "anyone reaching the port could drive the arm")
        self.robot, self.watchdog_s = robot, watchdog_s
        self.gate = P.ControllerGate(key=key, session_timeout=10 * watchdog_s)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self.enabled = False
        self.armed = False     # RESET in this session since the last DISABLE
        self.tripped = False   # the watchdog fired: only a new HELLO + RESET re-arm
        self.saturated = False
        self.running = True

    def reply(self, request, msg_type, body=None, n_dof=0):
        return self.gate.reply(request, msg_type, body, n_dof=n_dof)

    def error(self, request, code, text):
        return self.reply(request, P.MsgType.ERROR, P.Error(code, text))

    def state(self, request):
        t, q, dq, tau = self.robot.read_sensors()
        status = (0 if self.enabled else DISABLED) | (TORQUE_SATURATED if self.saturated else 0)
        return self.reply(request, P.MsgType.STATE, P.State(t, status, q, dq, tau), n_dof=self.robot.n_dof)

    def disable(self):
        self.enabled = self.armed = False
        self.robot.disable_drives()

    def handle(self, msg):
        n = self.robot.n_dof
        if msg.type is P.MsgType.HELLO:  # a new session: drives off, RESET needed
            self.disable()
            self.tripped = False
            return self.reply(msg, P.MsgType.HELLO_ACK, P.HelloAck(
                self.robot.control_dt, self.watchdog_s, self.robot.name, self.robot.effort), n_dof=n)
        if msg.type in (P.MsgType.HEARTBEAT, P.MsgType.BYE):
            if msg.type is P.MsgType.BYE:
                self.disable()
            return self.reply(msg, msg.type)
        if msg.type is P.MsgType.DISABLE:
            self.disable()
            return self.state(msg)
        if self.tripped:
            return self.error(msg, P.ErrorCode.WATCHDOG, "the watchdog disabled the drives; HELLO and RESET again")
        if msg.type is P.MsgType.RESET:
            if msg.n_dof != n:
                return self.error(msg, P.ErrorCode.BAD_COMMAND, f"RESET for {msg.n_dof} joints, arm has {n}")
            self.disable()
            self.saturated = False
            self.robot.move_to(msg.body.q0, msg.body.dq0)
            self.armed = True
            return self.state(msg)
        if msg.type is P.MsgType.ENABLE:
            if not self.armed:
                return self.error(msg, P.ErrorCode.NOT_RESET, "RESET first")
            self.enabled = True
            return self.state(msg)
        if msg.type is P.MsgType.COMMAND:
            if not self.enabled:
                return self.error(msg, P.ErrorCode.NOT_ENABLED, "drives are disabled; RESET and ENABLE first")
            if msg.body.mode is not P.CommandMode.TORQUE or msg.n_dof != n:
                return self.error(msg, P.ErrorCode.BAD_COMMAND, "this shim takes TORQUE commands for all joints")
            tau = list(msg.body.tau)
            if not all(math.isfinite(v) for v in tau):
                self.disable()
                return self.error(msg, P.ErrorCode.BAD_COMMAND, "non-finite torque")
            clipped = [max(-e, min(e, v)) for v, e in zip(tau, self.robot.effort)]
            self.saturated = clipped != tau
            self.robot.apply_torque_for_one_period(clipped)
            return self.state(msg)
        return self.error(msg, P.ErrorCode.MALFORMED, f"{msg.type.name} is not a request")

    def serve_once(self) -> None:
        """Handle at most one datagram (waits up to 50 ms), then run the watchdog."""
        try:
            data, addr = self.sock.recvfrom(P.MAX_DATAGRAM)
        except TimeoutError:
            data = None
        if data is not None:
            admission = self.gate.admit(data, addr)
            if admission.verdict is P.Verdict.EXECUTE:
                self.sock.sendto(self.handle(admission.message), addr)
                if admission.message.type is P.MsgType.BYE:
                    self.gate.end()
            elif admission.verdict is not P.Verdict.DROP:  # a cached reply, BUSY or VERSION
                self.sock.sendto(admission.reply, addr)
        now = time.monotonic()
        if self.enabled and now - self.gate.last_accepted > self.watchdog_s:
            self.disable()
            self.tripped = True
        if self.gate.expire(now):
            self.disable()

    def serve_forever(self) -> None:
        while self.running:
            self.serve_once()
        self.sock.close()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=5555)
    parser.add_argument("--key-file", help="file holding the shared HMAC key (required beyond loopback)")
    parser.add_argument("--key-env", metavar="VAR", help="environment variable holding the shared HMAC key")
    args = parser.parse_args(argv)
    key = P.load_key(key_file=args.key_file, env=args.key_env)  # never a key on the command line itself
    Shim(RobotIO(), args.host, args.port, key=key).serve_forever()


if __name__ == "__main__":
    main()
