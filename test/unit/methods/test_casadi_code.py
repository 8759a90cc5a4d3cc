"""CasADi functions compiled to C: the same values and derivatives as CasADi's own, cached, and refused cleanly."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from robust_planner.dynamics import kernel  # noqa: E402
from robust_planner.methods import casadi_code  # noqa: E402


def _pendulum(name):
    """One RK4 step of a damped pendulum with a linear input over it: (x (2,), ua, ub, p (2,), h) -> x (2,)."""
    x, ua, ub, p, h = ca.SX.sym("x", 2), ca.SX.sym("ua"), ca.SX.sym("ub"), ca.SX.sym("p", 2), ca.SX.sym("h")

    def f(z, u):
        return ca.vertcat(z[1], -p[0] * ca.sin(z[0]) - p[1] * z[1] + u)

    um = (ua + ub) / 2
    k1 = f(x, ua)
    k2 = f(x + h / 2 * k1, um)
    k3 = f(x + h / 2 * k2, um)
    k4 = f(x + h * k3, ub)
    return ca.Function(name, [x, ua, ub, p, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])


def _chain(step, n):
    """x(T) and dx(T)/du of ``n`` steps of ``step`` under knots ``u`` (n + 1,), as a Function of (u, p)."""
    u, p = ca.MX.sym("u", 1, n + 1), ca.MX.sym("p", 2)
    xs = step.mapaccum("c", n)(ca.DM([0.3, 0.0]), u[:, :-1], u[:, 1:], p, 0.01)
    xT = xs[:, -1]
    return ca.Function("g", [u, p], [xT, ca.jacobian(xT, u)])


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """An empty derived-code cache and no function built in this process."""
    monkeypatch.setenv("ROBUST_PLANNER_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(casadi_code, "_built", {})
    return tmp_path / "cache"


def test_the_compiled_step_and_its_derivatives_are_casadis(fresh):
    step = _pendulum("pend_step")
    fast = casadi_code.compiled(step)
    assert fast is not step and fast.is_a("External")
    rng = np.random.default_rng(3)
    for _ in range(5):
        args = [rng.normal(size=2), rng.normal(), rng.normal(), rng.uniform(0.5, 2, size=2), 0.01]
        np.testing.assert_allclose(np.asarray(fast(*args)), np.asarray(step(*args)), rtol=1e-14, atol=1e-15)
    u, p = np.sin(np.linspace(0, 3, 201))[None, :], np.array([1.3, 0.1])
    (x_a, j_a), (x_b, j_b) = _chain(fast, 200)(u, p), _chain(step, 200)(u, p)
    np.testing.assert_allclose(np.asarray(x_a), np.asarray(x_b), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.asarray(j_a), np.asarray(j_b), rtol=1e-11, atol=1e-14)
    # the Jacobian against central differences of the compiled chain itself (an oracle outside CasADi's AD)
    g, eps = _chain(fast, 200), 1e-6
    k = 57
    du = np.zeros_like(u)
    du[0, k] = eps
    fd = (np.asarray(g(u + du, p)[0]) - np.asarray(g(u - du, p)[0])) / (2 * eps)
    np.testing.assert_allclose(np.asarray(j_a)[:, k:k + 1], fd, rtol=1e-6, atol=1e-10)


def test_a_second_process_loads_the_cached_library(fresh, monkeypatch):
    casadi_code.compiled(_pendulum("pend_cached"))
    libraries = list(fresh.glob("*.so"))
    assert len(libraries) == 1
    monkeypatch.setattr(casadi_code, "_built", {})
    _no_gcc(monkeypatch)  # only the cache can answer
    again = casadi_code.compiled(_pendulum("pend_cached"))
    assert again.is_a("External") and list(fresh.glob("*.so")) == libraries


_PROCESS = """
import sys
sys.path.insert(0, {here!r})
from test_casadi_code import _pendulum
from robust_planner.methods import casadi_code
fast = casadi_code.compiled(_pendulum("pend_damaged"))
want = _pendulum("plain")([0.1, 0.2], 0.0, 1.0, [1.0, 0.1], 0.01)
assert fast.is_a("External"), fast
assert abs(float(fast([0.1, 0.2], 0.0, 1.0, [1.0, 0.1], 0.01)[0] - want[0])) < 1e-15
"""


def test_a_damaged_cached_library_is_built_again(fresh):
    """In fresh processes (a library a process has loaded is never rewritten in place: the cache renames)."""
    script = _PROCESS.format(here=str(Path(__file__).parent))
    env = dict(os.environ, ROBUST_PLANNER_CACHE_DIR=str(fresh))
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=120)
    (lib,) = fresh.glob("*.so")
    lib.write_bytes(b"\x7fELF damaged")
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=120)
    assert lib.read_bytes()[:4] == b"\x7fELF" and lib.stat().st_size > 1000  # built again and stored


def _kernels_off(monkeypatch):
    monkeypatch.setenv(kernel.ENV, "python")


def _no_gcc(monkeypatch):
    monkeypatch.setattr(kernel.shutil, "which", lambda name: None)


def _failing_gcc(monkeypatch):
    monkeypatch.setattr(kernel.shutil, "which", lambda name: "/bin/false")


@pytest.mark.parametrize("setup", [_kernels_off, _no_gcc, _failing_gcc])
def test_without_a_compiler_the_function_itself_is_used(fresh, monkeypatch, setup):
    setup(monkeypatch)
    step = _pendulum("pend_plain")
    assert casadi_code.compiled(step) is step
    assert not fresh.exists() or not any(fresh.glob("*.so"))


def test_an_mx_function_is_left_as_it_is(fresh):
    x = ca.MX.sym("x", 2)
    fn = ca.Function("mx_fn", [x], [ca.sin(x)])
    assert casadi_code.compiled(fn) is fn


def test_a_library_that_disagrees_is_refused(fresh, monkeypatch):
    """A cached file of the right name holding another function (a foreign or stale file) is not used."""
    other = _pendulum("pend_other")
    gen = ca.CodeGenerator("pend_other", {"with_header": False})
    gen.add(other)
    path = fresh / "foreign.so"
    src = fresh / "foreign.c"
    fresh.mkdir(parents=True, exist_ok=True)
    text = gen.dump()
    assert "=sin(" in text
    src.write_text(text.replace("=sin(", "=cos("))
    subprocess.run(["gcc", "-O1", "-shared", "-fPIC", "-o", str(path), str(src), "-lm"], check=True)
    assert casadi_code._external(other, Path(path)) is None
    assert casadi_code._external(other, fresh / "missing.so") is None
