"""The compiled regressor kernel equals the numpy code, and is used when it is built.

Both codes are also checked against PyBullet (test_regressor_vs_pybullet.py,
the ``regressor_code`` fixture).
"""

import warnings
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from dynid_env.model import compiled_regressor
from dynid_env.model.base_parameters import random_states
from dynid_env.model.regressor import standard_regressor
from dynid_env.model.robots import load_robot


def _model(name, rp_urdf):
    if name == "rp+IA+OFF":
        return load_robot(rp_urdf, rotor_inertia=True, coulomb_offset=True)
    if name == "kuka+OFF":
        return load_robot("kuka_iiwa", coulomb_offset=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # xarm6's inertia warnings
        return load_robot(name)


def test_the_install_built_the_compiled_kernel(compiled_kernel):
    # A machine with a C compiler builds it at `pip install`; CI has one.  If this
    # fails, the install's output says why the optional extension was skipped.
    assert compiled_regressor.built(), compiled_regressor.status()
    assert compiled_regressor.enabled() and compiled_regressor.status() == "compiled kernel (C)"


@pytest.mark.parametrize("name", ["planar2", "kuka_iiwa", "franka_panda", "xarm6", "rp+IA+OFF", "kuka+OFF"])
@pytest.mark.parametrize("m", [1, 5, 301])
def test_compiled_kernel_equals_the_numpy_code(name, m, rp_urdf, compiled_kernel):
    model = _model(name, rp_urdf)
    q, dq, ddq = random_states(model, m, np.random.default_rng(m))
    dq *= 2.0
    ref = standard_regressor(model, q, dq, ddq)
    got = compiled_regressor.compiled_regressor(model, q, dq, ddq)
    assert got.shape == ref.shape == (m, model.n_dof, model.n_params)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    smooth = compiled_regressor.compiled_regressor(model, q, dq, ddq, sign_eps=0.05)
    np.testing.assert_allclose(smooth, standard_regressor(model, q, dq, ddq, sign_eps=0.05), rtol=0,
                               atol=1e-12 * np.abs(ref).max())


def test_model_regressor_uses_the_kernel_unless_disabled(kuka, monkeypatch, compiled_kernel):
    q, dq, ddq = random_states(kuka, 7, np.random.default_rng(0))
    calls = []
    real = compiled_regressor.compiled_regressor
    monkeypatch.setattr(compiled_regressor, "compiled_regressor", lambda *a, **k: calls.append(1) or real(*a, **k))
    monkeypatch.delenv(compiled_regressor.DISABLE_ENV, raising=False)
    with_kernel = kuka.regressor(q, dq, ddq)
    assert calls == [1]
    monkeypatch.setenv(compiled_regressor.DISABLE_ENV, "1")
    assert not compiled_regressor.enabled() and "is set" in compiled_regressor.status()
    without = kuka.regressor(q, dq, ddq)
    assert calls == [1]  # the numpy code ran
    np.testing.assert_allclose(with_kernel, without, rtol=0, atol=1e-12 * np.abs(without).max())
    # complex input: the kernel's dual numbers in the complex-step regime, numpy otherwise
    monkeypatch.delenv(compiled_regressor.DISABLE_ENV)
    kuka.regressor(q + 1e-30j, dq, ddq, sign_eps=0.1)
    assert calls == [1, 1]
    big = kuka.regressor(q + 0.3j, dq, ddq, sign_eps=0.1)
    assert calls == [1, 1] and not compiled_regressor.in_complex_step_regime(q + 0.3j, dq, ddq)
    np.testing.assert_allclose(big, standard_regressor(kuka, q + 0.3j, dq, ddq, sign_eps=0.1), rtol=0, atol=0)


@pytest.mark.parametrize("name", ["kuka_iiwa", "rp+IA+OFF"])
@pytest.mark.parametrize("scale", [1e-30, 1e-9])
def test_dual_numbers_equal_complex_arithmetic_in_the_complex_step_regime(name, scale, rp_urdf, compiled_kernel):
    model = _model(name, rp_urdf)
    rng = np.random.default_rng(7)
    q, dq, ddq = random_states(model, 50, rng)
    # every state component perturbed at once, in the imaginary part
    q, dq, ddq = (x + 1j * scale * rng.standard_normal(x.shape) for x in (q, dq, ddq))
    assert compiled_regressor.in_complex_step_regime(q, dq, ddq)
    ref = standard_regressor(model, q, dq, ddq, sign_eps=0.05)
    got = compiled_regressor.compiled_regressor(model, q, dq, ddq, sign_eps=0.05)
    assert got.dtype == np.complex128
    np.testing.assert_allclose(got.real, ref.real, rtol=0, atol=1e-12 * np.abs(ref.real).max())
    np.testing.assert_allclose(got.imag / scale, ref.imag / scale, rtol=0, atol=1e-10 * np.abs(ref.imag / scale).max())


def test_status_says_how_to_get_the_kernel_when_it_is_missing(monkeypatch):
    monkeypatch.setattr(compiled_regressor, "_kernel", None)
    monkeypatch.setattr(compiled_regressor, "_IMPORT_ERROR", ImportError("No module named '_regressor_kernel'"))
    assert not compiled_regressor.enabled()
    assert "not built" in compiled_regressor.status() and "C compiler" in compiled_regressor.status()
    with pytest.raises(RuntimeError, match="not built"):
        compiled_regressor.compiled_regressor(None, None, None, None)


def test_non_contiguous_and_integer_input(kuka, compiled_kernel):
    q, dq, ddq = random_states(kuka, 40, np.random.default_rng(1))
    ref = standard_regressor(kuka, q[::2], dq[::2], ddq[::2])
    got = compiled_regressor.compiled_regressor(kuka, q[::2], np.asfortranarray(dq[::2]), ddq.T.copy().T[::2])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    zeros = np.zeros((2, 7), dtype=int)
    np.testing.assert_allclose(compiled_regressor.compiled_regressor(kuka, zeros, zeros, zeros),
                               standard_regressor(kuka, zeros * 1.0, zeros * 1.0, zeros * 1.0), atol=1e-14)


def test_the_kernel_rejects_buffers_of_the_wrong_size(kuka, compiled_kernel):
    kernel = compiled_kernel
    consts = compiled_regressor._constants(kuka)
    g = np.array([0.0, 0.0, -9.81])
    q = np.zeros((3, 7))
    with pytest.raises(ValueError, match="out has .* bytes, expected 1764 float64"):
        kernel.rnea_regressor(consts, g, q, q, q, np.zeros((3, 7, 83)), 7, 12)
    with pytest.raises(ValueError, match="ddq has"):
        kernel.rnea_regressor(consts, g, q, q, np.zeros((2, 7)), np.zeros((3, 7, 84)), 7, 12)
    with pytest.raises(ValueError, match="n_per_joint == 12 for flags 0"):
        kernel.rnea_regressor(consts, g, q, q, q, np.zeros((3, 7, 84)), 7, 9)
    with pytest.raises(ValueError, match="n_per_joint == 14 for flags 3"):  # IA and OFF need two more
        kernel.rnea_regressor(consts, g, q, q, q, np.zeros((3, 7, 84)), 7, 12, 0.0, 3)
    with pytest.raises(ValueError, match="flags in 0..3"):
        kernel.rnea_regressor(consts, g, q, q, q, np.zeros((3, 7, 84)), 7, 12, 0.0, 4)
    with pytest.raises(TypeError):
        kernel.rnea_regressor(consts, g, q, q, q, np.zeros((3, 7, 84)).tobytes(), 7, 12)  # read-only out
    with pytest.raises(ValueError, match="q has"):  # real q for the complex kernel
        kernel.rnea_regressor_dual(consts, g, q, q, q, np.zeros((3, 7, 84), complex), 7, 12)


def test_threads_share_the_kernel_safely(kuka, compiled_kernel):
    # the kernel releases the GIL and keeps no state between calls
    states = [random_states(kuka, 200, np.random.default_rng(s)) for s in range(6)]
    serial = [compiled_regressor.compiled_regressor(kuka, *st) for st in states]
    with ThreadPoolExecutor(3) as pool:
        threaded = list(pool.map(lambda st: compiled_regressor.compiled_regressor(kuka, *st), states))
    for a, b in zip(serial, threaded):
        np.testing.assert_array_equal(a, b)
