"""Property tests: any valid recording survives NPZ and CSV exactly; unit scaling is linear."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from dynid_env.experiment.recording import UNITS, Recording, load_foreign_csv

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_subnormal=False, width=64)


@st.composite
def recordings(draw):
    m = draw(st.integers(2, 30))
    n = draw(st.integers(1, 4))
    dt = draw(st.floats(1e-4, 1.0))
    t0 = draw(st.floats(-100.0, 100.0))
    t = t0 + np.arange(m) * dt
    joint = arrays(np.float64, (m, n), elements=finite)
    optional = {name: draw(st.one_of(st.none(), joint)) for name in ("dq", "tau_commanded", "q_ref")}
    return Recording(t=t, q=draw(joint), tau_measured=draw(joint), metadata={"k": draw(st.integers())},
                     **optional)


@settings(max_examples=25, deadline=None)
@given(rec=recordings(), fmt=st.sampled_from(["npz", "csv"]))
def test_round_trip_is_exact(tmp_path_factory, rec, fmt):
    path = rec.save(tmp_path_factory.mktemp("rt") / f"r.{fmt}")
    back = Recording.load(path)
    assert back.columns().keys() == rec.columns().keys()
    for name, arr in rec.columns().items():
        np.testing.assert_array_equal(back.columns()[name], arr)
    np.testing.assert_array_equal(back.t, rec.t)
    assert back.metadata == rec.metadata


@settings(max_examples=25, deadline=None)
@given(values=arrays(np.float64, (5, 1), elements=st.floats(-1e3, 1e3, allow_nan=False, allow_subnormal=False)),
       unit=st.sampled_from(sorted(UNITS["torque"])), scale=st.floats(-10, 10, allow_nan=False, allow_subnormal=False))
def test_foreign_torque_is_unit_factor_times_scale_times_value(tmp_path_factory, values, unit, scale):
    path = tmp_path_factory.mktemp("fx") / "log.csv"
    path.write_text("t,q,tq\n" + "".join(f"{k * 0.01!r},0.0,{float(v)!r}\n" for k, v in enumerate(values[:, 0])))
    rec = load_foreign_csv(path, {"time": {"column": "t"}, "q": {"columns": ["q"]},
                                  "tau": {"columns": ["tq"], "unit": unit, "scale": scale}})
    np.testing.assert_allclose(rec.tau_measured, values * UNITS["torque"][unit] * scale, rtol=1e-12, atol=0)
