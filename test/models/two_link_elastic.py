"""A user-defined model in its own file: the planar two-link arm with elastic joints (Spong's model).

Two motors (angles ``q1``, ``q2``, rotor inertias ``B1``, ``B2``, torques ``tau1``, ``tau2``) drive two uniform
links (angles ``th1``, ``th2``: the second relative to the first; masses ``m1``, ``m2``, lengths ``l1``, ``l2``)
through torsion springs ``k1``, ``k2``; a payload point mass ``mp`` sits at the tip. With
``M(th)`` the links' configuration-dependent inertia matrix and ``h = (m2 l1 l2 / 2 + mp l1 l2) sin th2``:

.. math::
    B \\ddot q + K (q - \\theta) = \\tau, \\qquad
    M(\\theta) \\ddot\\theta + c(\\theta, \\dot\\theta) + G(\\theta) = K (q - \\theta),

``c = [-h th2' (2 th1' + th2'), h th1'^2]`` and ``G`` the gravity torques (``g`` downwards; at ``th = 0`` the
arm hangs straight down; ``g = 0``: the arm moves in a horizontal plane). States ``[q1, q2, th1, th2, w1, w2,
v1, v2]`` (rad, rad/s). The energy about a goal is the kinetic energy plus the springs' and gravity's
potential and the potential ``-tau^T q`` of the motors' torques, evaluated at the holding torque: at a
rest state under gravity its gradient vanishes and its Hessian is positive (the residual measure).
"""
import sympy as sp

from robust_planner.models.base import Joint, Model

q1, q2, t1, t2, w1, w2, v1, v2 = sp.symbols("q1 q2 th1 th2 w1 w2 v1 v2", real=True)
tau1, tau2 = sp.symbols("tau1 tau2", real=True)
B1, B2, k1, k2, m1, m2, l1, l2, mp, g = sp.symbols("B1 B2 k1 k2 m1 m2 l1 l2 mp g", nonnegative=True)

_a = m1 * l1**2 / 3 + m2 * l2**2 / 12 + m2 * (l1**2 + l2**2 / 4) + mp * (l1**2 + l2**2)
_b = m2 * l1 * l2 / 2 + mp * l1 * l2
_d = m2 * l2**2 / 3 + mp * l2**2
M = sp.Matrix([[_a + 2 * _b * sp.cos(t2), _d + _b * sp.cos(t2)], [_d + _b * sp.cos(t2), _d]])
_h = _b * sp.sin(t2)
_c = sp.Matrix([-_h * v2 * (2 * v1 + v2), _h * v1**2])
# potential of gravity: the links' centres and the payload at their heights, the arm hanging at th = 0
_V = -g * (m1 * l1 / 2 * sp.cos(t1) + m2 * (l1 * sp.cos(t1) + l2 / 2 * sp.cos(t1 + t2))
           + mp * (l1 * sp.cos(t1) + l2 * sp.cos(t1 + t2)))
_G = sp.Matrix([_V.diff(t1), _V.diff(t2)])
_spring = sp.Matrix([k1 * (q1 - t1), k2 * (q2 - t2)])
_det = M.det()
_Minv = sp.Matrix([[M[1, 1], -M[0, 1]], [-M[1, 0], M[0, 0]]]) / _det
_acc = _Minv * (_spring - _c - _G)

MODEL = Model(
    name="two_link_elastic",
    states=(q1, q2, t1, t2, w1, w2, v1, v2),
    state_units=("rad",) * 4 + ("rad/s",) * 4,
    inputs=(tau1, tau2),
    input_units=("N m", "N m"),
    params=(B1, B2, k1, k2, m1, m2, l1, l2, mp, g),
    nominal=(0.5, 0.5, 100.0, 100.0, 2.0, 1.0, 0.5, 0.5, 0.5, 0.0),
    param_units=("kg m^2", "kg m^2", "N m/rad", "N m/rad", "kg", "kg", "m", "m", "kg", "m/s^2"),
    f=sp.Matrix([w1, w2, v1, v2, (tau1 - _spring[0]) / B1, (tau2 - _spring[1]) / B2, _acc[0], _acc[1]]),
    joints=(Joint("motor1", "q1", "w1", actuated=True), Joint("motor2", "q2", "w2", actuated=True),
            Joint("link1", "th1", "v1"), Joint("link2", "th2", "v2")),
    effort_input=("tau1", "tau2"),
    energy=(sp.Matrix([v1, v2]).T * M * sp.Matrix([v1, v2]))[0] / 2 + (B1 * w1**2 + B2 * w2**2) / 2
    + (k1 * (q1 - t1) ** 2 + k2 * (q2 - t2) ** 2) / 2 + _V - tau1 * q1 - tau2 * q2,
    description="two-link elastic-joint arm (configuration-dependent inertia), payload mp at the tip, gravity g",
)
