"""The compiled kernels against the numpy functions they are translated from, and scipy's DOP853."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import COLD, FJ_GOAL, FJ_START, two_masses
from robust_planner.dynamics import kernel
from robust_planner.dynamics.pmp import FUNCTIONS, _derive, derive
from robust_planner.methods import bvp, collocation
from robust_planner.methods.planning import PlanRequest, plan
from robust_planner.models import get_model

SYSTEMS = [("flexible_joint", ("k",), True), ("flexible_joint", ("k",), False), ("mass_spring", ("k", "m"), False),
           ("flexible_joint_position", ("k",), False), ("two_masses", (), True)]


def _model(name):
    return two_masses() if name == "two_masses" else get_model(name)


@pytest.fixture(params=SYSTEMS, ids=lambda s: f"{s[0]}-{','.join(s[1]) or 'nominal'}-{'limited' if s[2] else 'free'}")
def pair(request):
    """(compiled system, the same system in numpy)."""
    name, robust, constrained = request.param
    model = _model(name)
    compiled = derive(model, robust, constrained)
    assert compiled.kernel is not None, "gcc is on this machine: the kernel must build"
    return compiled, _derive(model, robust, constrained)


def _bounds_and_nu(system):
    """``c = [gamma_1 .. gamma_ne, nu]``: unequal bounds where the model has several effort inputs."""
    return np.concatenate([np.linspace(0.7, 0.9, len(system.aug.model.effort_inputs)), [1e-3]])


def test_every_compiled_function_gives_the_numpy_values(pair):
    compiled, python = pair
    rng = np.random.default_rng(3)
    n, nu, m = compiled.N, len(compiled.aug.model.inputs), 37
    y, z, u = rng.normal(size=(2 * n, m)), rng.normal(size=(n, m)), rng.normal(size=(nu, m))
    p = np.array(compiled.aug.model.nominal, dtype=float) * (1 + 0.1 * rng.random(len(compiled.aug.model.nominal)))
    c = _bounds_and_nu(compiled)
    for name in FUNCTIONS:
        args = (y, p, c) if name in ("rhs", "jac", "control", "control_free") else (z, u, p)
        ours, ref = getattr(compiled, name)(*args), getattr(python, name)(*args)
        assert ours.shape == ref.shape, name
        np.testing.assert_allclose(ours, ref, rtol=1e-13, atol=1e-13, err_msg=name)
        one = getattr(compiled, name)(*[a[:, 5] if a.ndim == 2 else a for a in args])  # one point
        np.testing.assert_allclose(one, ref[..., 5], rtol=1e-13, atol=1e-13, err_msg=name)


def test_the_compiled_newton_blocks_are_the_numpy_ones(pair):
    """rp_blocks (the Jacobians at the nodes and midpoints and their products, in C) against
    bvp.newton_blocks on the numpy Jacobian, on a non-uniform mesh."""
    compiled, python = pair
    rng = np.random.default_rng(5)
    n, m, tf = 2 * compiled.N, 29, 3.75
    y, y_mid = rng.normal(size=(n, m)), rng.normal(size=(n, m - 1))
    h = np.diff(np.sort(np.concatenate([[0.0, 1.0], rng.random(m - 2)])))
    p = np.array(compiled.aug.model.nominal, dtype=float)
    c = _bounds_and_nu(compiled)
    ours = compiled.kernel.blocks(y, y_mid, p, c, tf, h)
    ref = bvp.newton_blocks(tf * python.jac(y, p, c), tf * python.jac(y_mid, p, c), h)
    for a, b in zip(ours, ref):
        assert a.shape == b.shape == (m - 1, n, n)
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("shapes, match", [
    (((16, 9), (16, 8), (8,)), None),
    (((15, 9), (15, 8), (8,)), "nodes \\(16, m\\)"),
    (((16, 9), (16, 9), (8,)), "midpoints"),
    (((16, 9), (16, 8), (9,)), "steps"),
])
def test_newton_blocks_take_the_shapes_they_document(shapes, match):
    system = derive(get_model("flexible_joint"), ("k",), False)
    y, y_mid, h = (np.full(s, 0.1) for s in shapes)
    p, c = np.array(system.aug.model.nominal, dtype=float), np.array([1.0, 1e-3])
    if match is None:
        d0, d1 = system.kernel.blocks(y, y_mid, p, c, 1.0, h)
        assert d0.shape == d1.shape == (8, 16, 16)
    else:
        with pytest.raises(ValueError, match=match):
            system.kernel.blocks(y, y_mid, p, c, 1.0, h)


def test_the_free_motion_is_scipys_dop853():
    system = derive(get_model("flexible_joint"), ("k",), False)
    z0, p = system.aug.initial(np.array(FJ_START)), np.array([1.0, 1.0, 1.0])
    ref = solve_ivp(lambda _t, z: system.F(z, np.zeros(1), p), (0.0, 3.75), z0, method="DOP853", rtol=1e-10,
                    atol=1e-12).y[:, -1]
    np.testing.assert_allclose(system.kernel.free_motion(z0, p, 3.75, (1e-10, 1e-12)), ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("limit, atol", [
    (None, 1e-12),  # a smooth input: the two integrators take the same steps
    # the limit's corners (smoothed over sqrt(nu) = 3e-5 of the effort): rounding moves a step across one,
    # and DOP853 at rtol 1e-11 resolves such a corner to about 1e-8 (scipy's own result moves that much
    # from rtol 1e-11 to 1e-13)
    (2.5, 5e-8),
])
def test_the_compiled_validation_is_the_python_one(limit, atol):
    # cold: the same plan whatever this process planned before (a warm start moved it, and CI saw 1.4e-10)
    res = plan(PlanRequest(get_model("flexible_joint"), FJ_START, FJ_GOAL, 3.75, ("k",), limit, options=COLD))
    assert res.system.kernel is not None
    compiled, python = collocation.validate(res), collocation.validate(res, compiled=False)
    assert compiled == pytest.approx(python, abs=atol)
    assert compiled < 1e-7


@pytest.mark.parametrize("source, match", [
    ("def f(_a0):\n    return _a0\n", "no output array"),
    ("def f(_a0):\n    _out = numpy.zeros((1,) + numpy.shape(_a0)[1:])\n    _out[0] = numpy.select([1], [2])\n"
     "    return _out\n", "numpy.select"),
    ("def f(_a0):\n    x, y = 1, 2\n", "single assignment|assigns to something else"),
])
def test_what_the_translator_does_not_know_is_refused(source, match):
    with pytest.raises(kernel.Untranslatable, match=match):
        kernel.translate("f", source)


def test_rationals_stay_floating_point_in_c():
    t = kernel.translate("f", "def f(_a0):\n    _shape = numpy.shape(_a0)[1:]\n    x = _a0[0]\n"
                              "    _out = numpy.zeros((1,) + _shape)\n    _out[0] = (1/2)*x**2 + x**(-1.0)\n"
                              "    return _out\n")
    assert "(1.0 / 2.0)" in t.source and "(v_x * v_x)" in t.source and "(1.0 / v_x)" in t.source
    assert t.lengths == (1,) and (t.rows, t.cols, t.flat) == (1, 1, True)


def test_kernels_off_leave_the_numpy_functions(monkeypatch):
    monkeypatch.setenv(kernel.ENV, "python")
    system = _derive(get_model("mass_spring"), ("k",), False)
    assert kernel.build({n: getattr(system, n).source for n in FUNCTIONS}, system.F.source) is None


@pytest.mark.parametrize("length, level", [(100, "-O1"), (kernel.LARGE_SOURCE, "-O1"), (kernel.LARGE_SOURCE + 1, "-O0")])
def test_long_sources_are_built_without_optimising_their_point_functions(length, level):
    assert kernel.optimisation_of("x" * length) == level


def test_a_library_built_at_o0_gives_the_same_values(monkeypatch):
    """A long model's library (its point functions at -O0, the loops at -O1 by pragma): the numpy values."""
    from robust_planner.dynamics import pmp
    from robust_planner.dynamics.codegen import source_of

    monkeypatch.setattr(kernel, "LARGE_SOURCE", 0)
    monkeypatch.setattr(kernel, "_loaded", {})
    python = _derive(get_model("flexible_joint"), ("k",), True)
    lib = kernel.build({name: source_of(getattr(python, name)) for name in FUNCTIONS},
                       source_of(pmp.nominal(python.aug.model).F))
    assert lib is not None
    rng = np.random.default_rng(7)
    y, p, c = rng.normal(size=(16, 11)), np.array([1.0, 1.0, 1.1]), np.array([2.5, 1e-3])
    for name in ("rhs", "jac", "control"):
        np.testing.assert_allclose(lib.function(name, getattr(python, name))(y, p, c), getattr(python, name)(y, p, c),
                                   rtol=1e-13, atol=1e-13, err_msg=name)


def test_a_function_compiled_alone_gives_the_numpy_values_per_column():
    """kernel.compiled: the model's F for a simulation's stacked plants (a parameter vector per column)."""
    from robust_planner.dynamics.pmp import nominal

    F = nominal(get_model("flexible_joint")).F
    fast = kernel.compiled(F)
    assert isinstance(fast, kernel.CompiledFunction)
    rng = np.random.default_rng(11)
    X, U, P = rng.normal(size=(4, 5)), rng.normal(size=(1, 5)), 1 + 0.2 * rng.random((3, 5))
    np.testing.assert_allclose(fast(X, U, P), F(X, U, P), rtol=1e-14, atol=1e-14)
    assert kernel.compiled(F) is fast, "built once per source"


@pytest.mark.parametrize("case", ["kernels off", "no source", "untranslatable"])
def test_what_cannot_be_compiled_alone_stays_numpy(monkeypatch, case):
    from robust_planner.dynamics.codegen import compile_source
    from robust_planner.dynamics.pmp import nominal

    F = nominal(get_model("mass_spring")).F
    if case == "kernels off":
        monkeypatch.setenv(kernel.ENV, "python")
    elif case == "no source":
        F = np.sin
    else:
        F = compile_source("def odd(_a0):\n    _out = numpy.zeros((1,))\n    _out[0] = numpy.sinc(_a0[0])\n"
                           "    return _out", "odd", (1, 1))
    assert kernel.compiled(F) is F
