"""SIGTERM at random instants of ``dynid collect`` on the loopback network bridge (issue 14 §2).

Each try starts a loopback :class:`~dynid_env.backends.network.server.RobotServer` (planar2 on
PyBullet, in this process, logging every request it executes), runs ``dynid collect --backend
network`` against it in a subprocess, sends SIGTERM after a random delay drawn uniformly from
``[0, --max-delay]`` seconds after the process started (start-up included: imports take about
1-2 s here), and then checks:

* ``moving``: the server had executed COMMANDs when the signal was sent;
* ``exit``: the exit status (143 = 128 + SIGTERM after a safe stop);
* ``saved``: the output is a loadable :class:`~dynid_env.experiment.recording.Recording` marked
  ``complete = False`` with ``signal SIGTERM`` in its ``stop_reason`` (a signal before the run
  moved leaves no file: nothing was recorded);
* ``disable``: the server executed a DISABLE after the last motion command, and no COMMAND after
  it; ``zero``: the last COMMAND before that DISABLE was zero torque.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/collect_sigterm.py [--tries 20] [--seed 0] [--max-delay 4]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.server import RobotServer
from dynid_env.errors import DynIdError
from dynid_env.experiment.recording import Recording
from dynid_env.trajectory.fourier import FourierTrajectory


class LoggingServer(RobotServer):
    """The loopback server, keeping ``(request type, torque or None)`` of every request it executed."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.log: list[tuple[str, tuple | None]] = []

    def _execute(self, msg):
        body = msg.body if msg.type is P.MsgType.COMMAND else None
        self.log.append((msg.type.name, tuple(body.tau) if body is not None else None))
        return super()._execute(msg)


def trajectory(path: Path) -> Path:
    """A gentle 2-joint, 2 s excitation well inside planar2's limits."""
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=(2, 5)), rng.normal(size=(2, 5))
    t = np.arange(2000) / 1000.0
    q, dq, ddq = FourierTrajectory(a, b, np.zeros(2), 2.0).sample(t)
    s = min(2.0 / np.abs(dq).max(), 4.0 / np.abs(ddq).max(), 1.5 / np.abs(q).max())
    return FourierTrajectory(a * s, b * s, np.zeros(2), 2.0).save_json(path)


def one_try(traj: Path, out: Path, delay: float, periods: int) -> dict:
    with LoggingServer(watchdog_s=5.0) as server:
        host, port = server.address
        env = dict(os.environ, OMP_NUM_THREADS="1")
        start = time.monotonic()
        proc = subprocess.Popen([sys.executable, "-m", "dynid_env.cli", "collect", str(traj), "-o", str(out),
                                 "--periods", str(periods), "--backend", "network", "--address", f"{host}:{port}",
                                 "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        time.sleep(max(0.0, start + delay - time.monotonic()))
        moving = server.stats["commands"] > 0
        finished_before = proc.poll() is not None
        proc.send_signal(signal.SIGTERM)
        try:
            _, err = proc.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        log = list(server.log)
    kinds = [k for k, _ in log]
    commands = [i for i, k in enumerate(kinds) if k == "COMMAND"]
    disable = zero = False
    if commands:
        after = [i for i, k in enumerate(kinds) if k == "DISABLE" and i > commands[-1]]
        disable = bool(after)
        zero = disable and log[commands[-1]][1] is not None and not any(log[commands[-1]][1])
    saved, samples = False, 0
    if out.exists():
        try:
            rec = Recording.load(out)
            saved = rec.metadata.get("complete") is False and "signal SIGTERM" in str(rec.metadata.get("stop_reason"))
            samples = rec.n_samples
        except DynIdError as exc:
            err += f"\n(recording not loadable: {exc})"
        out.unlink()
    return {"delay": delay, "moving": moving, "finished_before": finished_before, "exit": proc.returncode,
            "commands": len(commands), "saved": saved, "samples": samples, "disable": disable, "zero": zero,
            "stderr": err.strip().splitlines()[-1] if err.strip() else ""}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tries", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-delay", type=float, default=4.0, help="latest signal, s after the start [4]")
    parser.add_argument("--periods", type=int, default=20, help="periods of 2 s to run [20]")
    parser.add_argument("--json", action="store_true", help="also print every try as JSON")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    with tempfile.TemporaryDirectory() as tmp:
        traj = trajectory(Path(tmp) / "traj.json")
        results = []
        for k in range(args.tries):
            r = one_try(traj, Path(tmp) / f"rec{k}.npz", float(rng.uniform(0.0, args.max_delay)), args.periods)
            results.append(r)
            print(f"try {k + 1:2d}: SIGTERM at {r['delay']:.2f} s, {'moving' if r['moving'] else 'not moving yet'}; "
                  f"exit {r['exit']}, {r['commands']} commands, recording "
                  f"{'saved (%d samples, incomplete)' % r['samples'] if r['saved'] else 'none'}, "
                  f"DISABLE {'yes' if r['disable'] else 'no'}{' after zero torque' if r['zero'] else ''}", flush=True)
    moving = [r for r in results if r["moving"]]
    idle = [r for r in results if not r["moving"]]
    ok_moving = [r for r in moving if r["saved"] and r["disable"] and r["exit"] == 143]
    print(f"\n{len(results)} tries: {len(moving)} signalled while the arm moved, {len(idle)} before it moved")
    print(f"  while moving: {len(ok_moving)}/{len(moving)} left a loadable partial recording and a DISABLE "
          f"(zero torque first in {sum(r['zero'] for r in moving)}/{len(moving)}), exit 143 in "
          f"{sum(r['exit'] == 143 for r in moving)}/{len(moving)}")
    if idle:
        never = [r for r in idle if not r["commands"]]
        late = [r for r in idle if r["commands"]]  # noted before the first step, stopped at it
        print(f"  before it moved: {len(never)} never commanded anything (exits {sorted({r['exit'] for r in never})}: "
              f"still importing, no backend yet, the default action ended them)"
              + (f"; {len(late)} stopped at the first step ({sum(r['disable'] for r in late)} with a DISABLE, "
                 f"exits {sorted({r['exit'] for r in late})})" if late else ""))
    if args.json:
        print(json.dumps(results, indent=1))
    return 0 if len(ok_moving) == len(moving) else 1


if __name__ == "__main__":
    sys.exit(main())
