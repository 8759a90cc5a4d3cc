"""A user-defined model in its own file: a planar two-link arm whose forearm is a flexible beam (one assumed mode).

The shoulder motor turns a rigid upper arm (angle ``th1``; uniform rod ``m1``, ``l1``; hub inertia ``J1``),
the elbow motor turns the forearm's clamp (angle ``th2`` relative to the upper arm; hub inertia ``J2``), and
the forearm is a uniform Euler-Bernoulli beam (mass ``m2``, length ``l2``, flexural rigidity ``EI``) with a
payload point mass ``mp`` at its tip. Its transverse deflection is one assumed mode,
``w(x, t) = phi(x) d(t)`` with ``phi(x) = (x / l2)^2`` (clamped at the elbow: ``phi(0) = phi'(0) = 0``), so
``d`` is the tip's deflection (m), and the beam's strain energy is ``1/2 k_f d^2`` with
``k_f = EI int phi''^2 dx = 4 EI / l2^3``.

With ``a = th1 + th2`` the forearm's absolute angle, the kinetic energy in the rates ``(th1', a', d')`` is
``1/2 r^T N r`` with the beam's moments ``S0 = m2 + mp``, ``S1 = m2 l2 / 2 + mp l2``, ``S2 = m2 l2^2 / 3 + mp
l2^2``, ``P1 = m2 / 3 + mp``, ``Px = m2 l2 / 4 + mp l2``, ``P2 = m2 / 5 + mp`` (the integrals of ``1, x, x^2,
phi, x phi, phi^2`` over the beam's mass, the tip's included):

.. math::
    N = \\begin{bmatrix} m_1 l_1^2/3 + J_1 + S_0 l_1^2 & l_1 (S_1 \\cos\\theta_2 - P_1 d \\sin\\theta_2)
        & l_1 P_1 \\cos\\theta_2 \\\\ \\cdot & S_2 + P_2 d^2 + J_2 & P_x \\\\ \\cdot & \\cdot & P_2 \\end{bmatrix}

and the inertia matrix of ``q = (th1, th2, d)`` is ``M(q) = T^T N T`` (``T`` maps ``q'`` to ``(th1', a', d')``).
The equations are ``M(q) q'' + c(q, q') + [0, 0, k_f d] = [tau1, tau2, 0]`` with ``c`` from the Christoffel
symbols of ``M``. States ``[th1, th2, d, w1, w2, vd]`` (rad, rad, m, rad/s, rad/s, m/s); a horizontal plane,
no gravity. The energy about a goal is the kinetic energy plus the beam's strain energy.
"""
import sympy as sp

from robust_planner.models.base import Joint, Model

t1, t2, d, w1, w2, vd = sp.symbols("th1 th2 d w1 w2 vd", real=True)
tau1, tau2 = sp.symbols("tau1 tau2", real=True)
J1, J2, m1, l1, m2, l2, mp, EI = sp.symbols("J1 J2 m1 l1 m2 l2 mp EI", positive=True)

_S0, _S1, _S2 = m2 + mp, m2 * l2 / 2 + mp * l2, m2 * l2**2 / 3 + mp * l2**2
_P1, _Px, _P2 = m2 / 3 + mp, m2 * l2 / 4 + mp * l2, m2 / 5 + mp
_N = sp.Matrix([
    [m1 * l1**2 / 3 + J1 + _S0 * l1**2, l1 * (_S1 * sp.cos(t2) - _P1 * d * sp.sin(t2)), l1 * _P1 * sp.cos(t2)],
    [l1 * (_S1 * sp.cos(t2) - _P1 * d * sp.sin(t2)), _S2 + _P2 * d**2 + J2, _Px],
    [l1 * _P1 * sp.cos(t2), _Px, _P2],
])
_T = sp.Matrix([[1, 0, 0], [1, 1, 0], [0, 0, 1]])
M = (_T.T * _N * _T).applyfunc(sp.expand)
_q, _qd = (t1, t2, d), sp.Matrix([w1, w2, vd])
# Coriolis and centrifugal terms: c_i = sum_jk Gamma_ijk q_j' q_k', Gamma_ijk = (M_ij,k + M_ik,j - M_jk,i) / 2
_c = sp.Matrix([sum((M[i, j].diff(_q[k]) + M[i, k].diff(_q[j]) - M[j, k].diff(_q[i])) / 2 * _qd[j] * _qd[k]
                    for j in range(3) for k in range(3)) for i in range(3)])
k_f = 4 * EI / l2**3
_rhs = sp.Matrix([tau1, tau2, -k_f * d]) - _c
_acc = M.LUsolve(_rhs)

MODEL = Model(
    name="flexible_forearm",
    states=(t1, t2, d, w1, w2, vd),
    state_units=("rad", "rad", "m", "rad/s", "rad/s", "m/s"),
    inputs=(tau1, tau2),
    input_units=("N m", "N m"),
    params=(J1, J2, m1, l1, m2, l2, mp, EI),
    nominal=(0.05, 0.01, 2.0, 0.5, 0.5, 0.5, 0.2, 3.0),
    param_units=("kg m^2", "kg m^2", "kg", "m", "kg", "m", "kg", "N m^2"),
    f=sp.Matrix([w1, w2, vd, _acc[0], _acc[1], _acc[2]]),
    joints=(Joint("shoulder", "th1", "w1", actuated=True), Joint("elbow", "th2", "w2", actuated=True),
            Joint("tip", "d", "vd")),
    effort_input=("tau1", "tau2"),
    energy=(_qd.T * M * _qd)[0] / 2 + k_f * d**2 / 2,
    description="planar two-link arm with a flexible forearm (one assumed mode), payload mp at the tip",
)
