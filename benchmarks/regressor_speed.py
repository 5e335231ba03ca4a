"""Regressor throughput (issue 2, section 6).  Prints figures; not a test.

Run:  OMP_NUM_THREADS=1 .venv/bin/python benchmarks/regressor_speed.py
Targets on the 2-core machine: <= 4 us/sample for the 7-joint regressor,
>= 1 M samples/s for planar2's closed form.
"""

from __future__ import annotations

import time

import warnings

import numpy as np
import pybullet as p

from dynid_env.base_parameters import random_states
from dynid_env.paper_model import Planar2PaperModel
from dynid_env.robots import load_robot

M = 2000


def best_of(fn, repeat=20):
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times), float(np.median(times))


def pybullet_per_sample(model, q, dq, ddq, n=300):
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(model.urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    rows = [(list(q[k]), list(dq[k]), list(ddq[k])) for k in range(n)]
    t0 = time.perf_counter()
    for a, b, c in rows:
        p.calculateInverseDynamics(body, a, b, c, physicsClientId=cid)
    dt = (time.perf_counter() - t0) / n
    p.disconnect(cid)
    return dt


def main() -> None:
    warnings.simplefilter("ignore")  # xarm6 inertia warnings
    rng = np.random.default_rng(0)
    print(f"regressor throughput, M = {M} samples per call (best / median of 20)")
    planar2 = load_robot("planar2")
    q, dq, ddq = random_states(planar2, M, rng)
    pm = Planar2PaperModel()
    best, med = best_of(lambda: pm.regressor(q, dq, ddq))
    print(f"  planar2 closed form (9 params):  {best / M * 1e6:7.3f} us/sample  ({M / best / 1e6:6.2f} M samples/s; median {M / med / 1e6:.2f})")
    best, med = best_of(lambda: planar2.regressor(q, dq, ddq))
    print(f"  planar2 generic (24 params):     {best / M * 1e6:7.3f} us/sample  ({M / best / 1e6:6.2f} M samples/s; median {M / med / 1e6:.2f})")
    print(f"  planar2 PyBullet inverse dyn.:   {pybullet_per_sample(planar2, q, dq, ddq) * 1e6:7.3f} us/sample (per call, torques only)")
    for name in ("kuka_iiwa", "xarm6"):
        model = load_robot(name)
        q, dq, ddq = random_states(model, M, rng)
        best, med = best_of(lambda: model.regressor(q, dq, ddq))
        print(f"  {name} generic ({model.n_params} params): {best / M * 1e6:7.3f} us/sample  (median {med / M * 1e6:.3f})")
        print(f"  {name} PyBullet inverse dyn.:    {pybullet_per_sample(model, q, dq, ddq) * 1e6:7.3f} us/sample (per call, torques only)")


if __name__ == "__main__":
    main()
