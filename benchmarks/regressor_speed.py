"""Regressor throughput (issue 2, section 6).  Prints figures; not a test.

Run:  OMP_NUM_THREADS=1 .venv/bin/python benchmarks/regressor_speed.py
Targets on the 2-core machine: <= 4 us/sample for the 7-joint regressor,
>= 1 M samples/s for planar2's closed form.

``model.regressor`` uses the compiled kernel when it was built (see
dynid_env/compiled_regressor.py); both it and the numpy code are timed.
"""

from __future__ import annotations

import time

import warnings

import numpy as np
import pybullet as p

from dynid_env.model import compiled_regressor
from dynid_env.model.base_parameters import random_states
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.regressor import small_batch_regressor, standard_regressor
from dynid_env.model.robots import load_robot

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
    codes = [("numpy", standard_regressor)]
    if compiled_regressor.built():
        codes.insert(0, ("compiled", compiled_regressor.compiled_regressor))
    else:
        print(f"  (compiled kernel: {compiled_regressor.status()})")
    for label, fn in codes:
        best, med = best_of(lambda: fn(planar2, q, dq, ddq))
        print(f"  planar2 generic, {label:8s} (24 params): {best / M * 1e6:7.3f} us/sample  ({M / best / 1e6:6.2f} M samples/s; median {M / med / 1e6:.2f})")
    print(f"  planar2 PyBullet inverse dyn.:   {pybullet_per_sample(planar2, q, dq, ddq) * 1e6:7.3f} us/sample (per call, torques only)")
    for name in ("kuka_iiwa", "xarm6"):
        model = load_robot(name)
        q, dq, ddq = random_states(model, M, rng)
        for label, fn in codes:
            best, med = best_of(lambda: fn(model, q, dq, ddq))
            print(f"  {name} generic, {label:8s} ({model.n_params} params): {best / M * 1e6:7.3f} us/sample  (median {med / M * 1e6:.3f})")
        print(f"  {name} PyBullet inverse dyn.:    {pybullet_per_sample(model, q, dq, ddq) * 1e6:7.3f} us/sample (per call, torques only)")
        # one sample at a time (controllers, per-step rewards): the whole model.regressor call, input checks included
        one = (q[:1], dq[:1], ddq[:1])
        best, _ = best_of(lambda: model.regressor(*one), repeat=200)
        small, _ = best_of(lambda: small_batch_regressor(model, *one), repeat=200)
        print(f"  {name} one sample: model.regressor {best * 1e6:6.1f} us ({compiled_regressor.status()}); "
              f"float path {small * 1e6:6.1f} us")

if __name__ == "__main__":
    main()
