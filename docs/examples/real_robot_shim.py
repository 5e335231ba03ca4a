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
Safety in this shim: drives start disabled; a watchdog disables them when
the client falls silent; a malformed datagram or a non-finite command
disables them; torques are clipped to the effort limits.
"""

from __future__ import annotations

import argparse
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
    """Serves one client at a time on UDP; see docs/real-robot.md for the rules it follows."""

    def __init__(self, robot: RobotIO, host: str = "127.0.0.1", port: int = 5555, watchdog_s: float = 0.5):
        self.robot, self.watchdog_s = robot, watchdog_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((host, port))
        self.sock.settimeout(0.05)
        self.address = self.sock.getsockname()
        self.peer, self.peer_seq, self.seq, self.cache = None, 0, 0, {}
        self.enabled, self.was_reset, self.last_rx = False, False, time.monotonic()
        self.saturated = False
        self.running = True

    def reply(self, request, msg_type, body=None, n_dof=0):
        self.seq += 1
        data = P.encode(msg_type, body, seq=self.seq, ack=request.seq if request else 0,
                        n_dof=n_dof, t_echo_ns=request.t_send_ns if request else 0)
        if request is not None:
            self.cache[request.seq] = data
            self.cache.pop(request.seq - 64, None)  # keep the last 64 replies for re-sent requests
        return data

    def error(self, request, code, text):
        return self.reply(request, P.MsgType.ERROR, P.Error(code, text))

    def state(self, request):
        t, q, dq, tau = self.robot.read_sensors()
        status = (0 if self.enabled else DISABLED) | (TORQUE_SATURATED if self.saturated else 0)
        return self.reply(request, P.MsgType.STATE, P.State(t, status, q, dq, tau), n_dof=self.robot.n_dof)

    def disable(self):
        self.enabled = False
        self.robot.disable_drives()

    def handle(self, msg):
        n = self.robot.n_dof
        if msg.type is P.MsgType.HELLO:
            return self.reply(msg, P.MsgType.HELLO_ACK, P.HelloAck(
                self.robot.control_dt, self.watchdog_s, self.robot.name, self.robot.effort), n_dof=n)
        if msg.type in (P.MsgType.HEARTBEAT, P.MsgType.BYE):
            if msg.type is P.MsgType.BYE:
                self.disable()
            return self.reply(msg, msg.type)
        if msg.type is P.MsgType.RESET:
            if msg.n_dof != n:
                return self.error(msg, P.ErrorCode.BAD_COMMAND, f"RESET for {msg.n_dof} joints, arm has {n}")
            self.disable()
            self.saturated = False
            self.robot.move_to(msg.body.q0, msg.body.dq0)
            self.was_reset = True
            return self.state(msg)
        if not self.was_reset:
            return self.error(msg, P.ErrorCode.NOT_RESET, "RESET first")
        if msg.type is P.MsgType.ENABLE:
            self.enabled = True
            return self.state(msg)
        if msg.type is P.MsgType.DISABLE:
            self.disable()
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
            try:
                msg = P.decode(data)
            except P.ProtocolError as exc:
                if self.enabled:
                    self.disable()
                self.sock.sendto(self.error(None, P.ErrorCode.MALFORMED, str(exc)), addr)
                return
            if msg.type is P.MsgType.HELLO and addr != self.peer:
                if self.peer is not None and time.monotonic() - self.last_rx < self.watchdog_s:
                    self.sock.sendto(self.error(msg, P.ErrorCode.BUSY, "in use"), addr)
                    return
                self.peer, self.peer_seq, self.cache = addr, 0, {}
            if addr != self.peer:
                self.sock.sendto(self.error(msg, P.ErrorCode.BUSY, "send HELLO first"), addr)
                return
            self.last_rx = time.monotonic()
            if msg.seq <= self.peer_seq:  # a re-sent request: answer again, never execute twice
                if msg.seq in self.cache:
                    self.sock.sendto(self.cache[msg.seq], addr)
                return
            self.peer_seq = msg.seq
            self.sock.sendto(self.handle(msg), addr)
            if msg.type is P.MsgType.BYE:
                self.peer = None
        if self.enabled and time.monotonic() - self.last_rx > self.watchdog_s:
            self.disable()

    def serve_forever(self) -> None:
        while self.running:
            self.serve_once()
        self.sock.close()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=5555)
    args = parser.parse_args(argv)
    Shim(RobotIO(), args.host, args.port).serve_forever()


if __name__ == "__main__":
    main()
