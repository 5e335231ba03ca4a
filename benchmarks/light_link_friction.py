"""Simulated friction on light links (issue 17 section 6): accuracy against an independent reference, and speed.

1. Accuracy.  The xArm7-like arm (tests/data/xarm7_like.urdf: 0.2 kg wrist, ZZ7 = 1.4e-4 kg m^2,
   URDF damping 2 and friction 1) under a fixed torque program (gravity hold plus sinusoids, held
   over each 1 ms control step) for 0.3 s, simulated by the PyBullet backend with the implicit
   (backward-Euler) and the explicit friction update, against a stiff ``scipy`` solve (Radau,
   rtol 1e-9) of the *model's* forward dynamics ``M(q) ddq = tau - h(q, dq) - Fv dq - Fc tanh(dq/eps)``
   with the same ``eps`` -- the regressor's rigid-body model, not PyBullet's.  Printed: the
   largest joint position and velocity error over the run.
2. Speed.  CPU time per control step (1 ms) of ``PyBulletBackend.step`` for planar2, the
   xArm7-like arm and xarm6, each scheme (best of 3 rounds of 2000 steps, ``time.process_time``).

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/light_link_friction.py [--seconds 0.3]
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

XARM7 = str(Path(__file__).resolve().parents[1] / "tests" / "data" / "xarm7_like.urdf")


def torque_program(model, q0, n_steps):
    hold = model.inverse_dynamics(q0[None], np.zeros((1, model.n_dof)), np.zeros((1, model.n_dof)))[0]
    k = np.arange(n_steps)[:, None]
    amp = 0.1 * np.asarray(model.limits.effort, dtype=float)
    return hold + amp * np.sin(2 * np.pi * (1.0 + 0.4 * np.arange(model.n_dof)) * k * 1e-3)


def reference(model, q0, taus, eps, dt=1e-3):
    """Stiff solve of the model's forward dynamics with tanh Coulomb friction, per control interval."""
    from scipy.integrate import solve_ivp

    n = model.n_dof
    rigid = model.theta.copy()
    fv = np.asarray(model.friction_viscous, dtype=float)
    fc = np.asarray(model.friction_coulomb, dtype=float)
    for name in ("FV", "FC"):
        rigid[model._col(name)] = 0.0

    def rhs(_t, x, tau):
        q, dq = x[:n], x[n:]
        M = model.mass_matrix(q[None], rigid)[0]
        h = model.inverse_dynamics(q[None], dq[None], np.zeros((1, n)), rigid)[0]
        return np.concatenate([dq, np.linalg.solve(M, tau - h - fv * dq - fc * np.tanh(dq / eps))])

    x = np.concatenate([q0, np.zeros(n)])
    out = []
    for tau in taus:
        sol = solve_ivp(rhs, (0.0, dt), x, method="Radau", rtol=1e-9, atol=1e-12, args=(tau,))
        x = sol.y[:, -1]
        out.append(x.copy())
    return np.array(out)


def simulate(model, q0, taus, update):
    from dynid_env.backends.pybullet_backend import PyBulletBackend

    with PyBulletBackend(model=model, friction_update=update) as b:
        b.reset(q0)
        states = [b.step(tau) for tau in taus]
        label = f"{update} (physics_dt {b.physics_dt:.3g} s, eps_7 {b.coulomb_eps_per_joint[-1]:.3g} rad/s)"
    return np.array([np.concatenate([s.truth["q"], s.truth["dq"]]) for s in states]), label


def accuracy(seconds: float) -> None:
    from dynid_env.model.robots import load_robot

    model = load_robot(XARM7)
    n = model.n_dof
    q0 = np.full(n, 0.2)
    taus = torque_program(model, q0, int(round(seconds / 1e-3)))
    print(f"1. xArm7-like arm, {seconds:g} s of a fixed torque program, against a Radau solve of the model's "
          "forward dynamics (same eps)")
    for update in ("implicit", "explicit"):
        sim, label = simulate(model, q0, taus, update)
        from dynid_env.backends.pybullet_backend import PyBulletBackend

        with PyBulletBackend(model=model, friction_update=update) as b:
            eps = b.coulomb_eps_per_joint
        t0 = time.process_time()
        ref = reference(model, q0, taus, eps)
        q_err = np.abs(sim[:, :n] - ref[:, :n]).max(axis=0)
        dq_err = np.abs(sim[:, n:] - ref[:, n:]).max(axis=0)
        fmt = {"float_kind": lambda x: f"{x:.1e}"}
        print(f"  {label}:\n    max |q - q_ref|   {np.array2string(q_err, formatter=fmt)} rad\n"
              f"    max |dq - dq_ref| {np.array2string(dq_err, formatter=fmt)} rad/s\n"
              f"    (max |dq_ref| {np.array2string(np.abs(ref[:, n:]).max(axis=0), formatter=fmt)} rad/s; "
              f"reference solve {time.process_time() - t0:.1f} s CPU)")


def speed() -> None:
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.model.robots import load_robot

    print("2. CPU time per 1 ms control step (best of 3 x 2000 steps)")
    for robot in ("planar2", XARM7, "xarm6"):
        model = load_robot(robot)
        n = model.n_dof
        q0 = np.array([0.3, 0.2]) if robot == "planar2" else np.zeros(n)
        taus = torque_program(model, q0, 2000).tolist()
        for update in ("explicit", "implicit"):
            with PyBulletBackend(model=model, friction_update=update) as b:
                best = float("inf")
                for _ in range(3):
                    b.reset(q0)
                    c0 = time.process_time()
                    for tau in taus:
                        b.step_floats(tau)
                    best = min(best, (time.process_time() - c0) / len(taus))
                auto = PyBulletBackend(model=model)
                chosen = auto.friction_update
                auto.close()
                print(f"  {model.name:11s} {update:8s} physics_dt {b.physics_dt:8.3g} s: {best * 1e6:6.1f} us/step"
                      f"{'   <- default (auto)' if update == chosen else ''}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.3)
    args = parser.parse_args()
    warnings.simplefilter("ignore")  # xarm6's inertia warnings
    accuracy(args.seconds)
    speed()


if __name__ == "__main__":
    main()
